"""One learner per group: the interface, the registry, and one file per algorithm.

``base`` (the :class:`Algorithm` interface, :class:`GroupSpec`, the shared
:class:`LearnerConfig`), ``updates`` (fused clipping and Polyak step), ``registry``
(names, plugins, ``_target_``, :func:`build_algorithms`), then ``rcmac``, ``masac``,
``maddpg`` and ``scripted``. Importing this package registers the four built-ins.
"""

from rcmac.algorithms.base import (
    Algorithm,
    GroupSpec,
    LearnerConfig,
    NonFiniteError,
    SoftLearnerConfig,
    check_learner_config,
    check_target_entropy,
    network_kwargs,
)
from rcmac.algorithms.maddpg import MADDPG, MADDPGConfig
from rcmac.algorithms.masac import MASAC, MASACConfig
from rcmac.algorithms.rcmac import RCMAC, RCMACConfig
from rcmac.algorithms.registry import (
    ALGORITHMS,
    PLUGIN_GROUP,
    algorithm_class,
    build_algorithm,
    build_algorithms,
    load_plugins,
    parse_algo_config,
    register_algorithm,
)
from rcmac.algorithms.scripted import Scripted, ScriptedConfig
from rcmac.algorithms.updates import FusedSoftUpdate, GradClipper, clip_grad_norms_

__all__ = [
    "ALGORITHMS", "MADDPG", "MADDPGConfig", "MASAC", "MASACConfig", "PLUGIN_GROUP", "RCMAC",
    "RCMACConfig", "Algorithm", "FusedSoftUpdate", "GradClipper", "GroupSpec", "LearnerConfig",
    "NonFiniteError", "Scripted", "ScriptedConfig", "SoftLearnerConfig", "algorithm_class",
    "build_algorithm", "build_algorithms", "check_learner_config", "check_target_entropy",
    "clip_grad_norms_", "load_plugins", "network_kwargs", "parse_algo_config",
    "register_algorithm",
]
