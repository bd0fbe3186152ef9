"""The CUDA path in one short script: the game and the learning on the GPU, and their speed.

1. Builds a ``device=cuda`` training job (RCMAC on both sides, scenario C, the step
   compiled) and checks that the games in progress, the replay buffers, every parameter and
   the optimiser states are on the GPU; trains for ``--minutes`` and checks that the
   parameters are finite and moved.
2. Update throughput on the GPU (RCMAC, MASAC, MADDPG; C hunters and random:32 hunters;
   width 256 and 1024; minibatch 256 and 4096) and its share of the GPU's fp32 matmul rate.
3. The raw game step at 4096 and 65536 games.

Writes ``bench/results/cuda.json``; exits 3 when no GPU is visible.

Usage: ``python bench/cuda_check.py [--minutes 1]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import torch

OUT = Path(__file__).resolve().parent / "results" / "cuda.json"


def devices_of(trainer) -> dict[str, list[str]]:
    seen: dict[str, set[str]] = {"game": set(), "replay": set(), "parameters": set(),
                                 "optimizer_state": set()}
    state = trainer.env.game_state()
    for k in ("eta", "steps"):  # (the generator's state is a CPU byte tensor on any device)
        seen["game"].add(str(state[k].device.type))
    for buf in trainer.buffers.values():
        for t in buf.storage._storage.values(True, True):
            seen["replay"].add(str(t.device.type))
    for algo in trainer.algos.values():
        for p in algo.parameters():
            seen["parameters"].add(str(p.device.type))
        for opt in getattr(algo, "optimizers", {}).values():
            for st in opt.state.values():
                for t in st.values():
                    if torch.is_tensor(t) and t.ndim > 0:
                        seen["optimizer_state"].add(str(t.device.type))
    return {k: sorted(v) for k, v in seen.items()}


def train_on_gpu(minutes: float, device: str) -> dict:
    from hydra import compose, initialize_config_dir

    from rcmac.cli import CONF_DIR
    from rcmac.training.trainer import Trainer

    with tempfile.TemporaryDirectory() as run_dir:
        with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
            cfg = compose("config", overrides=[
                "scenario=c", "algo=rcmac", f"device={device}", "env.compile_step=true",
                "env.num_envs=256", "train.steps_per_batch=8", "train.updates_per_batch=8",
                f"train.max_minutes={minutes}", "train.episodes=100000000",
                "train.progress=false", "train.checkpoint_every_min=null",
                f"run_dir={run_dir}"])
        trainer = Trainer(cfg)
        before = {g: [p.detach().clone() for p in a.parameters()]
                  for g, a in trainer.algos.items()}
        summary = trainer.train()
        where = devices_of(trainer)
        moved = {g: any(not torch.equal(b, p.detach()) for b, p in zip(
            before[g], a.parameters(), strict=True)) for g, a in trainer.algos.items()}
    ok = all(v == [device] for v in where.values()) and all(moved.values())
    return {"ok": ok, "devices": where, "parameters_moved": moved,
            **{k: summary[k] for k in ("frames", "updates", "frames_per_s", "updates_per_s",
                                       "collect_s", "update_s", "other_s", "other_share")}}


def updates_on_gpu(seconds: float, device: str, sizes) -> list[dict]:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from update_bench import measure

    from rcmac.algorithms import GroupSpec, build_algorithm
    from rcmac.envs import AUVHuntEnv
    from rcmac.profiling import matmul_rate
    from rcmac.training.replay import NextOtherAction, group_transitions, make_buffer

    rate = matmul_rate(4096 if device == "cuda" else 1024, device=device)
    rows = []
    for cell in ("C", "random:32"):  # hunters
        scenario, _, hunters = cell.partition(":")
        env = AUVHuntEnv(scenario, num_envs=512, seed=0, device=device,
                         n_hunters=int(hunters) if hunters else None)
        roll = env.rollout(16, break_when_any_done=False)
        spec = GroupSpec.from_env(env, "hunters")
        roll["hunters", "predicted_other_action"] = torch.zeros(
            *roll["hunters", "action"].shape[:-1], spec.other_action_dim, device=device)
        for algo_name in ("rcmac", "masac", "maddpg"):
            for width, batch in sizes:
                algo = build_algorithm({"name": algo_name, "num_cells": [width, width],
                                        "share_params": True}, spec, device)
                buf = make_buffer(20_000, batch, device)
                tr = (NextOtherAction("hunters")(group_transitions(
                    roll, "hunters", algo.extra_keys, flatten=False))
                      if algo.needs_next_other_action
                      else group_transitions(roll, "hunters", algo.extra_keys))
                buf.extend(tr)
                ups, flops = measure(algo, buf, seconds)  # (a host sync every update)
                rows.append({"cell": cell, "algorithm": algo_name, "width": width,
                             "batch_size": batch, "updates_per_s": ups,
                             "gflop_per_update": flops / 1e9,
                             "share_of_matmul_rate": ups * flops / rate})
                print(f"{cell:9s} {algo_name:6s} w={width:4d} b={batch:4d} {ups:7.1f} "
                      f"updates/s, {ups * flops / rate:.1%} of matmul", flush=True)
    return [{"matmul_tflop_per_s": rate / 1e12}, *rows]


def env_on_gpu(device: str, sizes) -> list[dict]:
    from rcmac.envs import AUVHuntEnv

    rows = []
    sync = torch.cuda.synchronize if device == "cuda" else (lambda: None)
    for n in sizes:
        env = AUVHuntEnv("C", num_envs=n, device=device, compile_step=True, seed=0)
        td = env.reset()
        td.set(("hunters", "action"), torch.zeros(n, 6, 3, device=device))
        td.set(("evader", "action"), torch.zeros(n, 1, 3, device=device))
        for _ in range(5):
            env.step(td)
        sync()
        steps, start = 0, time.perf_counter()
        while time.perf_counter() - start < 2:
            env.step(td)
            steps += 1
        sync()
        rate = steps * n * 7 / (time.perf_counter() - start)
        rows.append({"num_envs": n, "agent_steps_per_s": rate})
        print(f"game step, {n} games: {rate / 1e6:.1f} M agent-steps/s", flush=True)
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=1.0)
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--device", default="cuda",
                   help="cpu: the same checks, small, on the CPU (to try the script)")
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args()
    dev = args.device
    if dev == "cuda" and not torch.cuda.is_available():
        print("no GPU visible: nothing to check", file=sys.stderr)
        sys.exit(3)
    out = {"benchmark": "cuda", "device": dev,
           "gpu": torch.cuda.get_device_name(0) if dev == "cuda" else None}
    out["training"] = train_on_gpu(args.minutes, dev)
    print(json.dumps(out["training"], indent=2), flush=True)
    big = dev == "cuda"
    out["updates"] = updates_on_gpu(args.seconds, dev, ((256, 256), (256, 4096), (1024, 4096))
                                    if big else ((64, 64),))
    out["env"] = env_on_gpu(dev, (4096, 65536) if big else (256,))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.out}")
    sys.exit(0 if out["training"]["ok"] else 1)


if __name__ == "__main__":
    main()
