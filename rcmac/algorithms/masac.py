"""MASAC for one group: SAC with centralised twin critics ``Q(s, a_i, a_-i)``, on torchrl's
``SACLoss``. It is RCMAC without the competitor model and the prior (the ablation).

Its critic targets need the others' *next* joint action ``a'_-i``, which a group's learner
cannot compute (the opponents' policies belong to the other learner): it uses the others'
actual next actions, which the trainer stores with each transition as
``("next", group, "other_action")`` (``needs_next_other_action``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.modules import ProbabilisticActor, TanhNormal
from torchrl.objectives import SACLoss, ValueEstimators

from rcmac.algorithms.base import (
    Algorithm,
    GroupSpec,
    SoftLearnerConfig,
    critic_module,
    network_kwargs,
    set_group_keys,
)
from rcmac.algorithms.registry import register_algorithm
from rcmac.algorithms.updates import FusedSoftUpdate
from rcmac.modules.baselines import GaussianActor

#: what ``train.imitate`` pulls towards the guide's label (``algo.<group>.imitate_at``)
IMITATE_AT = ("mean", "sample")


@dataclass
class MASACConfig(SoftLearnerConfig):
    """MASAC for one group: SAC with centralised twin critics (RCMAC without rho and P)."""

    name: str = "masac"
    loss_function: str = "smooth_l1"  # torchrl SACLoss's default
    # what train.imitate scores: the actor's mean action (as it acts in a test, mean) or its
    # own reparameterised draw (sample: the action it plays in training games, so the pull
    # also shrinks the actor's spread; docs/training.md#imitation)
    imitate_at: str = "mean"

    def __post_init__(self):
        super().__post_init__()
        if self.imitate_at not in IMITATE_AT:
            raise ValueError(f"imitate_at={self.imitate_at!r}: one of {', '.join(IMITATE_AT)}")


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
        self.loss = SACLoss(actor, critic_module(spec, net, device), num_qvalue_nets=2,
                            alpha_init=cfg.alpha_init, fixed_alpha=cfg.fixed_alpha,
                            target_entropy=target_entropy, delay_qvalue=True,
                            loss_function=cfg.loss_function)
        set_group_keys(self.loss, g, action=(g, "action"))
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma ** cfg.n_step)
        _ = self.loss.target_entropy  # SACLoss makes this buffer lazily: make it now, so that
        # a fresh instance loads a checkpoint's state_dict (rcmac-eval, resume)
        self.loss.to(device)
        self.target_updater = FusedSoftUpdate(self.loss, tau=cfg.tau)
        self.policy = actor
        self._actor_net = actor_net
        self.learns = not cfg.frozen
        networks = {"actor": self.loss.actor_network_params,
                    "qvalue": self.loss.qvalue_network_params}
        if not cfg.fixed_alpha:
            networks["alpha"] = [self.loss.log_alpha]
        self.setup_optimizers(networks, lr=cfg.lr)

    def update(self, batch: TensorDictBase, newest=None) -> dict[str, torch.Tensor]:
        batch = self.scale_reward(batch)
        out = self.loss(batch)
        return self.gradient_step({**{k: out[k] for k in out.keys()},
                                   **self.imitation_terms(batch), **self.loc_terms(batch)})

    def actor_loc(self, batch: TensorDictBase) -> torch.Tensor:
        return self._actor_net(batch.get((self.spec.group, "observation")))[0]

    def deterministic_action(self, batch: TensorDictBase) -> torch.Tensor:
        loc, _ = self._actor_net(batch.get((self.spec.group, "observation")))
        return torch.tanh(loc)

    def imitation_action(self, batch: TensorDictBase) -> torch.Tensor:
        """The action ``train.imitate`` pulls: :meth:`deterministic_action`; with
        ``imitate_at=sample`` the actor's reparameterised draw ``tanh(loc + scale * eps)``,
        whose expected squared distance to the label is about the mean's plus the draw's variance,
        so the pull also narrows the actor where the guide is followed."""
        if self.cfg.imitate_at == "mean":
            return self.deterministic_action(batch)
        loc, scale = self._actor_net(batch.get((self.spec.group, "observation")))
        return torch.tanh(loc + scale * torch.randn_like(loc))

    def critic_value(self, batch: TensorDictBase) -> torch.Tensor:
        """``min_k Q_k(s, a_i, a_-i)`` of the twin critics (SACLoss's vmapped pair)."""
        loss = self.loss
        q = loss._vmap_qnetworkN0(batch.select(*loss.qvalue_network.in_keys, strict=False),
                                  loss.qvalue_network_params)
        return q.get((self.spec.group, "state_action_value")).squeeze(-1).min(0).values
