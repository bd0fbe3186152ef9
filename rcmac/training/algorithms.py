"""One learner per group: the algorithm interface, its registry, RCMAC and scripted play.

An :class:`Algorithm` owns everything one group needs to act and learn: its policy
(a ``TensorDictModuleBase`` reading ``(group, "observation")`` and writing
``(group, "action")``), its loss, one optimiser per network and the target
updates. The trainer owns the env, the collector and the replay buffers, and
calls :meth:`Algorithm.update` with minibatches of this group's transitions.

An algorithm is a class with a ``name``, a config dataclass ``config_class`` and
``__init__(spec, cfg, device)``; :func:`register_algorithm` adds it to the
registry, and plugins are discovered from the ``rcmac.algorithms`` entry-point
group (see ``docs/extending.md``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, ClassVar

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.objectives import SoftUpdate

from rcmac.modules import (
    CompetitorModel,
    CompetitorPrior,
    ConditionalActor,
    RCMACPolicy,
    TwinQCritic,
    opponent_mask,
)
from rcmac.objectives import RCMACLoss


@dataclass
class GroupSpec:
    """What an algorithm needs to know about its group and the game."""

    group: str
    n_agents: int
    observation_dim: int
    action_dim: int
    state_dim: int
    group_sizes: dict[str, int]

    @property
    def other_action_dim(self) -> int:
        return (sum(self.group_sizes.values()) - 1) * self.action_dim

    @property
    def opponent_mask(self) -> torch.Tensor:
        return opponent_mask(self.group_sizes, self.group, self.action_dim)

    @classmethod
    def from_env(cls, env, group: str) -> GroupSpec:
        obs = env.observation_spec[group, "observation"].shape
        return cls(
            group=group, n_agents=obs[-2], observation_dim=obs[-1],
            action_dim=env.full_action_spec[group, "action"].shape[-1],
            state_dim=env.observation_spec["state"].shape[-1],
            group_sizes={"hunters": env.n_hunters, "evader": 1},
        )


class Algorithm(nn.Module):
    """Base class of a group's learner. Subclasses set ``name`` and ``config_class``."""

    name: ClassVar[str] = ""
    config_class: ClassVar[type] = object
    #: per-agent keys the policy writes beside the action that the replay should keep
    extra_keys: ClassVar[tuple[str, ...]] = ()
    #: the replay should hold the others' actual next joint action ("next", group, "other_action")
    needs_next_other_action: bool = False
    learns: bool = True

    def __init__(self, spec: GroupSpec, cfg: Any, device: torch.device):
        super().__init__()
        self.spec, self.cfg, self.device = spec, cfg, torch.device(device)

    policy: TensorDictModuleBase

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """One gradient step on a minibatch of this group's transitions; returns metrics."""
        raise NotImplementedError

    def after_collection(self, buffer) -> dict[str, float]:
        """Hook after each collected batch (e.g. fit a prior on a window of the buffer)."""
        return {}

    # ---- shared by the gradient-based learners: one optimiser per network
    def setup_optimizers(self, networks: Mapping[str, Any], *, lr: float,
                         weight_decay: Mapping[str, float] | None = None) -> None:
        """One (fused) Adam per network; ``networks`` maps a name to its parameters."""
        wd = dict(weight_decay or {})
        self._param_groups = {
            k: list(p.values(True, True)) if isinstance(p, TensorDictBase) else list(p)
            for k, p in networks.items()
        }
        self.optimizers = {k: adam(p, lr, wd.get(k, 0.0)) for k, p in self._param_groups.items()}
        self.__dict__.pop("_clip_limits", None)
        self.__dict__.pop("_clip_layout", None)
        self.grad_clip_limits()  # a wrong network name fails here, before training

    def gradient_step(self, out: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Sum the ``loss_*`` entries of ``out``, one backward, clip each network's gradient,
        step every optimiser and the target networks; returns ``out`` detached (the update's
        metrics).

        Each loss term must reach only its own network's parameters (the loss modules detach
        the rest), so a single backward of the sum gives every network its own gradient.
        A non-finite loss or gradient raises :class:`NonFiniteError` naming it, before any
        parameter moves (one host sync per update for the check).
        """
        names = [k for k in out if k.startswith("loss_")]
        losses = torch.stack([out[k] for k in names])
        for opt in self.optimizers.values():
            opt.zero_grad(set_to_none=True)
        losses.sum().backward()
        norms = self._clip_gradients()
        # one host sync for the whole check, before any parameter moves
        if not bool(torch.isfinite(torch.cat((losses.detach(), norms))).all()):
            bad = [f"{k}={float(out[k].detach())}" for k in names
                   if not torch.isfinite(out[k])]
            if bad:
                raise NonFiniteError(f"non-finite loss {', '.join(bad)}")
            bad = [f"{k} (norm {float(n)})" for k, n in zip(self._param_groups, norms,
                                                           strict=True) if not torch.isfinite(n)]
            raise NonFiniteError(f"non-finite gradient of the {', '.join(bad)} network(s), "
                                 f"from {', '.join(names)}")
        for opt in self.optimizers.values():
            opt.step()
        self.soft_update()
        return {k: v.detach() for k, v in out.items()}

    def _clip_gradients(self) -> torch.Tensor:
        """Every network's gradient norm (before clipping), ``[networks]``; gradients of the
        networks with a limit scaled as ``clip_grad_norm_`` does, in a handful of fused
        operations for all networks at once."""
        limits = self.grad_clip_limits()
        names = list(self._param_groups)
        grads, owner = [], []
        for i, k in enumerate(names):
            for p in self._param_groups[k]:
                if p.grad is not None:
                    grads.append(p.grad)
                    owner.append(i)
        if not grads:
            return torch.zeros(len(names), device=self.device)
        per_tensor = torch.stack(torch._foreach_norm(grads))
        # which network each gradient belongs to, and the limits: built once per layout
        layout = (tuple(owner), per_tensor.device, per_tensor.dtype)
        cached = self.__dict__.get("_clip_layout")
        if cached is None or cached[0] != layout:
            limit = torch.tensor([limits.get(k, math.inf) for k in names],
                                 device=per_tensor.device, dtype=per_tensor.dtype)
            cached = self.__dict__["_clip_layout"] = (
                layout, torch.tensor(owner, device=per_tensor.device), limit)
        _, owner_t, limit = cached
        norms = torch.zeros(len(names), device=per_tensor.device, dtype=per_tensor.dtype)
        norms = norms.index_add_(0, owner_t, per_tensor.square()).sqrt()
        if limits:
            coef = (limit / (norms + 1e-6)).clamp(max=1.0)  # as clip_grad_norm_
            torch._foreach_mul_(grads, list(coef[owner_t].unbind()))
        return norms

    def soft_update(self) -> None:
        """Polyak-average the target networks (``target_updater``'s tau) in one fused
        operation over every target tensor; falls back to the updater's own step."""
        updater = getattr(self, "target_updater", None)
        if updater is None:
            return
        if not isinstance(updater, SoftUpdate):
            updater.step()
            return
        pairs = self.__dict__.get("_soft_pairs")
        if pairs is None or not _pairs_current(pairs, updater.loss_module):
            pairs = self.__dict__["_soft_pairs"] = _target_pairs(updater.loss_module)
        if not pairs[0]:
            updater.step()
            return
        torch._foreach_lerp_(pairs[0], pairs[1], 1.0 - updater.eps)

    def grad_clip_limits(self) -> dict[str, float]:
        """Each network's gradient-norm limit: ``grad_clip`` for all, replaced per network by
        ``grad_clip_per_network`` (e.g. ``{qvalue: 10, actor: 1}``)."""
        cache = self.__dict__.get("_clip_limits")
        if cache is not None:
            return cache
        default = getattr(self.cfg, "grad_clip", None)
        per = dict(getattr(self.cfg, "grad_clip_per_network", None) or {})
        unknown = sorted(set(per) - set(self._param_groups))
        if unknown:
            raise ValueError(f"algo.{self.spec.group}.grad_clip_per_network: unknown network(s) "
                             f"{unknown}; this algorithm's networks are "
                             f"{sorted(self._param_groups)}")
        limits = {k: per.get(k, default) for k in self._param_groups}
        self._clip_limits = {k: v for k, v in limits.items() if v}
        return self._clip_limits

    def optimizer_state(self) -> dict:
        return {k: o.state_dict() for k, o in getattr(self, "optimizers", {}).items()}


def _target_pairs(loss) -> tuple[list[torch.Tensor], list[torch.Tensor], tuple | None]:
    """``(targets, sources, probe)``: the leaves of each ``target_<net>_params`` of a torchrl
    loss and of its ``<net>_params``, key by key, where the two are distinct tensors;
    ``probe`` names the first target leaf (to tell when the loss's tensors were replaced,
    e.g. by ``loss.to(...)``)."""
    targets: list[torch.Tensor] = []
    sources: list[torch.Tensor] = []
    probe = None
    if loss is None:
        return targets, sources, probe
    modules = getattr(loss, "_modules", {})
    for name, tgt in modules.items():  # (torchrl keeps real target copies as submodules)
        if not (name.startswith("target_") and name.endswith("_params")):
            continue
        src = modules.get(name.removeprefix("target_"))
        if not (isinstance(tgt, TensorDictBase) and isinstance(src, TensorDictBase)):
            continue
        t_flat, s_flat = tgt.flatten_keys("."), src.flatten_keys(".")
        for key, t in t_flat.items():
            s = s_flat.get(key, None)
            if s is None or t.data_ptr() == s.data_ptr() or t.requires_grad:
                continue
            if probe is None:
                probe = (name, key, t.data_ptr(), s.data_ptr())
            targets.append(t.data)
            sources.append(s.data)
    return targets, sources, probe


def _pairs_current(pairs, loss) -> bool:
    """Are the cached pairs still the loss's own tensors (one leaf checked)?"""
    probe = pairs[2]
    if probe is None:
        return True
    name, key, t_ptr, s_ptr = probe
    tgt = loss._modules.get(name)
    src = loss._modules.get(name.removeprefix("target_"))
    if tgt is None or src is None:
        return False
    nested = tuple(key.split("."))
    t, s = tgt.get(nested, None), src.get(nested, None)
    return t is not None and s is not None and (t.data_ptr(), s.data_ptr()) == (t_ptr, s_ptr)


class NonFiniteError(FloatingPointError):
    """A loss, gradient or parameter became NaN or infinite; the message names which."""


ALGORITHMS: dict[str, type[Algorithm]] = {}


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


PLUGIN_GROUP = "rcmac.algorithms"
_plugin_errors: dict[str, str] = {}
_plugins: dict[str, type[Algorithm]] = {}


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
    """Validate a group's algorithm config against its algorithm's schema.

    The algorithm is ``name`` (looked up in the registry and the entry-point plugins) or,
    given ``_target_: package.module.Class``, that class. Unknown keys and wrong types fail
    here with the key named.
    """
    raw = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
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
    cls, parsed = parse_algo_config(cfg, spec.group)
    if getattr(cls, "needs_env", False):
        return cls(spec, parsed, device, env=env)
    return cls(spec, parsed, device)


def adam(params, lr: float, weight_decay: float = 0.0) -> torch.optim.Adam:
    """Adam, fused where the device supports it."""
    try:
        return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, fused=True)
    except (RuntimeError, TypeError):  # pragma: no cover - older builds / devices
        return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay)


