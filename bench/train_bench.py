"""End to end: the training loop's frames/s, update rounds/s and where its wall time goes.

Each cell is a real ``rcmac-train`` job (Hydra config, collector, replay buffers, both groups
learning, metric logging; no test episodes) run for ``--minutes`` of wall time, and reports
from ``train_summary.json``: frames/s, update rounds/s (one optimiser step of *each* group per
round, so this is the optimiser steps/s per group), and the time inside the collector, inside
the updates and outside both (replay writes, episode bookkeeping, logging).

Cells: RCMAC, MASAC and MADDPG in A and C at width 256 with minibatch 128 (BenchMARL's
MADDPG/MASAC setting), then the number of updates per collected batch for RCMAC in A with
the ``make train`` network (width 128, minibatch 256). Writes ``bench/results/train.json``.

Usage: ``python bench/train_bench.py [--minutes 1] [--algos rcmac masac maddpg]
[--scenarios a c] [--threads N] [--device cpu|cuda]``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from rcmac.cli import CONF_DIR
from rcmac.training.trainer import Trainer

OUT = Path(__file__).resolve().parent / "results" / "train.json"
BENCHMARL = {"maddpg": 61.0, "masac": 43.0}  # optimiser steps/s per group, 2x256, batch 128


def run_cell(overrides: list[str], minutes: float, device: str) -> dict:
    with tempfile.TemporaryDirectory() as run_dir:
        with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
            cfg = compose("config", overrides=[
                *overrides, f"run_dir={run_dir}", f"train.max_minutes={minutes}",
                "train.episodes=100000000", "train.progress=false", f"device={device}",
                "train.checkpoint_every_min=null", "train.checkpoint_buffers=false"])
        trainer = Trainer(cfg)
        s = trainer.train()
    out = {k: s[k] for k in ("frames", "updates", "wall_time_s")}
    out["frames_per_s"] = s["frames"] / s["wall_time_s"]
    out["updates_per_s"] = s["updates"] / s["wall_time_s"]
    for k in ("collect_s", "update_s", "other_s", "other_share"):  # (older trainers: none)
        out[k] = s.get(k)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=1.0)
    p.add_argument("--algos", nargs="+", default=["rcmac", "masac", "maddpg"])
    p.add_argument("--scenarios", nargs="+", default=["a", "c"])
    p.add_argument("--updates-per-batch", type=int, nargs="+", default=[4, 8, 16])
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--device", default="cpu")
    p.add_argument("--only", nargs="+", default=None,
                   help="run only the cells whose label contains one of these strings")
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    base = ["env.num_envs=32", "train.steps_per_batch=8", "train.warmup_frames=2048"]
    plan = [(f"{a} {s} w256 b128", [*base, f"algo={a}", f"scenario={s}", "train.batch_size=128",
                                   "train.updates_per_batch=8", "algo.hunters.num_cells=[256,256]",
                                   "algo.evader.num_cells=[256,256]"], a, s)
            for s in args.scenarios for a in args.algos]
    plan += [(f"rcmac a w128 b256 updates_per_batch={u}",
              [*base, "+preset=make_train", f"train.updates_per_batch={u}"], "rcmac", "a")
             for u in args.updates_per_batch]
    if args.only:
        plan = [c for c in plan if any(o in c[0] for o in args.only)]
    rows = []
    for label, overrides, algo, scenario in plan:
        r = run_cell(overrides, args.minutes, args.device)
        r.update(cell=label, algorithm=algo, scenario=scenario.upper(), overrides=overrides,
                 benchmarl_steps_per_s=BENCHMARL.get(algo) if "b128" in label else None)
        rows.append(r)
        split = (f"; collect {r['collect_s']:5.1f} s, updates {r['update_s']:5.1f} s, other "
                 f"{r['other_s']:4.1f} s ({r['other_share']:.1%})" if r["collect_s"] is not None
                 else "")
        print(f"{label:40s} {r['frames_per_s']:7.0f} frames/s {r['updates_per_s']:6.1f} "
              f"updates/s per group{split}", flush=True)
    out = {"benchmark": "train", "minutes_per_cell": args.minutes, "device": args.device,
           "threads": torch.get_num_threads(), "load_average_at_start": os.getloadavg(),
           "benchmarl_reference": BENCHMARL, "results": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
