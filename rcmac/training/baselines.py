"""The baselines of the paper's comparison (SPEC 3.2): MASAC and MADDPG, on TorchRL's losses.

Both use centralised critics ``Q_i(s, a_i, a_-i)`` that see every agent of both groups.
Their critic targets need the others' *next* joint action ``a'_-i``, which a group's
learner cannot compute (the opponents' policies belong to the other learner):

* MASAC uses the others' actual next actions, which the trainer stores with each
  transition as ``("next", group, "other_action")`` (``needs_next_other_action``); at the
  end of a game (no next step) it repeats the last one.
* MADDPG, with ``infer_policies`` (the default), uses the mean of its approximate
  policies of the others, ``mu_hat(a'_-i | o'_i)``, as in MADDPG's Sec. 4.2; without,
  the stored next actions as MASAC.

MASAC is RCMAC without the competitor model and the prior (the ablation); MADDPG is the
baseline the paper compares against.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.modules import ProbabilisticActor, TanhNormal
from torchrl.objectives import DDPGLoss, SACLoss, SoftUpdate, ValueEstimators

from rcmac.modules import CompetitorModel
from rcmac.modules.baselines import CentralCritic, DeterministicActor, GaussianActor, NoisyPolicy
from rcmac.objectives.policy_inference import PolicyInferenceLoss
from rcmac.training.algorithms import (
    Algorithm,
    GroupSpec,
    _check_target_entropy,
    check_learner_config,
    network_kwargs,
    register_algorithm,
)


@dataclass
class _CommonConfig:
    lr: float = 3e-4
    gamma: float = 0.97
    tau: float = 0.005
    num_cells: list[int] = field(default_factory=lambda: [256, 256])
    activation: str = "relu"
    share_params: bool = True
    grad_clip: float | None = 10.0  # gradient-norm limit of every network (null: none)
    grad_clip_per_network: dict[str, float] = field(default_factory=dict)  # e.g. {actor: 1}
    frozen: bool = False

    def __post_init__(self):
        check_learner_config(self)


def _critic_module(spec: GroupSpec, net: dict, device) -> TensorDictModule:
    g = spec.group
    critic = CentralCritic(spec.state_dim, spec.action_dim, spec.other_action_dim,
                           spec.n_agents, **net).to(device)
    return TensorDictModule(critic, in_keys=["state", (g, "action"), (g, "other_action")],
                            out_keys=[(g, "state_action_value")])


def _group_keys(loss, group: str, **extra) -> None:
    loss.set_keys(state_action_value=(group, "state_action_value"), reward=(group, "reward"),
                  done=(group, "done"), terminated=(group, "terminated"),
                  priority=(group, "td_error"), **extra)


# -------------------------------------------------------------------------- MASAC
@dataclass
class MASACConfig(_CommonConfig):
    """MASAC for one group: SAC with centralised twin critics (RCMAC without rho and P)."""

    name: str = "masac"
    alpha_init: float = 0.2
    fixed_alpha: bool = False
    target_entropy: Any = "auto"

    def __post_init__(self):
        super().__post_init__()
        if self.alpha_init <= 0:
            raise ValueError(f"alpha_init={self.alpha_init}: must be > 0")
        _check_target_entropy(self.target_entropy)


@register_algorithm
class MASAC(Algorithm):
    """SAC (``torchrl.objectives.SACLoss``) with critics ``Q(s, a_i, a_-i)``."""

    name = "masac"
    config_class = MASACConfig
    needs_next_other_action = True

    def __init__(self, spec: GroupSpec, cfg: MASACConfig, device):
        super().__init__(spec, cfg, device)
        g = spec.group
        net = network_kwargs(cfg)
        actor_net = GaussianActor(spec.observation_dim, spec.action_dim, spec.n_agents,
                                  **net).to(device)
        actor = ProbabilisticActor(
            TensorDictModule(actor_net, in_keys=[(g, "observation")],
                             out_keys=[(g, "loc"), (g, "scale")]),
            in_keys={"loc": (g, "loc"), "scale": (g, "scale")}, out_keys=[(g, "action")],
            distribution_class=TanhNormal, distribution_kwargs={"low": -1.0, "high": 1.0},
        )
        target_entropy = (-float(spec.action_dim) if cfg.target_entropy == "auto"
                          else float(cfg.target_entropy))
        self.loss = SACLoss(actor, _critic_module(spec, net, device), num_qvalue_nets=2,
                            alpha_init=cfg.alpha_init, fixed_alpha=cfg.fixed_alpha,
                            target_entropy=target_entropy, delay_qvalue=True)
        _group_keys(self.loss, g, action=(g, "action"))
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma)
        _ = self.loss.target_entropy  # SACLoss makes this buffer lazily: make it now, so that
        # a fresh instance loads a checkpoint's state_dict (rcmac-eval, resume)
        self.loss.to(device)
        self.target_updater = SoftUpdate(self.loss, tau=cfg.tau)
        self.policy = actor
        self.learns = not cfg.frozen
        networks = {"actor": self.loss.actor_network_params,
                    "qvalue": self.loss.qvalue_network_params}
        if not cfg.fixed_alpha:
            networks["alpha"] = [self.loss.log_alpha]
        self.setup_optimizers(networks, lr=cfg.lr)

    def update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        out = self.loss(batch)
        return self.gradient_step({k: out[k] for k in out.keys()})


# ------------------------------------------------------------------------- MADDPG
@dataclass
class MADDPGConfig(_CommonConfig):
    """MADDPG for one group: deterministic actors, centralised critics (DDPGLoss)."""

    name: str = "maddpg"
    exploration_sigma: float = 0.1  # std of the Gaussian noise added to mu(o_i) while training
    infer_policies: bool = True  # fit approximate policies of the others (MADDPG Sec. 4.2)
    inference_entropy: float = 1e-3  # lambda of the entropy bonus of the approximate policies

    def __post_init__(self):
        super().__post_init__()
        if self.exploration_sigma < 0:
            raise ValueError(f"exploration_sigma={self.exploration_sigma}: must be >= 0")
        if self.inference_entropy < 0:
            raise ValueError(f"inference_entropy={self.inference_entropy}: must be >= 0")


@register_algorithm
class MADDPG(Algorithm):
    """MADDPG (``torchrl.objectives.DDPGLoss``) with critics ``Q(s, a_i, a_-i)``."""

    name = "maddpg"
    config_class = MADDPGConfig

    def __init__(self, spec: GroupSpec, cfg: MADDPGConfig, device):
        super().__init__(spec, cfg, device)
        g = spec.group
        net = network_kwargs(cfg)
        mu = DeterministicActor(spec.observation_dim, spec.action_dim, spec.n_agents,
                                **net).to(device)
        actor = TensorDictModule(mu, in_keys=[(g, "observation")], out_keys=[(g, "action")])
        self.loss = DDPGLoss(actor, _critic_module(spec, net, device), delay_actor=True,
                             delay_value=True)
        _group_keys(self.loss, g)
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma)
        self.loss.to(device)
        self.target_updater = SoftUpdate(self.loss, tau=cfg.tau)
        self.policy = NoisyPolicy(mu, observation_key=(g, "observation"),
                                  action_key=(g, "action"), sigma=cfg.exploration_sigma)
        self.learns = not cfg.frozen
        networks = {"actor": self.loss.actor_network_params,
                    "qvalue": self.loss.value_network_params}
        self.inference = None
        if cfg.infer_policies:
            approx = CompetitorModel(spec.observation_dim, spec.other_action_dim, spec.n_agents,
                                     **net).to(device)
            self.inference = PolicyInferenceLoss(
                approx, group=g, entropy_coef=cfg.inference_entropy,
                opponent_mask=spec.opponent_mask).to(device)
            networks["approx_policy"] = self.inference.approx_policy_network_params
        self.setup_optimizers(networks, lr=cfg.lr)

    @property
    def needs_next_other_action(self) -> bool:
        return not self.cfg.infer_policies

    def update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        g = self.spec.group
        out = {}
        if self.inference is not None:
            # a'_-i for the critic's target: the approximate policies' mean at o'_i
            batch.set(("next", g, "other_action"),
                      self.inference.mean_action(batch.get(("next", g, "observation"))))
            out.update(self.inference(batch).items())
        ddpg = self.loss(batch)
        out.update(loss_actor=ddpg["loss_actor"], loss_value=ddpg["loss_value"],
                   qvalue=ddpg["pred_value"].mean(), target_value=ddpg["target_value"].mean())
        return self.gradient_step(out)
