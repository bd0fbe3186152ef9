"""MADDPG's inference of the other agents' policies (Lowe et al. 2017, Sec. 4.2; docs/algorithm.md#baselines).

Agent i keeps an approximate policy of everyone else, fitted to their actual actions by
log-likelihood with an entropy regulariser,

    L(phi) = -E_D[ log mu_hat_phi(a_-i | o_i) + lambda * H(mu_hat_phi(. | o_i)) ],

and uses its mean in place of the others' next actions in the critic's target. The
approximate policy reads agent i's own observation (MADDPG's version reads each other
agent's observation o_j): this keeps execution decentralised and makes it the same
object as RCMAC's competitor model rho(a_-i | o_i), so the two can be drawn together
(the paper's Figure 13: ``competitor_error`` / ``competitor_opponent_error`` are logged
with the same names and meaning as :class:`~rcmac.objectives.RCMACLoss`'s).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.utils import NestedKey
from torch import Tensor
from torchrl.objectives.common import LossModule

from rcmac.modules.distributions import tanh_normal_log_prob, tanh_normal_sample
from rcmac.modules.networks import CompetitorModel
from rcmac.objectives.rcmac import competitor_diagnostics

__all__ = ["PolicyInferenceLoss"]


class PolicyInferenceLoss(LossModule):
    """Fits ``mu_hat(a_-i | o_i)`` (a tanh-Gaussian :class:`~rcmac.modules.CompetitorModel`).

    Keys (``group`` nests the per-agent ones): ``observation`` ``[*B, n, obs_dim]``,
    ``other_action`` ``[*B, n, other_dim]`` (the actual ``a_-i``).

    Args:
        approx_policy_network: the network of the approximate policies.
        group: group name of the per-agent keys.
        entropy_coef: ``lambda``, weight of the entropy bonus (single-sample estimate).
        opponent_mask: which components of ``a_-i`` are opponents' (for the diagnostics).
    """

    @dataclass
    class _AcceptedKeys:
        observation: NestedKey = "observation"
        other_action: NestedKey = "other_action"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    approx_policy_network: CompetitorModel
    approx_policy_network_params: TensorDictParams
    target_approx_policy_network_params: TensorDictParams

    def __init__(self, approx_policy_network: CompetitorModel, *, group: str | None = None,
                 entropy_coef: float = 1e-3, opponent_mask: Tensor | Sequence | None = None):
        super().__init__()
        if entropy_coef < 0:
            raise ValueError(f"entropy_coef={entropy_coef}: must be >= 0")
        self.entropy_coef = float(entropy_coef)
        self.convert_to_functional(approx_policy_network, "approx_policy_network")
        if group is not None:
            self.set_keys(observation=(group, "observation"), other_action=(group, "other_action"))
        mask = None if opponent_mask is None else torch.as_tensor(opponent_mask, dtype=torch.bool)
        self.register_buffer("opponent_mask", mask)
        self._has_opponents = mask is not None and bool(mask.any())  # settled once

    def _forward_value_estimator_keys(self, **kwargs) -> None:  # no value estimator
        pass

    def _dist(self, observation: Tensor) -> tuple[Tensor, Tensor]:
        params = self.approx_policy_network_params.flatten_keys(".")
        return torch.func.functional_call(self.approx_policy_network, dict(params.items()),
                                          (observation,))

    @torch.no_grad()
    def mean_action(self, observation: Tensor) -> Tensor:
        """The approximate policies' mean action ``tanh(loc)``: MADDPG's stand-in for ``a'_-i``."""
        loc, _ = self._dist(observation)
        return torch.tanh(loc)

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        obs = tensordict.get(self.tensor_keys.observation)
        other = tensordict.get(self.tensor_keys.other_action)
        loc, log_std = self._dist(obs)
        log_lik = tanh_normal_log_prob(other, loc, log_std)  # clamped atanh of the data
        entropy = -tanh_normal_sample(loc, log_std).log_prob  # single-sample estimate of H
        loss = -(log_lik + self.entropy_coef * entropy).mean()
        out = {
            "loss_approx_policy": loss,
            "entropy_competitor": entropy.mean().detach(),
            # the approximate policy's mean vs the actual a_-i (Fig. 13)
            **competitor_diagnostics(torch.tanh(loc.detach()), other,
                                     self.opponent_mask if self._has_opponents else None),
        }
        return TensorDict(out, [])
