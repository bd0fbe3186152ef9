"""Sweeps through Hydra's plugins: joblib in parallel, Optuna on the test capture rate, and
(slow suite) SLURM's submitit through its local executor and Ray through a local cluster."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
TINY = ["scenario=b", "env.num_envs=4", "env.game.max_steps=30", "train.episodes=4",
        "train.steps_per_batch=4", "train.updates_per_batch=1", "train.batch_size=16",
        "train.warmup_frames=16", "train.progress=false", "eval.episodes=4",
        "eval.trajectories=0", "algo.hunters.num_cells=[16]", "algo.evader.num_cells=[16]"]


def multirun(sweep_dir, *overrides, timeout=600, extra_path=()):
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    if extra_path:
        env["PYTHONPATH"] = os.pathsep.join([*map(str, extra_path), env.get("PYTHONPATH", "")])
    proc = subprocess.run(
        [sys.executable, "-c", "from rcmac.cli import train; train()", "--multirun", *TINY,
         *overrides, f"hydra.sweep.dir={sweep_dir}"],
        capture_output=True, text=True, env=env, timeout=timeout, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def job_summaries(sweep_dir):
    return {p.parent.parent.name: json.loads(p.read_text())
            for p in Path(sweep_dir).glob("*/eval/summary.json")}


def test_joblib_grid_runs_every_cell(tmp_path):
    sweep = tmp_path / "sweep"
    multirun(sweep, "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "algo=rcmac,maddpg",
             "seed=0,1")
    runs = job_summaries(sweep)
    assert len(runs) == 4
    cells = set()
    for job in runs:
        cfg = yaml.safe_load((sweep / job / "config.yaml").read_text())
        cells.add((cfg["algo"]["hunters"]["name"], cfg["seed"]))
    assert cells == {("rcmac", 0), ("rcmac", 1), ("maddpg", 0), ("maddpg", 1)}


def test_optuna_maximises_the_test_capture_rate(tmp_path):
    sweep = tmp_path / "optuna"
    multirun(sweep, "hydra/sweeper=capture_rate", "hydra.sweeper.n_trials=2",
             "algo.hunters.lr=tag(log, interval(1e-4, 1e-3))")
    result = yaml.safe_load((sweep / "optimization_results.yaml").read_text())
    trials = job_summaries(sweep)
    assert len(trials) == 2
    # the objective is what each trial's evaluation summary says
    assert result["best_value"] == max(s["capture_rate"] for s in trials.values())
    assert 1e-4 <= result["best_params"]["algo.hunters.lr"] <= 1e-3


@pytest.mark.slow
def test_submitit_local_executor(tmp_path):
    sweep = tmp_path / "submitit"
    multirun(sweep, "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10",
             "seed=0,1")
    assert len(job_summaries(sweep)) == 2
    assert (sweep / ".submitit").is_dir()


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("hydra_plugins.hydra_ray_launcher") is None
                    and not os.environ.get("RCMAC_RAY_PATH"),
                    reason="hydra-ray-launcher not installed (pip install -e '.[ray]')")
def test_ray_launcher_on_a_local_cluster(tmp_path):
    sweep = tmp_path / "ray"
    extra = [os.environ["RCMAC_RAY_PATH"]] if os.environ.get("RCMAC_RAY_PATH") else []
    multirun(sweep, "hydra/launcher=ray_cluster", "hydra.launcher.ray.init.num_cpus=2",
             "seed=0,1", timeout=900, extra_path=extra)
    assert len(job_summaries(sweep)) == 2
