"""Competitive training: both groups learn at once (paper Sec. 3.5, Algorithm 1).

Data flows one way: config -> env + one algorithm per group -> collector ->
one replay buffer per group -> each group's loss -> its optimisers. The run
folder gets ``checkpoints/``, ``metrics/``, ``figures/`` and ``eval/``.
"""

from __future__ import annotations

import json
import math
import random
import shutil
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm.auto import tqdm

from rcmac.envs.config import make_env, to_plain
from rcmac.evaluation.metrics import EpisodeTracker, summarize
from rcmac.policies import JointPolicy
from rcmac.training.algorithms import Algorithm, GroupSpec, build_algorithm
from rcmac.training.checkpoint import load_checkpoint, save_checkpoint
from rcmac.training.logging import MetricsLogger
from rcmac.training.replay import GROUP_ORDER, NextOtherAction, group_transitions, make_buffer


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def build_algorithms(algo_cfg: dict, env, device) -> dict[str, Algorithm]:
    """One algorithm instance per group, from ``cfg.algo.<group>``."""
    algos = {}
    for g in GROUP_ORDER:
        if g not in algo_cfg:
            raise ValueError(f"algo.{g} is missing: give each group an algorithm "
                             f"(e.g. algo=rcmac, or algo.{g}.name=scripted)")
        spec = GroupSpec.from_env(env, g)
        group_cfg = dict(algo_cfg[g])
        ckpt = group_cfg.pop("checkpoint", None)  # start this group from an earlier run
        algo = build_algorithm(group_cfg, spec, device, env=env)
        if ckpt:
            state = load_checkpoint(ckpt, map_location=device)
            if g not in state["algorithms"]:
                raise ValueError(f"algo.{g}.checkpoint={ckpt}: it holds no {g!r} group")
            try:
                algo.load_state_dict(state["algorithms"][g])
            except RuntimeError as err:
                raise ValueError(f"algo.{g}.checkpoint={state['path']} does not fit this "
                                 f"{g} network (another scenario or width?): {err}") from err
        algos[g] = algo
    return algos


