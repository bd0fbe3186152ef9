"""Networks of the baselines (docs/algorithm.md#baselines): MASAC's Gaussian actor, MADDPG's deterministic actor
and exploration, and the centralised critic both use.

All work on a whole group at once (``[*B, n_agents, dim]``), on the same
:class:`~rcmac.modules.AgentMLP` as RCMAC's networks, so the comparison differs in the
algorithm only. The critic sees every agent of both groups: ``Q_i(s, a_i, a_-i)`` with
``a_-i`` laid out as in :mod:`rcmac.modules.joint` (a critic blind to the opponents'
actions would make the game non-stationary for it).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torch import Tensor, nn
from torchrl.envs.utils import ExplorationType, exploration_type

from rcmac.modules.ensemble import AgentMLP

__all__ = ["CentralCritic", "DeterministicActor", "GaussianActor", "NoisyPolicy"]


class GaussianActor(nn.Module):
    """``pi(a_i | o_i)``: ``forward(observation) -> (loc, scale)`` of a pre-tanh Gaussian.

    Feed it to :class:`torchrl.modules.ProbabilisticActor` with
    :class:`torchrl.modules.TanhNormal` (what :class:`torchrl.objectives.SACLoss` expects).
    """

    def __init__(self, observation_dim: int, action_dim: int, n_agents: int, *,
                 share_params: bool = False, num_cells: Sequence[int] = (256, 256),
                 activation: str = "relu", log_std_bounds: tuple[float, float] = (-5.0, 2.0)):
        super().__init__()
        self.log_std_min, self.log_std_max = (float(b) for b in log_std_bounds)
        self.net = AgentMLP(observation_dim, 2 * action_dim, n_agents, share_params=share_params,
                            num_cells=num_cells, activation=activation)

    def forward(self, observation: Tensor) -> tuple[Tensor, Tensor]:
        loc, log_std = self.net(observation).chunk(2, dim=-1)
        return loc, log_std.clamp(self.log_std_min, self.log_std_max).exp()


class DeterministicActor(nn.Module):
    """``mu(o_i)``: MADDPG's deterministic actor, ``tanh`` into the action box ``[-1, 1]``."""

    def __init__(self, observation_dim: int, action_dim: int, n_agents: int, *,
                 share_params: bool = False, num_cells: Sequence[int] = (256, 256),
                 activation: str = "relu"):
        super().__init__()
        self.net = AgentMLP(observation_dim, action_dim, n_agents, share_params=share_params,
                            num_cells=num_cells, activation=activation)

    def forward(self, observation: Tensor) -> Tensor:
        return torch.tanh(self.net(observation))


class CentralCritic(nn.Module):
    """One centralised critic ``Q_i(s, a_i, a_-i)`` per agent: ``[*B, n_agents, 1]``.

    A single network: torchrl's ``SACLoss`` makes its twins by vmapping over stacked copies
    of the parameters (``num_qvalue_nets=2``); ``DDPGLoss`` uses one.
    """

    def __init__(self, state_dim: int, action_dim: int, other_action_dim: int, n_agents: int, *,
                 share_params: bool = False, num_cells: Sequence[int] = (256, 256),
                 activation: str = "relu"):
        super().__init__()
        self.net = AgentMLP(state_dim + action_dim + other_action_dim, 1, n_agents,
                            share_params=share_params, num_cells=num_cells, activation=activation)

    def forward(self, state: Tensor, action: Tensor, other_action: Tensor) -> Tensor:
        if state.ndim == action.ndim - 1:  # one state per row: its product once per row
            return self.net(torch.cat((action, other_action), dim=-1), shared=state)
        return self.net(torch.cat((state, action, other_action), dim=-1))


class NoisyPolicy(TensorDictModuleBase):
    """MADDPG's behaviour policy: ``a_i = clip(mu(o_i) + N(0, sigma^2), -1, 1)``.

    Follows torchrl's exploration type like :class:`~rcmac.modules.RCMACPolicy`: noise under
    ``ExplorationType.RANDOM`` (and when none is set), none under ``DETERMINISTIC``/``MODE``/
    ``MEAN``.
    """

    def __init__(self, actor: DeterministicActor, *, observation_key: NestedKey,
                 action_key: NestedKey, sigma: float = 0.1):
        super().__init__()
        if sigma < 0:
            raise ValueError(f"exploration sigma={sigma}: must be >= 0")
        self.actor, self.sigma = actor, float(sigma)
        self.observation_key, self.action_key = observation_key, action_key
        self.in_keys, self.out_keys = [observation_key], [action_key]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = self.actor(tensordict.get(self.observation_key))
        kind = exploration_type()
        if self.sigma > 0 and kind in (None, ExplorationType.RANDOM):
            action = (action + self.sigma * torch.randn_like(action)).clamp(-1.0, 1.0)
        tensordict.set(self.action_key, action)
        return tensordict
