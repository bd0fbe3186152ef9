"""Play against fixed opponents: every learned group against a panel of scripted players,
at the scenario's own start and at jittered starts, all in one batched env per start.

A learning curve against the co-trained opponent says little (a pair can look perfect
against each other and lose to anything else); this one cannot be gamed by an opponent's
weakness. The trainer runs it every ``train.panel_every_min`` minutes (``metrics/panel.jsonl``,
``best.pt``), and ``rcmac-train`` after training (``eval/panel.json``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import torch

from rcmac.envs.config import make_env, to_plain
from rcmac.envs.groups import EVADER, HUNTERS
from rcmac.evaluation.evaluate import play_test_episodes
from rcmac.evaluation.metrics import summarize, wilson_interval
from rcmac.policies import EVADER_POLICIES, HUNTER_POLICIES, JointPolicy, MixturePolicy

#: the scripted opponents each side is tested against (docs/baselines.md)
PANEL = {HUNTERS: ("straight", "potential", "evasive"), EVADER: ("pursuit", "intercept")}
SCRIPTED = {HUNTERS: EVADER_POLICIES, EVADER: HUNTER_POLICIES}
OTHER = {HUNTERS: EVADER, EVADER: HUNTERS}


def panel_groups(algos: Mapping) -> list[str]:
    """The groups with a learned policy (scripted groups have nothing to test)."""
    return [g for g in (HUNTERS, EVADER) if getattr(algos[g], "name", "") != "scripted"]


@torch.no_grad()
def play_panel(env_cfg, scenario_cfg, algos: Mapping, *, episodes: int,
               jitters: Sequence[float] = (0.0, 10.0), seed: int = 12345,
               device: str = "cpu", deterministic: bool = False,
               groups: Sequence[str] | None = None) -> dict:
    """Each learned group (or ``groups``) against every scripted opponent of :data:`PANEL`,
    ``episodes`` games per opponent and start jitter (m).

    Returns ``{"<group>_vs_<opponent>@<jitter>": {capture_rate, capture_rate_ci95, ...},
    "<group>_score": mean win rate over the panel, "<group>_steps_to_capture": the mean over
    the cells with a capture of their mean steps to capture (NaN with none)}``: the hunters
    win by capturing, the evader by not being captured; between equal scores the hunters'
    faster captures and the evader's later ones are the better (:func:`panel_rank`).
    """
    out: dict = {}
    scenario = dict(to_plain(scenario_cfg))
    for group in groups if groups is not None else panel_groups(algos):
        other, names = OTHER[group], PANEL[group]
        wins, steps = [], []
        for jitter in jitters:
            torch.manual_seed(seed)
            env = make_env(env_cfg, {**scenario, "start_jitter": float(jitter)}, seed=seed,
                           num_envs=episodes * len(names), device=device, compile_step=False)
            scripted = [SCRIPTED[group][n].from_env(env) for n in names]
            opponents = MixturePolicy(other, scripted, num_envs=env.num_envs, device=env.device)
            opponents.assignment = torch.arange(env.num_envs, device=env.device) // episodes
            policy = JointPolicy({group: algos[group].policy, other: opponents})
            eps, _ = play_test_episodes(env, policy, deterministic=deterministic, record=0)
            for k, name in enumerate(names):
                block = eps[k * episodes:(k + 1) * episodes]
                s = summarize(block)
                captured = sum(e.captured for e in block)
                cell = {key: s[key] for key in ("episodes", "capture_rate", "escape_rate",
                                                "collision_rate", "timeout_rate", "mean_steps",
                                                "mean_steps_to_capture")}
                cell["capture_rate_ci95"] = list(wilson_interval(captured, len(block)))
                out[f"{group}_vs_{name}@{jitter:g}"] = cell
                wins.append(s["capture_rate"] if group == HUNTERS else 1 - s["capture_rate"])
                if s["mean_steps_to_capture"] is not None:
                    steps.append(s["mean_steps_to_capture"])
        out[f"{group}_score"] = sum(wins) / len(wins) if wins else math.nan
        out[f"{group}_steps_to_capture"] = sum(steps) / len(steps) if steps else math.nan
    return out


def panel_rank(results: Mapping, group: str) -> tuple[float, float]:
    """``(score, tie-break)`` of ``group`` in a panel's results, compared as a tuple when
    ``best.pt`` is kept: the win rate first (rounded to 9 decimals, so that equal rates
    reached by other sums are equal); between equal win rates, the hunters' faster captures,
    the evader's later ones (an evader caught in every panel game is still better the longer
    it lasts, so its best.pt is not left at its first panel). The tie-break is ``-inf``,
    below any length, where the panel had no capture or the results carry no lengths."""
    score = results.get(f"{group}_score", math.nan)
    steps = results.get(f"{group}_steps_to_capture", math.nan)
    tie = -math.inf if math.isnan(steps) else (steps if group == EVADER else -steps)
    return (score if math.isnan(score) else round(score, 9)), tie


def panel_score(results: Mapping) -> float:
    """One number to keep the best checkpoint by: the mean of the learned groups' scores."""
    scores = [v for k, v in results.items() if k.endswith("_score") and not math.isnan(v)]
    return sum(scores) / len(scores) if scores else math.nan


def panel_rows(results: Mapping) -> list[str]:
    """Lines for a terminal: one per cell, with the Wilson interval."""
    rows = []
    for key, cell in results.items():
        if isinstance(cell, Mapping) and "capture_rate_ci95" in cell:
            lo, hi = cell["capture_rate_ci95"]
            rows.append(f"{key:32s} capture {cell['capture_rate']:6.1%} [{lo:.1%}, {hi:.1%}] "
                        f"of {cell['episodes']}")
    return rows
