"""Which class plays ``algo.<group>.name``: the registry, entry-point plugins, ``_target_``.

An algorithm is a class with a ``name``, a config dataclass ``config_class`` and
``__init__(spec, cfg, device)``; :func:`register_algorithm` adds it to the registry, and
plugins are discovered from the ``rcmac.algorithms`` entry-point group (see
``docs/extending.md``). :func:`build_algorithms` makes one learner per group of a game.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib.metadata import entry_points

from omegaconf import DictConfig, OmegaConf

from rcmac.algorithms.base import Algorithm, GroupSpec, SoftLearnerConfig
from rcmac.checkpoint import load_checkpoint

ALGORITHMS: dict[str, type[Algorithm]] = {}
PLUGIN_GROUP = "rcmac.algorithms"
_plugin_errors: dict[str, str] = {}
_plugins: dict[str, type[Algorithm]] = {}


def register_algorithm(cls: type[Algorithm]) -> type[Algorithm]:
    """Class decorator: make ``cls`` available as ``algo=<cls.name>``."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} needs a non-empty `name`")
    old = ALGORITHMS.get(cls.name)
    if old is not None and (old.__module__, old.__qualname__) != (cls.__module__,
                                                                  cls.__qualname__):
        raise ValueError(f"algorithm name {cls.name!r} of {cls.__module__}.{cls.__qualname__} "
                         f"is taken by {old.__module__}.{old.__qualname__}; choose another")
    ALGORITHMS[cls.name] = cls
    return cls


def load_plugins() -> dict[str, type[Algorithm]]:
    """Import the algorithms of the ``rcmac.algorithms`` entry-point group into the registry.

    A plugin that fails to import is reported (by :func:`algorithm_class`, when asked for)
    and skipped: one broken package never stops the others. Returns every plugin loaded.
    """
    for ep in entry_points(group=PLUGIN_GROUP):
        if ep.name in ALGORITHMS or ep.name in _plugin_errors:
            continue
        try:
            cls = ep.load()
        except Exception as err:  # noqa: BLE001 - any import failure of a third-party package
            _plugin_errors[ep.name] = f"{ep.value}: {type(err).__name__}: {err}"
            continue
        if not (isinstance(cls, type) and issubclass(cls, Algorithm)):
            _plugin_errors[ep.name] = f"{ep.value} is not an rcmac Algorithm subclass"
            continue
        name = cls.name or ep.name
        if ALGORITHMS.setdefault(name, cls) is cls:  # (it may have registered itself)
            _plugins[name] = cls
        else:
            _plugin_errors[ep.name] = (f"{ep.value}: the name {name!r} is taken by "
                                       f"{ALGORITHMS[name].__module__}")
    return dict(_plugins)


def algorithm_class(name: str) -> type[Algorithm]:
    """The registered algorithm ``name`` (built in, registered, or an entry-point plugin)."""
    if name not in ALGORITHMS:
        load_plugins()
    if name not in ALGORITHMS:
        hint = (f"; the plugin failed to load: {_plugin_errors[name]}" if name in _plugin_errors
                else f" (plugins register in the {PLUGIN_GROUP!r} entry-point group, or name "
                     "the class with `_target_: package.module.Class`)")
        raise ValueError(f"unknown algorithm {name!r}; available: "
                         f"{', '.join(sorted(ALGORITHMS))}{hint}")
    return ALGORITHMS[name]


def _target_class(target: str, group: str) -> type[Algorithm]:
    from hydra.utils import get_class

    try:
        cls = get_class(target)
    except Exception as err:  # hydra's message says what failed to import
        raise ValueError(f"algo.{group}._target_={target!r} cannot be imported: {err}") from err
    if not (isinstance(cls, type) and issubclass(cls, Algorithm)):
        raise ValueError(f"algo.{group}._target_={target!r} is not an rcmac Algorithm subclass "
                         "(see docs/extending.md)")
    return cls


