"""MADDPG for one group (Lowe et al. 2017): deterministic actors and centralised critics
``Q_i(s, a_i, a_-i)``, on torchrl's ``DDPGLoss``: the baseline the paper compares against.

The critic's target needs the others' next joint action ``a'_-i``. With ``infer_policies``
(the default) it is the mean of the approximate policies of the others,
``mu_hat(a'_-i | o'_i)``, fitted by :class:`rcmac.objectives.PolicyInferenceLoss` (MADDPG's
Sec. 4.2); without, the others' actual next actions stored by the trainer, as MASAC.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.objectives import DDPGLoss, ValueEstimators

from rcmac.algorithms.base import (
    Algorithm,
    GroupSpec,
    LearnerConfig,
    critic_module,
    network_kwargs,
    set_group_keys,
)
from rcmac.algorithms.registry import register_algorithm
from rcmac.algorithms.updates import FusedSoftUpdate
from rcmac.modules import CompetitorModel
from rcmac.modules.baselines import DeterministicActor, NoisyPolicy
from rcmac.objectives.policy_inference import PolicyInferenceLoss


@dataclass
class MADDPGConfig(LearnerConfig):
    """MADDPG for one group: deterministic actors, centralised critics (DDPGLoss)."""

    name: str = "maddpg"
    exploration_sigma: float = 0.1  # std of the Gaussian noise added to mu(o_i) while training
    infer_policies: bool = True  # fit approximate policies of the others (MADDPG Sec. 4.2)
    inference_entropy: float = 1e-3  # lambda of the entropy bonus of the approximate policies

    def __post_init__(self):
        super().__post_init__()
        if not self.exploration_sigma >= 0:
            raise ValueError(f"exploration_sigma={self.exploration_sigma}: must be >= 0")
        if not self.inference_entropy >= 0:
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
        self.loss = DDPGLoss(actor, critic_module(spec, net, device), delay_actor=True,
                             delay_value=True, loss_function=cfg.loss_function)
        set_group_keys(self.loss, g)
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma ** cfg.n_step)
        self.loss.to(device)
        self.target_updater = FusedSoftUpdate(self.loss, tau=cfg.tau)
        self.policy = NoisyPolicy(mu, observation_key=(g, "observation"),
                                  action_key=(g, "action"), sigma=cfg.exploration_sigma)
        self._mu = mu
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

    def update(self, batch: TensorDictBase, newest=None) -> dict[str, torch.Tensor]:
        batch = self.scale_reward(batch)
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
        out.update(self.imitation_terms(batch))
        return self.gradient_step(out)

    def deterministic_action(self, batch: TensorDictBase) -> torch.Tensor:
        return self._mu(batch.get((self.spec.group, "observation")))

    def critic_value(self, batch: TensorDictBase) -> torch.Tensor:
        """``Q(s, a_i, a_-i)`` of the one critic (DDPGLoss's online parameters)."""
        loss = self.loss
        td = batch.select(*loss.value_network.in_keys, strict=False)
        with loss.value_network_params.to_module(loss.value_network):
            td = loss.value_network(td)
        return td.get((self.spec.group, "state_action_value")).squeeze(-1)
