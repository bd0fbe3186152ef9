"""Kept for plugins written against rcmac 0.1's layout: the algorithms now live in
:mod:`rcmac.algorithms` (one file each; see ``docs/extending.md``). This module only
re-exports that package's public names; new code imports :mod:`rcmac.algorithms`."""

from rcmac.algorithms import *  # noqa: F403
from rcmac.algorithms import __all__  # noqa: F401
