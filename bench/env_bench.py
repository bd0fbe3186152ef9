"""Env throughput: the raw batched step and the step through torchrl's Collector.

Writes ``bench/results/env.json``: for scenario C (7 agents) at several batch
sizes, env-steps/s and agent-steps/s of

* ``raw``: ``env.step(td)`` in a loop (the TorchRL step of the batched game, eager);
* ``raw_compiled``: the same with ``compile_step=True`` (the tensor maths through
  ``torch.compile``; compilation time excluded, reported apart);
* ``collector``: ``torchrl.collectors.Collector`` with a random policy (eager and
  compiled step).

Usage: ``python bench/env_bench.py [--sizes 1 64 1024 4096] [--seconds 3] [--device cpu]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import torch

from rcmac.envs import AUVHuntEnv

RESULTS = Path(__file__).resolve().parent / "results"


def _timed_loop(fn, seconds: float, min_iters: int = 5) -> tuple[int, float]:
    iters, start = 0, time.perf_counter()
    while True:
        fn()
        iters += 1
        elapsed = time.perf_counter() - start
        if iters >= min_iters and elapsed >= seconds:
            return iters, elapsed


def bench_raw(num_envs: int, seconds: float, device: str, compile_step: bool) -> dict:
    t0 = time.perf_counter()
    env = AUVHuntEnv("C", num_envs=num_envs, device=device, compile_step=compile_step, seed=0)
    td = env.rand_action(env.reset())
    env.step(td)  # warm-up (and compilation)
    warmup = time.perf_counter() - t0
    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)

    def one():
        env.step(td)
        sync()

    iters, elapsed = _timed_loop(one, seconds)
    steps = iters * num_envs / elapsed
    return {"env_steps_per_s": steps, "agent_steps_per_s": steps * (env.n_hunters + 1),
            "iters": iters, "warmup_s": warmup}


def bench_collector(num_envs: int, seconds: float, device: str, compile_step: bool) -> dict:
    from torchrl.collectors import Collector

    env = AUVHuntEnv("C", num_envs=num_envs, device=device, compile_step=compile_step, seed=0)
    steps_per_batch = max(8, min(256, 65536 // num_envs))
    frames = steps_per_batch * num_envs
    collector = Collector(env, None, frames_per_batch=frames, total_frames=-1, device=device)
    it = iter(collector)
    next(it)  # warm-up (and compilation)
    iters, elapsed = _timed_loop(lambda: next(it), seconds, min_iters=2)
    collector.shutdown()
    steps = iters * frames / elapsed
    return {"env_steps_per_s": steps, "agent_steps_per_s": steps * (env.n_hunters + 1),
            "batches": iters, "frames_per_batch": frames}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--no-compile", action="store_true", help="skip the compiled runs")
    parser.add_argument("--out", default=str(RESULTS / "env.json"))
    args = parser.parse_args()

    rows = []
    modes = [False] if args.no_compile else [False, True]
    for n in args.sizes:
        for compiled in modes:
            raw = bench_raw(n, args.seconds, args.device, compiled)
            col = bench_collector(n, args.seconds, args.device, compiled)
            row = {"scenario": "C", "agents": 7, "num_envs": n, "compile_step": compiled,
                   "raw": raw, "collector": col}
            rows.append(row)
            print(f"num_envs={n:5d} compiled={compiled!s:5}  raw {raw['agent_steps_per_s'] / 1e6:7.3f} M"
                  f" agent-steps/s  collector {col['agent_steps_per_s'] / 1e6:7.3f} M", flush=True)
    out = {
        "benchmark": "env",
        "device": args.device,
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
        "load_average_at_start": os.getloadavg(),
        "targets": {"collector_agent_steps_per_s_at_4096": 2e6, "raw_agent_steps_per_s_at_4096": 8e6},
        "results": rows,
    }
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