class Trainer:
    """Runs one competitive training job from a composed :class:`~rcmac.training.config.Config`."""

    def __init__(self, cfg: DictConfig | dict, run_dir: str | Path | None = None):
        self.cfg = cfg if isinstance(cfg, DictConfig) else OmegaConf.create(cfg)
        c = self.cfg
        self.run_dir = Path(run_dir if run_dir is not None else c.run_dir).resolve()
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if c.train.num_threads:
            torch.set_num_threads(int(c.train.num_threads))
        seed_everything(int(c.seed))
        self.device = torch.device(c.device)
        self.env = make_env(c.env, c.scenario, seed=int(c.seed), device=str(self.device))
        self.algos = build_algorithms(to_plain(c.algo), self.env, self.device)
        self.learning = [g for g, a in self.algos.items() if a.learns]
        self.policy = JointPolicy({g: a.policy for g, a in self.algos.items()})
        self.buffers = {
            g: make_buffer(c.train.buffer_size, c.train.batch_size, self.device)
            for g in self.learning
        }
        self.next_actions = {g: NextOtherAction(g) for g in self.learning
                             if self.algos[g].needs_next_other_action}
        self.tracker = EpisodeTracker(self.env.num_envs, self.device)
        self.counters = {"frames": 0, "batches": 0, "updates": 0, "episodes": 0}
        self.logger = MetricsLogger(self.run_dir, c.logger, to_plain(c))
        self.elapsed = 0.0
        OmegaConf.save(c, self.run_dir / "config.yaml", resolve=True)

    # -------------------------------------------------------------- checkpoints
    def state(self) -> dict[str, Any]:
        return {
            "config": to_plain(self.cfg),
            "algorithms": {g: a.state_dict() for g, a in self.algos.items()},
            "optimizers": {g: a.optimizer_state() for g, a in self.algos.items()
                           if hasattr(a, "optimizer_state")},
            "counters": dict(self.counters),
            "elapsed_s": self.elapsed,
            "wandb_run_id": self.logger.run_id,
        }

    def save(self, name: str) -> Path:
        return save_checkpoint(self.state(), self.run_dir / "checkpoints" / f"{name}.pt")

    # --------------------------------------------------------------------- loop
    def _done(self) -> bool:
        t = self.cfg.train
        if self.counters["episodes"] >= t.episodes:
            return True
        if t.max_frames is not None and self.counters["frames"] >= t.max_frames:
            return True
        return t.max_minutes is not None and self.elapsed >= 60 * t.max_minutes

    def train(self) -> dict[str, Any]:
        from torchrl.collectors import Collector

        c, env = self.cfg, self.env
        frames_per_batch = env.num_envs * c.train.steps_per_batch
        collector = Collector(env, self.policy, frames_per_batch=frames_per_batch,
                              total_frames=-1, device=self.device,
                              auto_register_policy_transforms=False)
        timed = c.train.max_minutes is not None  # the bar follows whichever budget is set
        bar = tqdm(total=round(60 * c.train.max_minutes) if timed else c.train.episodes,
                   unit="s" if timed else "episode", desc="training", dynamic_ncols=True,
                   disable=not c.train.progress, initial=round(self.elapsed) if timed else 0)
        start = time.perf_counter() - self.elapsed
        last_ckpt = time.perf_counter()
        recent: list = []
        losses: dict[str, list[float]] = {}
        try:
            for batch in collector:
                self.counters["frames"] += batch.numel()
                self.counters["batches"] += 1
                episodes = self.tracker.update(batch)
                self.counters["episodes"] += len(episodes)
                recent = (recent + episodes)[-200:]
                if episodes:
                    self.logger.log_episodes([
                        {**asdict(e), "frames": self.counters["frames"]} for e in episodes])
                for g in self.learning:
                    self.buffers[g].extend(self._transitions(batch, g))
                    for k, v in self.algos[g].after_collection(self.buffers[g]).items():
                        losses.setdefault(f"{g}/{k}", []).append(torch.as_tensor(v))
                if all(len(self.buffers[g]) >= c.train.warmup_frames for g in self.learning):
                    for _ in range(c.train.updates_per_batch):
                        for g in self.learning:
                            out = self.algos[g].update(self.buffers[g].sample())
                            for k, v in out.items():
                                losses.setdefault(f"{g}/{k}", []).append(v)
                        self.counters["updates"] += 1
                self.elapsed = time.perf_counter() - start
                if timed:
                    bar.update(max(0, min(round(self.elapsed), bar.total) - bar.n))
                else:
                    bar.update(min(len(episodes), max(0, c.train.episodes - bar.n)))
                if self.counters["batches"] % c.train.log_every_batches == 0 or self._done():
                    row = self._log_row(recent, losses)
                    losses = {}
                    bar.set_postfix(episodes=self.counters["episodes"],
                                    fps=f"{row['frames_per_s']:.0f}",
                                    capture=f"{row['capture_rate']:.2f}",
                                    escape=f"{row['escape_rate']:.2f}")
                if time.perf_counter() - last_ckpt >= 60 * c.train.checkpoint_every_min:
                    self.save("latest")
                    last_ckpt = time.perf_counter()
                if self._done():
                    break
        finally:
            collector.shutdown()
            bar.close()
        final = self.save("final")
        shutil.copyfile(final, final.with_name("latest.pt"))
        self.logger.finish()
        summary = {**summarize(self.tracker.episodes), **self.counters,
                   "wall_time_s": self.elapsed, "checkpoint": str(final)}
        (self.run_dir / "metrics" / "train_summary.json").write_text(json.dumps(summary, indent=2))
        return summary

    def _transitions(self, batch, g: str):
        extra = self.algos[g].extra_keys
        if g in self.next_actions:
            return self.next_actions[g](group_transitions(batch, g, extra, flatten=False))
        return group_transitions(batch, g, extra)

    def _log_row(self, recent, losses) -> dict[str, Any]:
        s = summarize(recent) if recent else {}
        row = {
            **self.counters, "elapsed_s": self.elapsed,
            "frames_per_s": self.counters["frames"] / max(self.elapsed, 1e-9),
            "capture_rate": s.get("capture_rate", math.nan),
            "escape_rate": s.get("escape_rate", math.nan),
            "collision_rate": s.get("collision_rate", math.nan),
            "timeout_rate": s.get("timeout_rate", math.nan),
            "mean_steps": s.get("mean_steps", math.nan),
        }
        for g in GROUP_ORDER:
            row[f"{g}/episode_reward"] = s.get(f"{g}_mean_reward", math.nan)
            row[f"{g}/reward_per_step"] = s.get(f"{g}_reward_per_step", math.nan)
        row.update({k: torch.stack(v).float().mean().item() for k, v in losses.items()})
        self.logger.log(row, step=self.counters["frames"])
        return row
