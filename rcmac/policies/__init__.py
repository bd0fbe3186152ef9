"""Policies that are not learned: scripted hunters and evaders (docs/algorithm.md#competitive-training)."""

from rcmac.policies.guide import GuideLabel
from rcmac.policies.jump_start import JumpStart
from rcmac.policies.lookahead import LookaheadHunters
from rcmac.policies.mixture import MixturePolicy
from rcmac.policies.registry import (
    EVADER_POLICIES,
    HUNTER_POLICIES,
    SCRIPTED_POLICIES,
    make_scripted_policy,
    scripted_player,
)
from rcmac.policies.residual import ResidualPolicy, residual_of
from rcmac.policies.scripted import (
    EvaderPolicy,
    EvasiveEvader,
    HunterPolicy,
    InterceptHunters,
    JointPolicy,
    PotentialFieldEvader,
    PurePursuitHunters,
    ScriptedPolicy,
    StraightToTargetEvader,
    VehicleLimits,
    steer,
    steer_towards,
)

__all__ = [
    "EVADER_POLICIES",
    "HUNTER_POLICIES",
    "EvaderPolicy",
    "EvasiveEvader",
    "GuideLabel",
    "HunterPolicy",
    "InterceptHunters",
    "JointPolicy",
    "JumpStart",
    "LookaheadHunters",
    "MixturePolicy",
    "PotentialFieldEvader",
    "PurePursuitHunters",
    "ResidualPolicy",
    "SCRIPTED_POLICIES",
    "ScriptedPolicy",
    "StraightToTargetEvader",
    "VehicleLimits",
    "make_scripted_policy",
    "residual_of",
    "scripted_player",
    "steer",
    "steer_towards",
]
