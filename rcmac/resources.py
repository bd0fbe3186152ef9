"""Where the Hydra configs are: ``conf/`` at the top of a source checkout, ``rcmac/conf``
inside an installed wheel (the build maps the top-level ``conf/`` into the package)."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def conf_dir() -> Path:
    """The folder holding ``config.yaml`` and the config groups.

    An installed package has its own copy (``rcmac/conf``); a source checkout (editable
    install, or ``PYTHONPATH`` on the repository) uses the repository's ``conf/``.
    """
    for candidate in (_PACKAGE / "conf", _PACKAGE.parent / "conf"):
        if (candidate / "config.yaml").is_file():
            return candidate
    raise FileNotFoundError(
        f"rcmac's configs are missing: neither {_PACKAGE / 'conf'} nor {_PACKAGE.parent / 'conf'} "
        "holds config.yaml (reinstall rcmac)")