def parse_algo_config(cfg: Mapping | DictConfig, group: str):
    """Validate a group's algorithm config against its algorithm's schema; returns
    ``(class, config dataclass)``.

    The algorithm is ``name`` (looked up in the registry and the entry-point plugins) or,
    given ``_target_: package.module.Class``, that class. Unknown keys and wrong types fail
    here with the key named. A ``checkpoint`` key (a warm start) is not part of the schema
    and is ignored here (:func:`build_algorithms` reads it).
    """
    raw = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    raw.pop("checkpoint", None)
    target = raw.pop("_target_", None)
    if target:
        cls = _target_class(target, group)
        raw.setdefault("name", cls.name)
    else:
        if not raw.get("name"):
            raise ValueError(f"algo for group {group!r} needs a `name` (e.g. rcmac) or a "
                             "`_target_` class")
        cls = algorithm_class(raw["name"])
    name = raw["name"]
    if not getattr(cls, "learns", True):
        # a group that never learns has no networks or optimisers: the (soft) learners' keys that
        # presets set for both groups (num_cells, lr, gamma, ...) do not apply to it, so a
        # preset composes with agent@algo.<group>=scripted
        own = set(cls.config_class.__dataclass_fields__)
        for key in set(SoftLearnerConfig.__dataclass_fields__) - own:
            raw.pop(key, None)
    schema = OmegaConf.structured(cls.config_class)
    try:
        merged = OmegaConf.merge(schema, raw)
    except Exception as err:  # an unknown key or a wrong type
        key = getattr(err, "full_key", None)
        msg = (getattr(err, "msg", None) or str(err)).splitlines()[0]
        where = f"algo.{group}.{key}" if key else f"algo.{group}"
        raise ValueError(f"{where}: {msg} ({name} config)") from err
    try:
        return cls, OmegaConf.to_object(merged)
    except ValueError as err:  # the schema's range checks: "key=value: what is allowed"
        raise ValueError(f"algo.{group}.{str(err).splitlines()[0]}") from err


def build_algorithm(cfg: Mapping | DictConfig, spec: GroupSpec, device, env=None) -> Algorithm:
    """One group's learner from its config (see :func:`parse_algo_config`)."""
    cls, parsed = parse_algo_config(cfg, spec.group)
    if getattr(cls, "needs_env", False):
        algo = cls(spec, parsed, device, env=env)
    else:
        algo = cls(spec, parsed, device)
    residual = getattr(parsed, "residual", None)
    scale = getattr(parsed, "residual_scale", None)
    if residual and isinstance(scale, (list, tuple)) and len(scale) != spec.action_dim:
        raise ValueError(f"algo.{spec.group}.residual_scale={list(scale)}: one number per "
                         f"action component, {spec.action_dim} (forward speed, vertical speed, "
                         "heading)")
    if residual:
        algo.policy = residual_policy(spec.group, algo.policy, residual, scale, env)
    return algo


def residual_policy(group: str, policy, base: str, scale, env):
    """``policy`` as a correction on top of the scripted ``group`` player ``base``
    (``algo.<group>.residual``, :class:`~rcmac.policies.residual.ResidualPolicy`)."""
    from rcmac.policies import ResidualPolicy, scripted_player

    if env is None:
        raise ValueError(f"algo.{group}.residual={base!r}: building it needs the env")
    return ResidualPolicy(group, policy, scripted_player(group, base, f"algo.{group}.residual",
                                                         env), scale)


def build_algorithms(algo_cfg: Mapping, env, device, *,
                     warm_start: bool = True) -> dict[str, Algorithm]:
    """One algorithm instance per group of ``env`` (``env.group_map``), from
    ``algo_cfg[<group>]``. A group's ``checkpoint`` key loads its weights from an earlier run
    (``warm_start=False``: ignored, e.g. when the caller loads every group's weights itself)."""
    algos = {}
    for g in env.group_map:
        if g not in algo_cfg:
            raise ValueError(f"algo.{g} is missing: give each group an algorithm "
                             f"(e.g. algo=rcmac, or algo.{g}.name=scripted)")
        group_cfg = dict(algo_cfg[g])
        ckpt = group_cfg.pop("checkpoint", None) if warm_start else None
        algo = build_algorithm(group_cfg, GroupSpec.from_env(env, g), device, env=env)
        if ckpt:
            load_group_weights(algo, g, ckpt, device)
        algos[g] = algo
    return algos


def load_group_weights(algo: Algorithm, group: str, checkpoint, device) -> None:
    """Load ``group``'s weights from ``checkpoint`` (a file or a run folder) into ``algo``."""
    state = load_checkpoint(checkpoint, map_location=device)
    if group not in state["algorithms"]:
        raise ValueError(f"algo.{group}.checkpoint={checkpoint}: it holds no {group!r} group")
    try:
        algo.load_state_dict(state["algorithms"][group])
    except RuntimeError as err:
        raise ValueError(f"algo.{group}.checkpoint={state['path']} does not fit this "
                         f"{group} network (another scenario or width?): {err}") from err
