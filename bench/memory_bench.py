"""Resident memory of a training run over 200,000 frames (bounded: the replay is preallocated).

Trains RCMAC on both sides in scenario A with the ``make train`` settings (32 games, 8
steps and 8 updates per batch, replay of 100,000 transitions per group, checkpoints every
2 minutes with the replay in them), and samples the process's resident set size
(``VmRSS`` from ``/proc/self/status``) after every collected batch. Writes
``bench/results/memory.json``: the samples (every 10th), the RSS when the replay buffers
were first written, when they were full, and at the end, and the growth from "full" to
the end (what a leak would show).

Usage: ``python bench/memory_bench.py [--frames 200000] [--scenario a]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from rcmac.cli import CONF_DIR
from rcmac.training.trainer import Trainer

OUT = Path(__file__).resolve().parent / "results" / "memory.json"


def rss_mb() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:  # not Linux: the peak instead
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return float("nan")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=200_000)
    p.add_argument("--scenario", default="a")
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args()
    run_dir = Path(tempfile.mkdtemp(prefix="rcmac_memory_"))
    with initialize_config_dir(CONF_DIR, version_base="1.3"):
        cfg = compose("config", overrides=[
            "+preset=make_train", f"scenario={args.scenario}", "train.max_minutes=null",
            f"train.max_frames={args.frames}", "train.episodes=10000000",
            "train.progress=false", f"run_dir={run_dir}"])
    start_rss = rss_mb()
    trainer = Trainer(cfg)
    samples, marks = [], {}
    real_step = trainer._step
    t0 = time.perf_counter()

    def step(batch):
        real_step(batch)
        lens = [len(b) for b in trainer.buffers.values()]
        r = rss_mb()
        samples.append((trainer.counters["frames"], round(r, 1),
                        round(time.perf_counter() - t0, 2)))
        if "replay_first_written" not in marks:
            marks["replay_first_written"] = r
        if "replay_full" not in marks and all(n >= cfg.train.buffer_size for n in lens):
            marks["replay_full"] = r
            marks["replay_full_at_frames"] = trainer.counters["frames"]

    trainer._step = step
    summary = trainer.train()
    end = rss_mb()
    result = {
        "frames": summary["frames"], "updates": summary["updates"],
        "wall_time_s": round(summary["wall_time_s"], 1),
        "scenario": args.scenario.upper(), "buffer_size_per_group": cfg.train.buffer_size,
        "rss_mb": {"before_trainer": round(start_rss, 1),
                   "replay_first_written": round(marks.get("replay_first_written", 0), 1),
                   "replay_full": round(marks.get("replay_full", float("nan")), 1),
                   "end": round(end, 1), "max": max(s[1] for s in samples)},
        "replay_full_at_frames": marks.get("replay_full_at_frames"),
        "growth_after_full_mb": (round(end - marks["replay_full"], 1)
                                 if "replay_full" in marks else None),
        "checkpoint_mb": round(os.path.getsize(run_dir / "checkpoints" / "final.pt") / 2**20, 1),
        "samples_frames_rss_mb_seconds": samples[::10] + [samples[-1]],
        "machine": {"cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads(),
                    "python": platform.python_version(), "torch": torch.__version__},
        "run_dir": str(run_dir),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(json.dumps({k: v for k, v in result.items() if k != "samples_frames_rss_mb_seconds"},
                     indent=2))


if __name__ == "__main__":
    main()
