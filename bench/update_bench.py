"""Update throughput per group, by algorithm, scenario and network width.

Writes ``bench/results/update.json``: gradient updates per second (one full update of
the group's learner: for RCMAC twin Q, actor, competitor model, prior and alpha; for
MASAC twin Q, actor and alpha; for MADDPG critic, actor and the approximate policies;
minibatch 256, shared parameters) for each group of scenarios A, B and C at widths 64,
128 and 256.

Usage: ``python bench/update_bench.py [--algos rcmac masac maddpg] [--scenarios A B C]
[--widths 64 128 256]``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import torch

from rcmac.envs import AUVHuntEnv
from rcmac.training.algorithms import GroupSpec, build_algorithm
from rcmac.training.replay import NextOtherAction, group_transitions, make_buffer

OUT = Path(__file__).resolve().parent / "results" / "update.json"


def updates_per_second(scenario: str, group: str, width: int, seconds: float,
                       batch_size: int, share: bool, algo_name: str = "rcmac") -> float:
    env = AUVHuntEnv(scenario, num_envs=64, seed=0)
    roll = env.rollout(8, break_when_any_done=False)
    spec = GroupSpec.from_env(env, group)
    algo = build_algorithm({"name": algo_name, "num_cells": [width, width],
                            "share_params": share}, spec, "cpu")
    roll[group, "predicted_other_action"] = torch.zeros(
        *roll[group, "action"].shape[:-1], spec.other_action_dim)
    buf = make_buffer(10_000, batch_size)
    if algo.needs_next_other_action:
        lag = NextOtherAction(group)
        buf.extend(lag(group_transitions(roll, group, algo.extra_keys, flatten=False)))
    else:
        buf.extend(group_transitions(roll, group, algo.extra_keys))
    for _ in range(3):
        algo.update(buf.sample())
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        algo.update(buf.sample())
        n += 1
    return n / (time.perf_counter() - start)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algos", nargs="+", default=["rcmac", "masac", "maddpg"])
    p.add_argument("--scenarios", nargs="+", default=["A", "B", "C"])
    p.add_argument("--widths", type=int, nargs="+", default=[64, 128, 256])
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--separate", action="store_true", help="one network per agent")
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args()
    rows = []
    for algo in args.algos:
        for sc in args.scenarios:
            for width in args.widths:
                for group in ("hunters", "evader"):
                    ups = updates_per_second(sc, group, width, args.seconds, args.batch_size,
                                             not args.separate, algo)
                    rows.append({"algorithm": algo, "scenario": sc, "group": group,
                                 "width": width, "share_params": not args.separate,
                                 "updates_per_s": ups})
                    print(f"{algo:6s} {sc} {group:7s} width {width:3d}: {ups:6.1f} updates/s",
                          flush=True)
    out = {"benchmark": "update", "algorithms": args.algos, "batch_size": args.batch_size,
           "threads": torch.get_num_threads(), "load_average_at_start": os.getloadavg(),
           "results": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
