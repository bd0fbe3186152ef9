"""What the hunters' separation shield costs the scripted intercept hunters, and what its
right of way gives back (docs/game.md#right-of-way).

The intercept hunters, with their own separation push (as scripted) and without it (standing
for hunters that never learned to keep apart), play every scripted evader in B and C behind
no shield, the shield (``shield_radius=2``) and the shield with ``shield_right_of_way``:
``--games`` games per cell in one batched env, start jitter ``--jitter`` m, deterministic
policies, so the games differ only by their starts. Writes JSON to
``bench/results/shield.json`` and prints a markdown table. Reproduce with::

    .venv/bin/python bench/shield_bench.py
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import torch
from scripted_baselines import play_games, summarise

from rcmac.envs import AUVHuntEnv
from rcmac.policies import make_scripted_policy

SHIELDS = {
    "none": {"shield_radius": 0.0},
    "shield": {"shield_radius": 2.0},
    "shield + right of way": {"shield_radius": 2.0, "shield_right_of_way": True},
}
OUT = Path(__file__).parent / "results" / "shield.json"


def run(scenarios, evaders, games: int, jitter: float, max_steps: int, seed: int) -> list[dict]:
    rows = []
    for scen in scenarios:
        for separation in (4.0, 0.0):
            for evader in evaders:
                for shield, kwargs in SHIELDS.items():
                    t0 = time.perf_counter()
                    env = AUVHuntEnv(scen, num_envs=games, start_jitter=jitter,
                                     max_steps=max_steps, seed=seed, **kwargs)
                    policy = make_scripted_policy(env, "intercept", evader,
                                                  hunter_kwargs={"separation": separation})
                    stats = summarise(*play_games(env, policy, max_steps))
                    rows.append({"scenario": scen, "hunters": "intercept",
                                 "separation": separation, "evader": evader, "shield": shield,
                                 **stats, "seconds": round(time.perf_counter() - t0, 2)})
                    print(f"{scen} sep {separation:g} {evader:9s} {shield:22s}: captured "
                          f"{stats['captured_rate']:.3f} collided {stats['collision_rate']:.3f}",
                          flush=True)
    return rows


def markdown_table(rows: list[dict]) -> str:
    lines = ["| scenario | hunters | evader | " + " | ".join(SHIELDS) + " |",
             "|---|---|---|" + "---|" * len(SHIELDS)]
    cells: dict[tuple, dict[str, str]] = {}
    for r in rows:
        key = (r["scenario"], r["separation"], r["evader"])
        cells.setdefault(key, {})[r["shield"]] = (
            f"{100 * r['captured_rate']:.1f} / {100 * r['collision_rate']:.1f}")
    for (scen, sep, ev), by in cells.items():
        who = "intercept" if sep else "intercept, no push"
        lines.append(f"| {scen} | {who} | {ev} | " + " | ".join(by[s] for s in SHIELDS) + " |")
    return "\n".join(lines)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", nargs="+", default=["B", "C"])
    p.add_argument("--evaders", nargs="+", default=["straight", "potential", "evasive"])
    p.add_argument("--games", type=int, default=500)
    p.add_argument("--jitter", type=float, default=10.0, help="start jitter half-width (m)")
    p.add_argument("--max-steps", type=int, default=1024)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=OUT)
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    rows = run(a.scenarios, a.evaders, a.games, a.jitter, a.max_steps, a.seed)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps({
        "config": {"games": a.games, "start_jitter_m": a.jitter, "max_steps": a.max_steps,
                   "seed": a.seed, "shield_radius": 2.0, "threads": 1},
        "machine": {"python": platform.python_version(), "torch": torch.__version__,
                    "seconds_total": round(time.perf_counter() - t0, 1)},
        "cells": "captured / collided, % of games",
        "results": rows,
    }, indent=2) + "\n")
    print(markdown_table(rows))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
