"""Hydra entry points: ``rcmac-train`` (also ``python -m rcmac.train``) and ``rcmac-eval``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig

from rcmac.training.config import register_configs

CONF_DIR = str(Path(__file__).resolve().parents[1] / "conf")
register_configs()


def run_training(cfg: DictConfig) -> dict:
    """Train both groups, draw the curves, play the test episodes; return the test summary."""
    from rcmac.evaluation.curves import plot_training_curves
    from rcmac.evaluation.evaluate import evaluate_against_scripted, evaluate_algorithms
    from rcmac.training.trainer import Trainer

    trainer = Trainer(cfg)
    train_summary = trainer.train()
    run = trainer.run_dir
    if (run / "metrics" / "episodes.csv").exists():
        plot_training_curves(run / "metrics" / "episodes.csv",
                             run / "figures" / "training_curves.png",
                             title=f"scenario {trainer.env.scenario.name}: training")
    else:
        print("no training episode ended within the budget: no training curves drawn")
    e = cfg.eval
    summary = evaluate_algorithms(
        cfg, trainer.algos, episodes=e.episodes, deterministic=e.deterministic,
        hunters=e.hunters, evader=e.evader, trajectories=e.trajectories, seed=e.seed,
        device=cfg.device, out_dir=run / "eval", figures_dir=run / "figures")
    if e.scripted_opponents:
        summary["vs_scripted"] = evaluate_against_scripted(
            cfg, trainer.algos, episodes=e.scripted_episodes, seed=e.seed, device=cfg.device,
            out_dir=run / "eval_vs_scripted")
    summary["first_capture_episode_training"] = train_summary.get("first_capture_episode")
    summary["training_wall_time_s"] = train_summary["wall_time_s"]
    summary["training_episodes"] = train_summary["episodes"]
    (run / "eval" / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"\nrun folder: {run}")
    print(f"  checkpoints: {run / 'checkpoints'}\n  metrics:     {run / 'metrics'}")
    print(f"  figures:     {run / 'figures'}\n  test:        {run / 'eval' / 'summary.json'}")
    print(f"  capture rate over {summary['episodes']} test episodes: "
          f"{summary['capture_rate']:.1%} (escape {summary['escape_rate']:.1%}); "
          f"first capture in training: episode {summary['first_capture_episode_training']}")
    return summary


@hydra.main(config_path=CONF_DIR, config_name="config", version_base="1.3")
def train(cfg: DictConfig) -> float:
    """``rcmac-train``; returns the test capture rate (the objective of sweeps)."""
    return float(run_training(cfg)["capture_rate"])


@hydra.main(config_path=CONF_DIR, config_name="eval", version_base="1.3")
def evaluate(cfg: DictConfig) -> float:
    """``rcmac-eval checkpoint=PATH episodes=500 [evader=potential]``."""
    from rcmac.evaluation.evaluate import evaluate_checkpoint
    from rcmac.training.checkpoint import CheckpointError

    try:
        summary = evaluate_checkpoint(
            cfg.checkpoint, episodes=cfg.episodes, out_dir=cfg.out_dir, device=cfg.device,
            deterministic=cfg.deterministic, hunters=cfg.hunters, evader=cfg.evader,
            trajectories=cfg.trajectories, seed=cfg.seed)
    except CheckpointError as err:
        print(f"rcmac-eval: {err}", file=sys.stderr)
        sys.exit(2)
    print(json.dumps({k: summary[k] for k in ("episodes", "capture_rate", "escape_rate",
                                              "collision_rate", "timeout_rate",
                                              "mean_steps_to_capture")}, indent=2))
    return float(summary["capture_rate"])
