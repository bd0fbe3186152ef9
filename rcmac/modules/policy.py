"""Decentralised execution of RCMAC for one group (paper Fig. 1, Algorithm 1 step (a)-(b)).

Each agent reads only its own observation ``o_i``, predicts the others' actions
``â_-i ~ rho(. | o_i)`` with its competitor model, then acts ``a_i ~ pi(. | o_i, â_-i)``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.envs.utils import ExplorationType, exploration_type

from rcmac.modules.networks import CompetitorModel, ConditionalActor

__all__ = ["RCMACPolicy"]


def _key(group: str | None, name: str) -> NestedKey:
    return name if group is None else (group, name)


class RCMACPolicy(TensorDictModuleBase):
    """Samples ``â_-i`` from rho, then ``a_i`` from pi, from ``(G, "observation")`` only.

    Reads ``observation_key`` ``[*B, n_agents, obs_dim]``; writes ``action_key``
    ``[*B, n_agents, action_dim]`` and ``predicted_other_action_key``
    ``[*B, n_agents, other_action_dim]`` (the ``â_-i`` that the replay buffer stores,
    Algorithm 1). The modules are used as given (stateful), so a policy built from the
    same ``actor`` and ``competitor`` passed to :class:`~rcmac.objectives.RCMACLoss` always
    acts with the parameters the loss is training.

    Sampling follows torchrl's exploration type: under
    ``set_exploration_type(ExplorationType.RANDOM)`` it samples; under ``DETERMINISTIC``,
    ``MODE``, ``MEAN`` or ``MEDIAN`` it uses the means, ``â_-i = tanh(loc_rho(o_i))`` and
    ``a_i = tanh(loc_pi(o_i, â_-i))`` (evaluation). Outside any such context
    ``default_interaction_type`` decides (``RANDOM`` by default).

    Args:
        actor: the group's :class:`~rcmac.modules.ConditionalActor`.
        competitor: the group's :class:`~rcmac.modules.CompetitorModel`.
        group: the group name, giving the default keys ``(group, "observation")``, ...
        observation_key, action_key, predicted_other_action_key: override the keys.
        default_interaction_type: behaviour when no exploration type is set.
    """

    def __init__(
        self,
        actor: ConditionalActor,
        competitor: CompetitorModel,
        *,
        group: str | None = None,
        observation_key: NestedKey | None = None,
        action_key: NestedKey | None = None,
        predicted_other_action_key: NestedKey | None = None,
        default_interaction_type: ExplorationType = ExplorationType.RANDOM,
    ):
        super().__init__()
        self.actor = actor
        self.competitor = competitor
        self.observation_key = observation_key or _key(group, "observation")
        self.action_key = action_key or _key(group, "action")
        self.predicted_other_action_key = predicted_other_action_key or _key(
            group, "predicted_other_action"
        )
        self.default_interaction_type = default_interaction_type
        self.in_keys = [self.observation_key]
        self.out_keys = [self.action_key, self.predicted_other_action_key]

    def _deterministic(self) -> bool:
        kind = exploration_type()
        if kind is None:
            kind = self.default_interaction_type
        return kind != ExplorationType.RANDOM

    def act(
        self,
        observation: torch.Tensor,
        *,
        deterministic: bool | None = None,
        competitor_noise: torch.Tensor | None = None,
        actor_noise: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(a_i, â_-i)`` for ``observation`` ``[*B, n_agents, obs_dim]`` (tensor API)."""
        if deterministic is None:
            deterministic = self._deterministic()
        predicted = self.competitor.sample(
            observation, noise=competitor_noise, deterministic=deterministic
        ).action
        action = self.actor.sample(
            observation, predicted, noise=actor_noise, deterministic=deterministic
        ).action
        return action, predicted

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        action, predicted = self.act(tensordict.get(self.observation_key))
        tensordict.set(self.action_key, action)
        tensordict.set(self.predicted_other_action_key, predicted)
        return tensordict