def check_learner_config(cfg) -> None:
    """The range checks every gradient-based learner's config shares (``lr``, ``gamma``,
    ``tau``, ``num_cells``, ``grad_clip``): call it from the config's ``__post_init__``."""
    if cfg.lr <= 0:
        raise ValueError(f"lr={cfg.lr}: must be > 0")
    if not 0 < cfg.gamma <= 1:
        raise ValueError(f"gamma={cfg.gamma}: must be in (0, 1]")
    if not 0 < cfg.tau <= 1:
        raise ValueError(f"tau={cfg.tau}: must be in (0, 1]")
    if not cfg.num_cells or min(cfg.num_cells) < 1:
        raise ValueError(f"num_cells={cfg.num_cells}: positive layer widths")
    if cfg.grad_clip is not None and cfg.grad_clip <= 0:
        raise ValueError(f"grad_clip={cfg.grad_clip}: must be > 0, or null for no clipping")
    for k, v in (getattr(cfg, "grad_clip_per_network", None) or {}).items():
        if v <= 0:
            raise ValueError(f"grad_clip_per_network.{k}={v}: must be > 0")


def network_kwargs(cfg) -> dict[str, Any]:
    """The network shape a learner config gives (``share_params``, ``num_cells``,
    ``activation``), as keyword arguments of the :mod:`rcmac.modules` networks."""
    return dict(share_params=cfg.share_params, num_cells=tuple(cfg.num_cells),
                activation=cfg.activation)


