"""The hunting game: batched TorchRL envs and their pure tensor physics."""

from rcmac.envs.auv_hunt import AUVHuntEnv
from rcmac.envs.groups import EVADER, GROUPS, HUNTERS
from rcmac.envs.params import GameParams, RewardParams
from rcmac.envs.rules import Outcome
from rcmac.envs.scenarios import SCENARIOS, Scenario, get_scenario

__all__ = [
    "AUVHuntEnv",
    "EVADER",
    "GROUPS",
    "HUNTERS",
    "GameParams",
    "Outcome",
    "RewardParams",
    "SCENARIOS",
    "Scenario",
    "get_scenario",
]
