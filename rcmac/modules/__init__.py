"""Networks for the multi-agent losses: per-agent MLP ensembles, tanh-Gaussian heads, RCMAC's
conditional actor, competitor model, prior and twin critics, and decentralised execution."""

from rcmac.modules.distributions import (
    ATANH_EPS,
    TanhNormalSample,
    normal_log_prob,
    safe_atanh,
    tanh_log_abs_det_jacobian,
    tanh_normal_log_prob,
    tanh_normal_log_prob_components,
    tanh_normal_log_prob_pre_tanh,
    tanh_normal_sample,
)
from rcmac.modules.ensemble import AgentMLP, EnsembleLinear, make_activation
from rcmac.modules.joint import (
    add_other_actions,
    opponent_mask,
    other_actions,
    other_agent_index,
)
from rcmac.modules.networks import (
    CompetitorModel,
    CompetitorPrior,
    ConditionalActor,
    TanhGaussianMLP,
    TwinQCritic,
)
from rcmac.modules.policy import RCMACPolicy

__all__ = [
    "ATANH_EPS",
    "AgentMLP",
    "CompetitorModel",
    "CompetitorPrior",
    "ConditionalActor",
    "EnsembleLinear",
    "RCMACPolicy",
    "TanhGaussianMLP",
    "TanhNormalSample",
    "TwinQCritic",
    "add_other_actions",
    "make_activation",
    "normal_log_prob",
    "opponent_mask",
    "other_actions",
    "other_agent_index",
    "safe_atanh",
    "tanh_log_abs_det_jacobian",
    "tanh_normal_log_prob",
    "tanh_normal_log_prob_components",
    "tanh_normal_log_prob_pre_tanh",
    "tanh_normal_sample",
]