def _check_target_entropy(value) -> None:
    if value == "auto":
        return
    try:
        float(value)
    except (TypeError, ValueError):
        raise ValueError(f"target_entropy={value!r}: 'auto' (-action_dim) or a number") from None


# ------------------------------------------------------------------------- RCMAC
@dataclass
class RCMACConfig:
    """RCMAC hyperparameters for one group (SPEC 3.1, paper Table 1 where it has them)."""

    name: str = "rcmac"
    lr: float = 3e-4
    gamma: float = 0.97
    tau: float = 0.005
    beta: float = 1.0
    alpha_init: float = 0.2
    fixed_alpha: bool = False
    target_entropy: Any = "auto"
    rho_action: str = "fresh"
    competitor_mode: str = "paper"
    num_cells: list[int] = field(default_factory=lambda: [256, 256])
    activation: str = "relu"
    share_params: bool = True
    grad_clip: float | None = 10.0  # gradient-norm limit of every network (null: none)
    grad_clip_per_network: dict[str, float] = field(default_factory=dict)  # e.g. {actor: 1}
    prior_window: int | None = 1024  # fit P on this many newest transitions (None: minibatch)
    prior_weight_decay: float = 1e-4
    frozen: bool = False

    def __post_init__(self):
        check_learner_config(self)
        if self.prior_window is not None and self.prior_window < 1:
            raise ValueError(f"prior_window={self.prior_window}: >= 1, or null for the minibatch")
        for key, allowed in (("rho_action", ("fresh", "buffer")),
                             ("competitor_mode", ("paper", "adversarial"))):
            if getattr(self, key) not in allowed:
                raise ValueError(f"{key}={getattr(self, key)!r}: one of {', '.join(allowed)}")
        if self.alpha_init <= 0:
            raise ValueError(f"alpha_init={self.alpha_init}: must be > 0")
        if self.prior_weight_decay < 0:
            raise ValueError(f"prior_weight_decay={self.prior_weight_decay}: must be >= 0")
        _check_target_entropy(self.target_entropy)


