"""RCMAC's networks for one group of agents (paper Sec. 2.4, Algorithm 1; docs/algorithm.md#resolved).

* :class:`ConditionalActor` ``pi_theta(a_i | o_i, a_-i)``: tanh-Gaussian over agent i's action.
* :class:`CompetitorModel` ``rho_phi(a_-i | o_i)``: tanh-Gaussian over the joint action of
  all the other agents (cooperators and opponents).
* :class:`CompetitorPrior` ``P_psi(a_-i | o_i)``: same form, fitted by maximum likelihood to
  the others' actual actions.
* :class:`TwinQCritic` ``Q_w1, Q_w2(s, a_i, a_-i)``: centralised soft critics, one ensemble.

Every network works on a whole group at once: inputs ``[*B, n_agents, dim]``; parameters
shared (with a one-hot agent id) or separate per agent, see :class:`~rcmac.modules.AgentMLP`.
Every ``forward`` takes an optional ``weights`` (see :meth:`AgentMLP.forward`), how the loss
runs detached and target copies. The stochastic networks' ``forward`` returns ``(loc, log_std)`` of the pre-tanh Gaussian
(this is what a loss calls functionally); :meth:`TanhGaussianMLP.sample` and
:meth:`TanhGaussianMLP.log_prob` build on it.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from rcmac.modules.distributions import (
    TanhNormalSample,
    tanh_normal_log_prob,
    tanh_normal_sample,
)
from rcmac.modules.ensemble import AgentMLP

__all__ = [
    "CompetitorModel",
    "CompetitorPrior",
    "ConditionalActor",
    "TanhGaussianMLP",
    "TwinQCritic",
]


class TanhGaussianMLP(nn.Module):
    """A per-agent MLP that outputs a diagonal tanh-Gaussian over ``out_dim`` actions.

    ``forward(*inputs)`` concatenates its inputs on the last dimension and returns
    ``(loc, log_std)``, each ``[*B, n_agents, out_dim]``; ``log_std`` is clamped to
    ``log_std_bounds`` (as in SAC).

    Args:
        in_dim: total input features per agent.
        out_dim: action dimension of the distribution.
        n_agents: agents in the group.
        share_params, num_cells, activation, agent_id: see :class:`AgentMLP`.
        log_std_bounds: ``(min, max)`` of the pre-tanh log standard deviation.
    """

    def __init__(
        self,
        in_dim: int,
        out_dim: int,
        n_agents: int,
        *,
        share_params: bool = False,
        num_cells: Sequence[int] = (256, 256),
        activation: str | type[nn.Module] = "relu",
        agent_id: bool | None = None,
        log_std_bounds: tuple[float, float] = (-5.0, 2.0),
    ):
        super().__init__()
        lo, hi = (float(b) for b in log_std_bounds)
        if not lo < hi:
            raise ValueError(f"log_std_bounds={log_std_bounds}: need min < max")
        self.in_dim, self.out_dim, self.n_agents = int(in_dim), int(out_dim), int(n_agents)
        self.log_std_min, self.log_std_max = lo, hi
        self.net = AgentMLP(
            self.in_dim, 2 * self.out_dim, self.n_agents, share_params=share_params,
            num_cells=num_cells, activation=activation, agent_id=agent_id,
        )

    @property
    def share_params(self) -> bool:
        return self.net.share_params

    def forward(self, *inputs: Tensor, weights=None) -> tuple[Tensor, Tensor]:
        x = inputs[0] if len(inputs) == 1 else torch.cat(inputs, dim=-1)
        loc, log_std = self.net(x, weights).chunk(2, dim=-1)
        return loc, log_std.clamp(self.log_std_min, self.log_std_max)

    def sample(
        self, *inputs: Tensor, noise: Tensor | None = None, deterministic: bool = False
    ) -> TanhNormalSample:
        """A reparameterised draw (``deterministic=True``: ``tanh(loc)``)."""
        loc, log_std = self(*inputs)
        return tanh_normal_sample(loc, log_std, noise, deterministic=deterministic)

    def log_prob(self, action: Tensor, *inputs: Tensor) -> Tensor:
        """``log p(action | inputs)`` for an action given as data (clamped atanh), ``[..., 1]``."""
        loc, log_std = self(*inputs)
        return tanh_normal_log_prob(action, loc, log_std)


class ConditionalActor(TanhGaussianMLP):
    """``pi_theta(a_i | o_i, a_-i)``: call as ``actor(observation, other_action)``.

    Args:
        observation_dim: per-agent observation size.
        action_dim: agent i's action size.
        other_action_dim: size of ``a_-i`` (``(N - 1) * action_dim`` in a game of N agents).
        n_agents: agents in the group.
        conditioned: ``False`` feeds zeros in place of ``a_-i`` (an ablation: the same
            network and losses, an actor that cannot use what it is told of the others).
        **kwargs: see :class:`TanhGaussianMLP`.
    """

    def __init__(self, observation_dim: int, action_dim: int, other_action_dim: int,
                 n_agents: int, conditioned: bool = True, **kwargs):
        super().__init__(observation_dim + other_action_dim, action_dim, n_agents, **kwargs)
        self.observation_dim = int(observation_dim)
        self.action_dim = int(action_dim)
        self.other_action_dim = int(other_action_dim)
        self.conditioned = bool(conditioned)

    def forward(self, observation: Tensor, other_action: Tensor, *,
                weights=None) -> tuple[Tensor, Tensor]:
        if not self.conditioned:
            other_action = torch.zeros_like(other_action)
        return super().forward(observation, other_action, weights=weights)


class CompetitorModel(TanhGaussianMLP):
    """``rho_phi(a_-i | o_i)``: call as ``rho(observation)``; a distribution over ``a_-i``.

    Args:
        observation_dim: per-agent observation size.
        other_action_dim: size of ``a_-i``.
        n_agents: agents in the group.
        **kwargs: see :class:`TanhGaussianMLP`.
    """

    def __init__(self, observation_dim: int, other_action_dim: int, n_agents: int, **kwargs):
        super().__init__(observation_dim, other_action_dim, n_agents, **kwargs)
        self.observation_dim = int(observation_dim)
        self.other_action_dim = int(other_action_dim)

    def forward(self, observation: Tensor, *, weights=None) -> tuple[Tensor, Tensor]:
        return super().forward(observation, weights=weights)


class CompetitorPrior(CompetitorModel):
    """``P_psi(a_-i | o_i)``: the others' empirical policy, fitted by maximum likelihood."""


