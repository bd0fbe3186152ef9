"""The scripted players by name: what config keys (``train.play``, ``train.imitate``,
``eval.hunters`` ...) and the command-line tools name (docs/baselines.md)."""

from __future__ import annotations

from collections.abc import Mapping

from rcmac.policies.lookahead import LookaheadHunters
from rcmac.policies.scripted import (
    EvasiveEvader,
    InterceptHunters,
    JointPolicy,
    PotentialFieldEvader,
    PurePursuitHunters,
    ScriptedPolicy,
    StraightToTargetEvader,
)

HUNTER_POLICIES = {"pursuit": PurePursuitHunters, "intercept": InterceptHunters,
                   "lookahead": LookaheadHunters}
EVADER_POLICIES = {"straight": StraightToTargetEvader, "potential": PotentialFieldEvader,
                   "evasive": EvasiveEvader}
#: each group's scripted players by name
SCRIPTED_POLICIES = {"hunters": HUNTER_POLICIES, "evader": EVADER_POLICIES}


def scripted_player(group: str, name: str, where: str, env) -> ScriptedPolicy:
    """The scripted ``group`` player ``name`` for ``env``; an unknown name fails naming the
    config key ``where`` and the choices."""
    table = SCRIPTED_POLICIES[group]
    if name not in table:
        raise ValueError(f"{where}={name!r}: scripted {group} are {', '.join(sorted(table))}")
    return table[name].from_env(env)


def make_scripted_policy(
    env,
    hunters: str = "intercept",
    evader: str = "straight",
    *,
    hunter_kwargs: Mapping | None = None,
    evader_kwargs: Mapping | None = None,
) -> JointPolicy:
    """Both groups scripted, by name, with the env's limits, box and target.

    ``hunters`` in ``"pursuit"``, ``"intercept"``, ``"lookahead"``; ``evader`` in ``"straight"``,
    ``"potential"``, ``"evasive"``; extra constructor arguments go in ``*_kwargs``.
    """
    for name, table in ((hunters, HUNTER_POLICIES), (evader, EVADER_POLICIES)):
        if name not in table:
            raise ValueError(f"unknown scripted policy {name!r}; choose one of {sorted(table)}")
    return JointPolicy({
        "hunters": HUNTER_POLICIES[hunters].from_env(env, **dict(hunter_kwargs or {})),
        "evader": EVADER_POLICIES[evader].from_env(env, **dict(evader_kwargs or {})),
    })