@register_algorithm
class RCMAC(Algorithm):
    """RCMAC for one group: conditional actor, competitor model, prior, twin critics."""

    name = "rcmac"
    config_class = RCMACConfig
    extra_keys = ("predicted_other_action",)

    def __init__(self, spec: GroupSpec, cfg: RCMACConfig, device):
        super().__init__(spec, cfg, device)
        net = network_kwargs(cfg)
        o, a, oa, n = spec.observation_dim, spec.action_dim, spec.other_action_dim, spec.n_agents
        actor = ConditionalActor(o, a, oa, n, **net).to(device)
        competitor = CompetitorModel(o, oa, n, **net).to(device)
        prior = CompetitorPrior(o, oa, n, **net).to(device)
        critic = TwinQCritic(spec.state_dim, a, oa, n, **net).to(device)
        self.loss = RCMACLoss(
            actor, competitor, prior, critic, group=spec.group, gamma=cfg.gamma, beta=cfg.beta,
            alpha_init=cfg.alpha_init, fixed_alpha=cfg.fixed_alpha,
            target_entropy=cfg.target_entropy, rho_action=cfg.rho_action,
            competitor_mode=cfg.competitor_mode, opponent_mask=spec.opponent_mask,
            prior_in_forward=cfg.prior_window is None,
        ).to(device)
        self.target_updater = SoftUpdate(self.loss, tau=cfg.tau)
        self.policy = RCMACPolicy(actor, competitor, group=spec.group)
        self.learns = not cfg.frozen
        groups = {
            "actor": self.loss.actor_network_params,
            "competitor": self.loss.competitor_network_params,
            "prior": self.loss.prior_network_params,
            "qvalue": self.loss.qvalue_network_params,
        }
        if not cfg.fixed_alpha:
            groups["alpha"] = [self.loss.log_alpha]
        self.setup_optimizers(groups, lr=cfg.lr, weight_decay={"prior": cfg.prior_weight_decay})
        self._buffer = None

    def after_collection(self, buffer) -> dict[str, float]:
        self._buffer = buffer  # the prior's window is read from it at each update
        return {}

    def _recent(self, batch_size: int):
        """A uniform draw from the newest ``prior_window`` transitions of the buffer (SPEC 3.1)."""
        buf = self._buffer
        n = min(len(buf), self.cfg.prior_window)
        capacity = len(buf.storage) if len(buf) < buf.storage.max_size else buf.storage.max_size
        back = torch.randint(n, (batch_size,), device=self.device)
        newest = (buf.write_count - 1 - back) % capacity
        return buf.storage[newest]

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        out = dict(self.loss(batch, fused=True).items())  # one pi + Q pass for J_pi, J_rho
        if self.cfg.prior_window is not None and self._buffer is not None:
            out["loss_prior"] = self.loss.prior_loss(self._recent(batch.shape[0]))  # J_P
        return self.gradient_step(out)


