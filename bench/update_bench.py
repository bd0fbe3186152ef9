"""Update throughput per group: algorithm x scenario x width, and the FLOP rate it reaches.

For each cell, one full update of a group's learner (RCMAC: twin Q, actor, competitor model,
prior, alpha; MASAC: twin Q, actor, alpha; MADDPG: critic, actor, the approximate policies
of the others) on a replay minibatch, repeated for ``--seconds``: updates/s; its
matrix-product FLOPs counted from the operands' shapes (:class:`rcmac.profiling.MatmulFlops`)
and the rate they make as a share of this machine's own fp32 matrix-multiply rate, measured
in the same run (:func:`rcmac.profiling.matmul_rate`, before and after the cells).

Cells: scenarios A, B, C and ``random`` with 16 and 32 hunters; widths 64/128/256; both
groups; shared parameters. Then hunters at width 256 with one network per agent
(``share_params=False``), for the growth with the number of agents. Writes
``bench/results/update.json``.

Usage: ``python bench/update_bench.py [--algos rcmac masac maddpg] [--cells A B C random:16
random:32] [--widths 64 128 256] [--batch-size 256] [--threads N] [--compile-loss]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from functools import partial
from pathlib import Path

import torch

from rcmac.algorithms import GroupSpec, build_algorithm
from rcmac.envs import AUVHuntEnv
from rcmac.profiling import MatmulFlops, matmul_rate
from rcmac.training.replay import NextOtherAction, group_transitions, make_buffer, sample_newest

OUT = Path(__file__).resolve().parent / "results" / "update.json"
CELLS = ["A", "B", "C", "random:16", "random:32"]


def make_learner(cell: str, group: str, width: int, batch_size: int, share: bool,
                 algo_name: str, compile_loss: bool = False):
    """A learner for ``group`` of ``cell`` and a replay holding 8 steps of 64 games."""
    scenario, _, hunters = cell.partition(":")
    env = AUVHuntEnv(scenario, num_envs=64, seed=0, n_hunters=int(hunters) if hunters else None)
    roll = env.rollout(8, break_when_any_done=False)
    spec = GroupSpec.from_env(env, group)
    algo = build_algorithm({"name": algo_name, "num_cells": [width, width],
                            "share_params": share}, spec, "cpu")
    roll[group, "predicted_other_action"] = torch.zeros(
        *roll[group, "action"].shape[:-1], spec.other_action_dim)
    buf = make_buffer(10_000, batch_size)
    if algo.needs_next_other_action:
        buf.extend(NextOtherAction(group)(group_transitions(roll, group, algo.extra_keys,
                                                            flatten=False)))
    else:
        buf.extend(group_transitions(roll, group, algo.extra_keys))
    if compile_loss:
        algo.loss.forward = torch.compile(algo.loss.forward)
    return spec, algo, buf


def measure(algo, buf, seconds: float) -> tuple[float, int]:
    """(updates/s, matrix-product FLOPs of one update), the newest-window sampler handed in
    as the trainer does (RCMAC's prior fit)."""
    kw = {"newest": partial(sample_newest, buf)} if algo.needs_newest else {}
    for _ in range(3):
        algo.update(buf.sample(), **kw)
    with MatmulFlops() as counter:
        algo.update(buf.sample(), **kw)
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or n < 2:
        algo.update(buf.sample(), **kw)
        n += 1
    return n / (time.perf_counter() - start), counter.flops


def growth(rows: list[dict]) -> list[dict]:
    """Seconds per update against agents in the group (hunters, width 256): the exponent of
    the least-squares power law ``t ~ n^k`` through every group size (1: linear)."""
    out = []
    keys = {(r["algorithm"], r["share_params"]) for r in rows
            if r["group"] == "hunters" and r["width"] == 256}
    for algo, share in sorted(keys):
        pts = sorted((r["n_agents"], 1 / r["updates_per_s"]) for r in rows
                     if r["group"] == "hunters" and r["width"] == 256
                     and r["algorithm"] == algo and r["share_params"] == share)
        if len(pts) < 2 or pts[0][0] == pts[-1][0]:
            continue
        x = [math.log(n) for n, _ in pts]
        y = [math.log(t) for _, t in pts]
        mx, my = sum(x) / len(x), sum(y) / len(y)
        slope = (sum((a - mx) * (b - my) for a, b in zip(x, y, strict=True))
                 / sum((a - mx) ** 2 for a in x))
        out.append({"algorithm": algo, "share_params": share,
                    "seconds_per_update": {str(n): t for n, t in pts},
                    "exponent": slope,
                    "per_agent_ms": {str(n): 1e3 * t / n for n, t in pts}})
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algos", nargs="+", default=["rcmac", "masac", "maddpg"])
    p.add_argument("--cells", nargs="+", default=CELLS)
    p.add_argument("--widths", type=int, nargs="+", default=[64, 128, 256])
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--no-separate", action="store_true",
                   help="skip the one-network-per-agent cells")
    p.add_argument("--compile-loss", action="store_true",
                   help="torch.compile each loss's forward (a lever; slow to start)")
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    rate_before = matmul_rate()
    print(f"fp32 matmul 1024^3 on {torch.get_num_threads()} threads: "
          f"{rate_before / 1e9:.1f} GFLOP/s", flush=True)
    plan = [(a, c, w, g, True) for a in args.algos for c in args.cells for w in args.widths
            for g in ("hunters", "evader")]
    if not args.no_separate and 256 in args.widths:
        plan += [(a, c, 256, "hunters", False) for a in args.algos for c in args.cells]
    rows = []
    for algo_name, cell, width, group, share in plan:
        spec, algo, buf = make_learner(cell, group, width, args.batch_size, share, algo_name,
                                       args.compile_loss)
        ups, flops = measure(algo, buf, args.seconds)
        rows.append({"algorithm": algo_name, "cell": cell, "group": group,
                     "n_agents": spec.n_agents, "width": width, "share_params": share,
                     "updates_per_s": ups, "gflop_per_update": flops / 1e9,
                     "gflop_per_s": ups * flops / 1e9})
        print(f"{algo_name:6s} {cell:9s} {group:7s} n={spec.n_agents:2d} w={width:3d} "
              f"{'shared' if share else 'separate':8s} {ups:7.1f} updates/s "
              f"{flops / 1e9:6.3f} GFLOP {ups * flops / 1e9:5.1f} GFLOP/s", flush=True)
    rate_after = matmul_rate()
    rate = (rate_before + rate_after) / 2
    for r in rows:
        r["share_of_matmul_rate"] = r["gflop_per_s"] * 1e9 / rate
    ratios = []
    for r in rows:
        if r["algorithm"] != "rcmac" or not r["share_params"]:
            continue
        masac = [m for m in rows if m["algorithm"] == "masac" and m["share_params"]
                 and (m["cell"], m["group"], m["width"]) == (r["cell"], r["group"], r["width"])]
        if masac:
            ratios.append({"cell": r["cell"], "group": r["group"], "width": r["width"],
                           "rcmac_over_masac": masac[0]["updates_per_s"] / r["updates_per_s"]})
    out = {"benchmark": "update", "algorithms": args.algos, "batch_size": args.batch_size,
           "threads": torch.get_num_threads(), "compile_loss": args.compile_loss,
           "matmul_gflop_per_s": {"before": rate_before / 1e9, "after": rate_after / 1e9},
           "load_average_at_start": os.getloadavg(), "results": rows,
           "rcmac_cost_vs_masac": ratios, "growth_with_agents": growth(rows)}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"matmul after: {rate_after / 1e9:.1f} GFLOP/s; wrote {args.out}")


if __name__ == "__main__":
    main()
