"""RCMAC for one group (paper Sec. 2.3-2.4, Algorithm 1): conditional actor, competitor
model, prior and twin soft critics, trained by :class:`rcmac.objectives.RCMACLoss`.

The choices the paper leaves open are in ``docs/algorithm.md`` ("Points the paper leaves
open"); the defaults follow the paper's Table 1 where it has them.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase

from rcmac.algorithms.base import (
    Algorithm,
    GroupSpec,
    NewestSampler,
    SoftLearnerConfig,
    network_kwargs,
)
from rcmac.algorithms.registry import register_algorithm
from rcmac.algorithms.updates import FusedSoftUpdate
from rcmac.modules import (
    CompetitorModel,
    CompetitorPrior,
    ConditionalActor,
    RCMACPolicy,
    TwinQCritic,
)
from rcmac.objectives import RCMACLoss
from rcmac.objectives.rcmac import (
    ACTOR_OTHER_ACTIONS,
    COMPETITOR_MODES,
    RHO_ACTIONS,
    TARGET_OTHER_ACTIONS,
)

IMITATE_AT = ("rho_mean", "rho_draw", "sample")


@dataclass
class RCMACConfig(SoftLearnerConfig):
    """RCMAC hyperparameters for one group (docs/algorithm.md; paper Table 1 where it has
    them)."""

    name: str = "rcmac"
    beta: float = 1.0  # weight of log rho - log P in the target and J_rho
    rho_action: str = "fresh"  # a_i in J_rho: a fresh pi sample, or the buffer's
    competitor_mode: str = "paper"  # paper | adversarial (the opponents' slice of rho)
    prior_window: int | None = 1024  # fit P on this many newest transitions (None: minibatch)
    prior_weight_decay: float = 1e-4
    # a'_-i in the critic's target: rho (the paper, eq. 12) or buffer (the others' actual next
    # joint action, as MASAC's target; the replay then stores it)
    target_other_action: str = "rho"
    # where the actor's loss evaluates Q: at rho's draw it is conditioned on (eq. 15), or at
    # the others' actual a_-i from the replay (docs/algorithm.md#actor-other-action)
    actor_other_action: str = "rho"
    # false: the actor gets zeros in place of rho's draw (an ablation of the conditioning)
    actor_conditioned: bool = True
    # what train.imitate scores: the actor's mean action conditioned on rho's mean (as it
    # acts in a test, rho_mean) or on a fresh draw of rho (rho_draw), or the actor's own
    # reparameterised draw at a fresh draw of rho (sample: the action it plays in training
    # games, so the pull also shrinks the actor's spread; docs/training.md#imitation)
    imitate_at: str = "rho_mean"
    # one entropy weight per action component, each towards target_entropy / action_dim for
    # its own component (docs/algorithm.md#alpha-per-component): a saturated heading's very
    # negative entropy then leaves no room for a wide spread on the speeds
    alpha_per_component: bool = False

    def __post_init__(self):
        super().__post_init__()
        if self.prior_window is not None and self.prior_window < 1:
            raise ValueError(f"prior_window={self.prior_window}: >= 1, or null for the minibatch")
        for key, allowed in (("rho_action", RHO_ACTIONS),
                             ("competitor_mode", COMPETITOR_MODES),
                             ("target_other_action", TARGET_OTHER_ACTIONS),
                             ("actor_other_action", ACTOR_OTHER_ACTIONS),
                             ("imitate_at", IMITATE_AT)):
            if getattr(self, key) not in allowed:
                raise ValueError(f"{key}={getattr(self, key)!r}: one of {', '.join(allowed)}")
        if not self.prior_weight_decay >= 0:
            raise ValueError(f"prior_weight_decay={self.prior_weight_decay}: must be >= 0")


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
        actor = ConditionalActor(o, a, oa, n, conditioned=cfg.actor_conditioned, **net).to(device)
        competitor = CompetitorModel(o, oa, n, **net).to(device)
        prior = CompetitorPrior(o, oa, n, **net).to(device)
        critic = TwinQCritic(spec.state_dim, a, oa, n, **net).to(device)
        self.loss = RCMACLoss(
            actor, competitor, prior, critic, group=spec.group,
            gamma=cfg.gamma ** cfg.n_step, beta=cfg.beta,  # n-step: the bootstrap's gamma^n
            alpha_init=cfg.alpha_init, fixed_alpha=cfg.fixed_alpha,
            target_entropy=cfg.target_entropy, alpha_per_component=cfg.alpha_per_component,
            rho_action=cfg.rho_action,
            competitor_mode=cfg.competitor_mode, opponent_mask=spec.opponent_mask,
            prior_in_forward=cfg.prior_window is None, loss_function=cfg.loss_function,
            target_other_action=cfg.target_other_action,
            actor_other_action=cfg.actor_other_action,
        ).to(device)
        # the buffer's next a'_-i for the target: the replay adds it (as for MASAC)
        self.needs_next_other_action = cfg.target_other_action == "buffer"
        self.target_updater = FusedSoftUpdate(self.loss, tau=cfg.tau)
        self.policy = RCMACPolicy(actor, competitor, group=spec.group)
        self._actor, self._competitor = actor, competitor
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

    @property
    def needs_newest(self) -> bool:
        """The prior is fitted on the newest ``prior_window`` transitions (docs/algorithm.md)."""
        return self.cfg.prior_window is not None

    def update(self, batch: TensorDictBase,
               newest: NewestSampler | None = None) -> dict[str, float]:
        batch = self.scale_reward(batch)
        out = dict(self.loss(batch, fused=True).items())  # one pi + Q pass for J_pi, J_rho
        out.update(self.imitation_terms(batch))
        out.update(self.loc_terms(batch))
        if newest is not None and self.cfg.prior_window is not None:
            out["loss_prior"] = self.loss.prior_loss(  # J_P on the newest window
                newest(self.cfg.prior_window, batch.shape[0]))
        return self.gradient_step(out)

    def deterministic_action(self, batch: TensorDictBase):
        """``tanh(loc_pi(o_i, â_-i))`` with ``â_-i = tanh(loc_rho(o_i))`` (as it acts in a test),
        rho's draw detached: the imitation term trains the actor only."""
        return self._actor_action(batch, rho_mean=True)

    def imitation_action(self, batch: TensorDictBase):
        """The action ``train.imitate`` pulls: :meth:`deterministic_action`; with
        ``imitate_at=rho_draw`` the actor's mean at a fresh draw ``â_-i`` of rho (detached),
        the input the actor acts on in training games; with ``imitate_at=sample`` the actor's
        reparameterised draw at such a draw of rho, the action it plays in training games:
        the expected squared distance of a draw to the label is the mean's plus the draw's
        variance, so the pull also narrows the actor where the guide is followed."""
        at = self.cfg.imitate_at
        return self._actor_action(batch, rho_mean=at == "rho_mean", sampled=at == "sample")

    def _actor_action(self, batch: TensorDictBase, rho_mean: bool, sampled: bool = False):
        obs = batch.get((self.spec.group, "observation"))
        with torch.no_grad():
            predicted = self._competitor.sample(obs, deterministic=rho_mean).action
        return self._actor.sample(obs, predicted, deterministic=not sampled).action

    def actor_loc(self, batch: TensorDictBase) -> torch.Tensor:
        """``loc_pi(o_i, â_-i)`` at a fresh draw ``â_-i`` of rho (detached), the input the
        actor acts on in training games."""
        obs = batch.get((self.spec.group, "observation"))
        with torch.no_grad():
            predicted = self._competitor.sample(obs).action
        return self._actor(obs, predicted)[0]

    def critic_value(self, batch: TensorDictBase) -> torch.Tensor:
        """``min_k Q_k(s, a_i, a_-i)`` of the twin critics at the played ``a_-i``."""
        g = self.spec.group
        return self.loss._min_q(batch.get("state"), batch.get((g, "action")),
                                batch.get((g, "other_action"))).squeeze(-1)
