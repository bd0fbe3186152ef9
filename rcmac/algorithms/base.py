"""The algorithm interface: what one group's learner is, and the config every learner shares.

An :class:`Algorithm` owns everything one group needs to act and learn: its policy
(a ``TensorDictModuleBase`` reading ``(group, "observation")`` and writing
``(group, "action")``), its loss, one optimiser per network and the target
updates. The trainer owns the env, the collector and the replay buffers, and
calls :meth:`Algorithm.update` with minibatches of this group's transitions.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn

from rcmac.algorithms.updates import GradClipper
from rcmac.envs.groups import HUNTERS
from rcmac.modules import opponent_mask
from rcmac.modules.baselines import CentralCritic

#: ``newest(window, n)``: ``n`` uniform draws from the newest ``window`` transitions of this
#: group's replay (handed to :meth:`Algorithm.update` by the trainer, see ``needs_newest``)
NewestSampler = Callable[[int, int], TensorDictBase]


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

    @property
    def is_hunters(self) -> bool:
        return self.group == HUNTERS

    @classmethod
    def from_env(cls, env, group: str) -> GroupSpec:
        """The spec of ``group`` in ``env``; the sizes of every group from ``env.group_map``."""
        obs = env.observation_spec[group, "observation"].shape
        return cls(
            group=group, n_agents=obs[-2], observation_dim=obs[-1],
            action_dim=env.full_action_spec[group, "action"].shape[-1],
            state_dim=env.observation_spec["state"].shape[-1],
            group_sizes={g: len(agents) for g, agents in env.group_map.items()},
        )


class NonFiniteError(FloatingPointError):
    """A loss, gradient or parameter became NaN or infinite; the message names which."""


class Algorithm(nn.Module):
    """Base class of a group's learner. Subclasses set ``name`` and ``config_class``."""

    name: ClassVar[str] = ""
    config_class: ClassVar[type] = object
    #: per-agent keys the policy writes beside the action that the replay should keep
    extra_keys: ClassVar[tuple[str, ...]] = ()
    #: the replay should hold the others' actual next joint action ("next", group, "other_action")
    needs_next_other_action: bool = False
    #: :meth:`update` takes ``newest=``, a sampler of the newest transitions (RCMAC's prior)
    needs_newest: bool = False
    learns: bool = True

    def __init__(self, spec: GroupSpec, cfg: Any, device: torch.device):
        super().__init__()
        self.spec, self.cfg, self.device = spec, cfg, torch.device(device)

    policy: TensorDictModuleBase

    def update(self, batch: TensorDictBase,
               newest: NewestSampler | None = None) -> dict[str, torch.Tensor]:
        """One gradient step on a minibatch of this group's transitions; returns metrics.
        ``newest`` is given only to algorithms that set ``needs_newest``."""
        raise NotImplementedError

    #: the weight of the imitation term now (``train.imitate``, docs/training.md#imitation);
    #: the trainer sets it before each batch's updates
    imitation_weight: float = 0.0

    def deterministic_action(self, batch: TensorDictBase) -> torch.Tensor:
        """The group's deterministic action at the batch's states, ``[B, n_agents, action_dim]``,
        with the gradient reaching the actor only (the imitation term's input)."""
        raise NotImplementedError(f"{self.name}: has no actor to imitate with")

    def imitation_action(self, batch: TensorDictBase) -> torch.Tensor:
        """The action the imitation term pulls towards the guide's label: the deterministic
        action unless an algorithm says otherwise (RCMAC's ``imitate_at``)."""
        return self.deterministic_action(batch)

    def critic_value(self, batch: TensorDictBase) -> torch.Tensor:
        """The critic's ``Q(s, a_i, a_-i)`` at the batch's ``state``, ``(group, "action")`` and
        ``(group, "other_action")``, the minimum over twin critics, ``[*B, n_agents]``, in the
        critic's units (rewards times ``reward_scale``): what :mod:`rcmac.evaluation.calibration`
        compares with the returns of played games."""
        raise NotImplementedError(f"{self.name}: has no critic")

    #: the weight of the pull towards the group's own play in its won games
    #: (``train.self_imitate``, docs/training.md#self-imitation); the trainer sets it
    self_imitation_weight: float = 0.0

    #: the weight of the pull towards the panel's best policy (``train.anchor``,
    #: docs/training.md#anchor); the trainer sets it and labels the minibatch
    anchor_weight: float = 0.0

    def imitation_terms(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """``loss_imitation = w * mean sum_d (a_d - a_guide_d)^2`` (``a`` the
        :meth:`imitation_action`) and the unweighted
        ``imitation_mse``, where the batch holds the guide's labels ``(group, "guide_action")``
        (``train.imitate``; the mean over the states where ``(group, "guide_mask")`` is 1
        when the batch holds one); and ``loss_anchor = anchor_weight * mean sum_d (a_d - a_best_d)^2``
        (``a`` the :meth:`deterministic_action`) with ``anchor_mse``, where it holds the
        best policy's actions ``(group, "anchor_action")`` (``train.anchor``); and
        ``loss_self_imitation = self_imitation_weight * mean sum_d (a_d - a_played_d)^2``
        (``a`` the :meth:`imitation_action` at the kept observations) with
        ``self_imitation_mse``, where it holds steps of the group's won games
        ``(group, "self_observation")`` and ``(group, "self_action")``
        (``train.self_imitate``); nothing where it holds none of these."""
        out = {}
        label = batch.get((self.spec.group, "guide_action"), None)
        if label is not None:
            sq = (self.imitation_action(batch) - label).pow(2).sum(-1)
            mask = batch.get((self.spec.group, "guide_mask"), None)
            # (train.imitate's `against`: the mean over the labelled games' states alone)
            mse = sq.mean() if mask is None else (sq * mask).sum() / mask.sum().clamp_min(1.0)
            out.update(loss_imitation=self.imitation_weight * mse, imitation_mse=mse.detach())
        own = batch.get((self.spec.group, "self_action"), None)
        if own is not None:  # train.self_imitate: the group's own play in its won games
            obs = batch.get((self.spec.group, "self_observation"))
            kept = TensorDict({self.spec.group: TensorDict({"observation": obs}, obs.shape[:-1])},
                              obs.shape[:1])
            mse = (self.imitation_action(kept) - own).pow(2).sum(-1).mean()
            out.update(loss_self_imitation=self.self_imitation_weight * mse,
                       self_imitation_mse=mse.detach())
        best = batch.get((self.spec.group, "anchor_action"), None)
        if best is not None:
            mse = (self.deterministic_action(batch) - best).pow(2).sum(-1).mean()
            out.update(loss_anchor=self.anchor_weight * mse, anchor_mse=mse.detach())
        return out

    def actor_loc(self, batch: TensorDictBase) -> torch.Tensor:
        """The actor's pre-tanh mean ``loc`` at the batch's states, ``[B, n_agents,
        action_dim]``, with the gradient reaching the actor only (``loc_penalty``)."""
        raise NotImplementedError(f"{self.name}: has no tanh-Gaussian actor")

    def loc_terms(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        """``loss_loc = loc_penalty * mean sum_d relu(|loc_d| - loc_penalty_beyond)^2`` and
        the share of components beyond, ``loc_beyond``, where ``loc_penalty`` is set
        (docs/algorithm.md#loc-penalty); nothing where it is 0."""
        weight = getattr(self.cfg, "loc_penalty", 0.0)
        if not weight:
            return {}
        excess = (self.actor_loc(batch).abs() - self.cfg.loc_penalty_beyond).clamp_min(0.0)
        return {"loss_loc": weight * excess.pow(2).sum(-1).mean(),
                "loc_beyond": (excess > 0).float().mean().detach()}

    def scale_reward(self, batch: TensorDictBase) -> TensorDictBase:
        """The minibatch with its rewards times ``reward_scale`` (in place: a sampled batch is
        the learner's own copy, the replay is untouched)."""
        scale = getattr(self.cfg, "reward_scale", 1.0)
        if scale != 1.0:
            key = ("next", self.spec.group, "reward")
            batch.set(key, batch.get(key) * scale)
        return batch

    def after_collection(self, buffer) -> dict[str, float]:
        """Optional hook after each collected batch, with this group's replay buffer (read it,
        do not keep it: the trainer owns it); returns metrics to log."""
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
        # a wrong network name in grad_clip_per_network fails here, before training
        self.clipper = GradClipper(self._param_groups, self.grad_clip_limits())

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
        norms = self.clipper()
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
        updater = getattr(self, "target_updater", None)
        if updater is not None:
            updater.step()
        return {k: v.detach() for k, v in out.items()}

    def grad_clip_limits(self) -> dict[str, float]:
        """Each network's gradient-norm limit: ``grad_clip`` for all, replaced per network by
        ``grad_clip_per_network`` (e.g. ``{qvalue: 10, actor: 1}``); networks without a limit
        are left out."""
        default = getattr(self.cfg, "grad_clip", None)
        per = dict(getattr(self.cfg, "grad_clip_per_network", None) or {})
        unknown = sorted(set(per) - set(self._param_groups))
        if unknown:
            raise ValueError(f"algo.{self.spec.group}.grad_clip_per_network: unknown network(s) "
                             f"{unknown}; this algorithm's networks are "
                             f"{sorted(self._param_groups)}")
        limits = {k: per.get(k, default) for k in self._param_groups}
        return {k: v for k, v in limits.items() if v}

    def optimizer_state(self) -> dict:
        return {k: o.state_dict() for k, o in getattr(self, "optimizers", {}).items()}

    def load_optimizer_state(self, state: Mapping) -> None:
        for k, opt in getattr(self, "optimizers", {}).items():
            opt.load_state_dict(state[k])


# ------------------------------------------------------------ shared config
@dataclass
class LearnerConfig:
    """The fields every gradient-based learner shares; each algorithm's config inherits them."""

    name: str = ""
    lr: float = 3e-4
    gamma: float = 0.97
    tau: float = 0.005
    num_cells: list[int] = field(default_factory=lambda: [256, 256])
    activation: str = "relu"
    share_params: bool = True
    grad_clip: float | None = 10.0  # gradient-norm limit of every network (null: none)
    grad_clip_per_network: dict[str, float] = field(default_factory=dict)  # e.g. {actor: 1}
    # the critic's regression loss: l2 (0.5 (Q - y)^2, eq. 11 as printed) or smooth_l1
    # (Huber, delta 1: the +-100 outcomes' errors do not swamp the critic's steps)
    loss_function: str = "l2"
    # the critics regress on reward * reward_scale (docs/training.md#reward-scale): with the
    # +-100 outcomes and a Huber loss, a scale that keeps most TD errors under 1 makes the
    # critic learn the mean of its target rather than a median that ignores rare captures
    reward_scale: float = 1.0
    # n-step returns (docs/training.md#n-step): the replay's transitions sum n rewards and the
    # critic bootstraps gamma^n ahead, so a capture reaches the values n steps back per update
    n_step: int = 1
    frozen: bool = False
    # a learned correction on top of a scripted player of the group (docs/training.md#residual):
    # the action played is clip(a_scripted + residual_scale * a_actor, -1, 1); null: none.
    # residual_scale: one number, or one per action component (forward speed, vertical
    # speed, heading), 0 where the scripted player's action is kept as it is
    residual: str | None = None
    residual_scale: Any = 0.5

    def __post_init__(self):
        check_learner_config(self)
        from rcmac.policies.residual import check_residual_scale

        check_residual_scale(self.residual_scale)
        if not self.reward_scale > 0:
            raise ValueError(f"reward_scale={self.reward_scale}: must be > 0")
        if not (isinstance(self.n_step, int) and self.n_step >= 1):
            raise ValueError(f"n_step={self.n_step}: must be an integer >= 1")
        if self.loss_function not in ("l2", "smooth_l1"):
            raise ValueError(f"loss_function={self.loss_function!r}: one of l2, smooth_l1")


@dataclass
class SoftLearnerConfig(LearnerConfig):
    """A maximum-entropy learner (RCMAC, MASAC): the entropy weight alpha."""

    alpha_init: float = 0.2
    fixed_alpha: bool = False
    target_entropy: Any = "auto"
    # a pull on the actor's pre-tanh mean back inside |loc| <= loc_penalty_beyond
    # (docs/algorithm.md#loc-penalty): loss_loc = loc_penalty * mean sum_d
    # relu(|loc_d| - beyond)^2. Where tanh is flat (|loc| 4-8, a heading held at a full turn)
    # the critic's gradient reaches loc times 1 - tanh^2 ~ 1e-3..1e-7, so the actor cannot
    # learn to turn the other way; 0: off (the default)
    loc_penalty: float = 0.0
    loc_penalty_beyond: float = 2.0

    def __post_init__(self):
        super().__post_init__()
        if not self.alpha_init > 0:
            raise ValueError(f"alpha_init={self.alpha_init}: must be > 0")
        check_target_entropy(self.target_entropy)
        if not self.loc_penalty >= 0:
            raise ValueError(f"loc_penalty={self.loc_penalty}: must be >= 0 (0: off)")
        if not self.loc_penalty_beyond >= 0:
            raise ValueError(f"loc_penalty_beyond={self.loc_penalty_beyond}: must be >= 0, "
                             "the |loc| (before the tanh) where the pull begins")


def check_learner_config(cfg) -> None:
    """The range checks every gradient-based learner's config shares (``lr``, ``gamma``,
    ``tau``, ``num_cells``, ``grad_clip``); :class:`LearnerConfig` calls it."""
    from dataclasses import is_dataclass

    from rcmac.envs.params import check_finite

    if is_dataclass(cfg):
        check_finite(cfg)
    if not cfg.lr > 0:
        raise ValueError(f"lr={cfg.lr}: must be > 0")
    if not 0 < cfg.gamma <= 1:
        raise ValueError(f"gamma={cfg.gamma}: must be in (0, 1]")
    if not 0 < cfg.tau <= 1:
        raise ValueError(f"tau={cfg.tau}: must be in (0, 1]")
    if not cfg.num_cells or min(cfg.num_cells) < 1:
        raise ValueError(f"num_cells={cfg.num_cells}: positive layer widths")
    if cfg.grad_clip is not None and not cfg.grad_clip > 0:
        raise ValueError(f"grad_clip={cfg.grad_clip}: must be > 0, or null for no clipping")
    for k, v in (getattr(cfg, "grad_clip_per_network", None) or {}).items():
        if not v > 0:
            raise ValueError(f"grad_clip_per_network.{k}={v}: must be > 0")


def check_target_entropy(value) -> None:
    if value == "auto":
        return
    try:
        float(value)
    except (TypeError, ValueError):
        raise ValueError(f"target_entropy={value!r}: 'auto' (-action_dim) or a number") from None


def network_kwargs(cfg) -> dict[str, Any]:
    """The network shape a learner config gives (``share_params``, ``num_cells``,
    ``activation``), as keyword arguments of the :mod:`rcmac.modules` networks."""
    return dict(share_params=cfg.share_params, num_cells=tuple(cfg.num_cells),
                activation=cfg.activation)


def adam(params, lr: float, weight_decay: float = 0.0) -> torch.optim.Adam:
    """Adam, fused where the device supports it."""
    try:
        return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, fused=True)
    except (RuntimeError, TypeError):  # pragma: no cover - older builds / devices
        return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay)


def critic_module(spec: GroupSpec, net: dict, device) -> TensorDictModule:
    """A centralised critic ``Q_i(s, a_i, a_-i)`` for torchrl's losses (MASAC, MADDPG)."""
    g = spec.group
    critic = CentralCritic(spec.state_dim, spec.action_dim, spec.other_action_dim,
                           spec.n_agents, **net).to(device)
    return TensorDictModule(critic, in_keys=["state", (g, "action"), (g, "other_action")],
                            out_keys=[(g, "state_action_value")])


def set_group_keys(loss, group: str, **extra) -> None:
    """Point a torchrl loss at ``group``'s nested reward, done and value keys."""
    loss.set_keys(state_action_value=(group, "state_action_value"), reward=(group, "reward"),
                  done=(group, "done"), terminated=(group, "terminated"),
                  priority=(group, "td_error"), **extra)