class TwinQCritic(nn.Module):
    """Centralised soft critics ``Q_k(s, a_i, a_-i)``, ``k = 1..num_critics``, as one ensemble.

    ``forward(state, action, other_action)`` returns ``[num_critics, *B, n_agents, 1]``.
    ``state`` is the global state, either ``[*B, state_dim]`` (broadcast to every agent) or
    already per agent ``[*B, n_agents, state_dim]``; ``action`` is ``[*B, n_agents,
    action_dim]``, ``other_action`` ``[*B, n_agents, other_action_dim]``.

    Args:
        state_dim, action_dim, other_action_dim: input sizes.
        n_agents: agents in the group.
        num_critics: ensemble size (2: twin critics).
        share_params, num_cells, activation, agent_id: see :class:`AgentMLP`.
    """

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        other_action_dim: int,
        n_agents: int,
        *,
        num_critics: int = 2,
        share_params: bool = False,
        num_cells: Sequence[int] = (256, 256),
        activation: str | type[nn.Module] = "relu",
        agent_id: bool | None = None,
    ):
        super().__init__()
        self.state_dim = int(state_dim)
        self.action_dim = int(action_dim)
        self.other_action_dim = int(other_action_dim)
        self.n_agents = int(n_agents)
        self.num_critics = int(num_critics)
        self.net = AgentMLP(
            self.state_dim + self.action_dim + self.other_action_dim, 1, self.n_agents,
            share_params=share_params, ensemble_size=self.num_critics, num_cells=num_cells,
            activation=activation, agent_id=agent_id,
        )

    @property
    def share_params(self) -> bool:
        return self.net.share_params

    def forward(self, state: Tensor, action: Tensor, other_action: Tensor, *,
                weights=None) -> Tensor:
        if state.ndim == action.ndim - 1:  # one state per row: its product once per row
            return self.net(torch.cat((action, other_action), dim=-1), weights, shared=state)
        return self.net(torch.cat((state, action, other_action), dim=-1), weights)