# ---------------------------------------------------------------------- scripted
@dataclass
class ScriptedConfig:
    """A hand-written policy for the group (no learning): see ``docs/baselines.md``."""

    name: str = "scripted"
    # hunters: pursuit | intercept (default intercept); evader: straight | potential (straight)
    policy: str | None = None
    kwargs: dict[str, Any] = field(default_factory=dict)


@register_algorithm
class Scripted(Algorithm):
    """Plays a scripted policy from :mod:`rcmac.policies`; never learns."""

    name = "scripted"
    config_class = ScriptedConfig
    needs_env = True
    learns = False

    def __init__(self, spec: GroupSpec, cfg: ScriptedConfig, device, env=None):
        super().__init__(spec, cfg, device)
        from rcmac.policies import EVADER_POLICIES, HUNTER_POLICIES

        hunters = spec.group == "hunters"
        table = HUNTER_POLICIES if hunters else EVADER_POLICIES
        name = cfg.policy or ("intercept" if hunters else "straight")
        if name not in table:
            raise ValueError(f"scripted policy {name!r} for {spec.group}: choose one of "
                             f"{sorted(table)}")
        self.policy = table[name].from_env(env, **dict(cfg.kwargs))

    def update(self, batch):  # pragma: no cover - never called: learns is False
        return {}



from rcmac.training import baselines as _baselines  # noqa: E402,F401  (registers masac, maddpg)
