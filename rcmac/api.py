"""The Python API, for notebooks and scripts (docs/python.md).

    import rcmac

    run = rcmac.train(["scenario=a", "train.episodes=20", "env.num_envs=8"])
    run.run_dir, run.summary["capture_rate"]
    model = rcmac.load(run.run_dir)          # both groups' policies and the run's config
    env = rcmac.make_env("b", num_envs=64)   # the game alone
    rcmac.evaluate(run.run_dir, episodes=200, evader="potential")

Every function composes the same Hydra configs as the command-line tools (``overrides``
are the same ``key=value`` strings), so a config that works on the command line works
here. Nothing here touches matplotlib's backend.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

__all__ = ["LoadedRun", "TrainResult", "compose", "evaluate", "load", "make_env", "train"]


def compose(overrides: Sequence[str] = (), config_name: str = "config",
            return_hydra_config: bool = False) -> DictConfig:
    """The composed config of ``rcmac-train overrides...`` (``config_name="eval"``: of
    ``rcmac-eval``), with ``run_dir`` left to the caller. Unknown keys raise Hydra's error.
    ``return_hydra_config``: with Hydra's own node (``hydra.runtime.choices``: the config
    group chosen for each slot, presets' choices included)."""
    from rcmac.cli import compose_config

    return compose_config(overrides, config_name, return_hydra_config)


@dataclass
class TrainResult:
    """What :func:`train` returns: the run folder and the test summary (``eval/summary.json``)."""

    run_dir: Path
    summary: dict[str, Any]
    config: DictConfig

    @property
    def checkpoint(self) -> Path:
        return self.run_dir / "checkpoints" / "final.pt"


def _new_run_dir(cfg: DictConfig, root: Path) -> Path:
    stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
    base = root / f"{stamp}_{cfg.scenario.name}"
    path, k = base, 1
    while path.exists():  # two runs started in the same second get their own folders
        path, k = Path(f"{base}_{k}"), k + 1
    return path


def train(overrides: Sequence[str] = (), *, run_dir: str | Path | None = None,
          runs_root: str | Path = "runs") -> TrainResult:
    """Train as ``rcmac-train overrides...`` does, in this process; return the run.

    ``run_dir`` (default: ``runs_root/<date>_<time>_<scenario>``) receives everything the
    command line writes: checkpoints, metrics, figures, test results. ``resume=RUN``
    continues a run in its own folder. Raises :class:`rcmac.training.config.ConfigError`
    for a bad value (the command line's exit status 2).
    """
    from rcmac.cli import run_training

    cfg = compose(overrides)
    resumed = bool(cfg.get("resume"))
    if not resumed:
        cfg.run_dir = str(Path(run_dir) if run_dir is not None
                          else _new_run_dir(cfg, Path(runs_root)))
    summary = run_training(cfg, overrides=list(overrides))
    if resumed:
        from rcmac.checkpoint import find_checkpoint, run_dir_of

        out = run_dir_of(find_checkpoint(cfg.resume, prefer=("latest",)))
    else:
        out = Path(cfg.run_dir)
    out = out.resolve()
    return TrainResult(run_dir=out, summary=summary,
                       config=OmegaConf.load(out / "config.yaml"))


@dataclass
class LoadedRun:
    """A checkpoint's groups, ready to act: see :func:`load`."""

    config: DictConfig
    algorithms: dict[str, Any]
    checkpoint: Path
    policies: dict[str, Any] = field(default_factory=dict)

    @property
    def policy(self):
        """Both groups' policies as one TorchRL policy for the whole env
        (:class:`rcmac.policies.JointPolicy`)."""
        from rcmac.policies import JointPolicy

        return JointPolicy(self.policies)

    def make_env(self, num_envs: int = 1, *, seed: int | None = None, device: str = "cpu"):
        """The run's own game (scenario, rules, rewards), ``num_envs`` games at once."""
        from rcmac.envs.config import make_env as env_from_config

        return env_from_config(self.config.env, self.config.scenario, seed=seed,
                               num_envs=num_envs, device=device, compile_step=False)


def load(checkpoint: str | Path, device: str = "cpu") -> LoadedRun:
    """The policies and config of a checkpoint file or run folder (``final.pt``, else
    ``latest.pt``). ``policies[group]`` is a TensorDict module reading
    ``(group, "observation")``; act deterministically under
    ``torchrl.envs.utils.set_exploration_type(ExplorationType.DETERMINISTIC)``.
    """
    from rcmac.evaluation.loading import load_algorithms

    cfg, algos, state = load_algorithms(checkpoint, device)
    return LoadedRun(config=cfg, algorithms=algos, checkpoint=Path(state["path"]),
                     policies={g: a.policy for g, a in algos.items()})


def make_env(scenario: str = "a", *, num_envs: int = 1, overrides: Sequence[str] = (),
             seed: int | None = None, device: str = "cpu"):
    """An :class:`rcmac.envs.AUVHuntEnv` as ``rcmac-train scenario=... overrides...`` would
    build it (``overrides`` such as ``env.game.max_steps=300`` or ``scenario.n_hunters=6``)."""
    from rcmac.envs.config import make_env as env_from_config

    cfg = compose([f"scenario={scenario.lower()}", *overrides])
    return env_from_config(cfg.env, cfg.scenario, seed=seed, num_envs=num_envs, device=device,
                           compile_step=False)


def evaluate(checkpoint: str | Path, *, episodes: int = 500, hunters: str | None = None,
             evader: str | None = None, deterministic: bool = False, seed: int = 12345,
             trajectories: int = 4, out_dir: str | Path | None = None,
             device: str = "cpu") -> dict[str, Any]:
    """Test episodes as ``rcmac-eval`` plays them; returns the summary (also written to
    ``out_dir``, by default ``<run>/eval_<checkpoint>[_<group>-<scripted>]``)."""
    from rcmac.evaluation.evaluate import evaluate_checkpoint

    return evaluate_checkpoint(checkpoint, episodes=episodes, out_dir=out_dir, device=device,
                               deterministic=deterministic, hunters=hunters, evader=evader,
                               trajectories=trajectories, seed=seed)
