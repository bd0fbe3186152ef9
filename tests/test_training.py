"""The training job end to end: Hydra-composed, a few iterations, into a temporary folder."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from rcmac.checkpoint import CheckpointError, load_checkpoint
from rcmac.cli import CONF_DIR, run_training
from tests.conftest import TINY_RUN

TINY = TINY_RUN  # (tests/conftest.py)


def compose_cfg(run_dir, *extra, drop=()):
    base = [o for o in TINY if not o.startswith(tuple(drop))]
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        return compose("config", overrides=[*base, f"run_dir={run_dir}", *extra])


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    summary = run_training(compose_cfg(run))
    return run, summary


def test_training_run_writes_the_run_folder(trained_run):
    run, summary = trained_run
    for rel in ["checkpoints/final.pt", "checkpoints/latest.pt", "metrics/train.csv",
                "metrics/episodes.csv", "eval/summary.json", "figures/trajectories.png",
                "figures/training_curves.png", "config.yaml"]:
        assert (run / rel).exists(), rel
    s = json.loads((run / "eval" / "summary.json").read_text())
    for key in ["capture_rate", "escape_rate", "collision_rate", "timeout_rate",
                "mean_steps_to_capture", "first_capture_episode", "hunters_mean_reward",
                "evader_mean_reward"]:
        assert key in s
    assert s["episodes"] == 6
    rates = s["capture_rate"] + s["escape_rate"] + s["collision_rate"] + s["timeout_rate"]
    assert rates == pytest.approx(1.0)
    header = (run / "metrics" / "train.csv").read_text().splitlines()[0].split(",")
    # per-group metrics, never a return averaged over the two teams
    for col in ["hunters/episode_reward", "evader/episode_reward", "hunters/loss_qvalue",
                "evader/loss_actor", "hunters/competitor_mse", "capture_rate"]:
        assert col in header
    assert not any(c in ("episode_reward", "reward") for c in header)


def test_checkpoint_holds_both_groups_and_counters(trained_run):
    run, _ = trained_run
    state = load_checkpoint(run / "checkpoints" / "final.pt")
    assert set(state["algorithms"]) == {"hunters", "evader"}
    assert state["counters"]["episodes"] >= 6 and state["counters"]["updates"] > 0
    assert set(state["optimizers"]["hunters"]) >= {"actor", "competitor", "prior", "qvalue"}
    assert state["config"]["scenario"]["name"] == "B"


def test_rcmac_eval_on_the_checkpoint(trained_run, tmp_path):
    run, _ = trained_run
    out = tmp_path / "eval"
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    proc = subprocess.run(
        [sys.executable, "-c", "from rcmac.cli import evaluate; evaluate()",
         f"checkpoint={run}", "episodes=5", f"out_dir={out}", "evader=potential",
         f"hydra.run.dir={tmp_path / 'h'}"],
        capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["episodes"] == 5 and s["players"] == {"hunters": "rcmac", "evader": "potential"}
    assert (out / "trajectories.png").exists()


def test_missing_checkpoint_is_a_clear_error(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoints/final.pt"):
        load_checkpoint(tmp_path)
    bad = tmp_path / "broken.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="broken.pt: cannot be read"):
        load_checkpoint(bad)


def test_scripted_opponent_and_frozen_group(tmp_path):
    cfg = compose_cfg(tmp_path, "agent@algo.evader=scripted", "algo.evader.policy=straight",
                      "train.episodes=4", "eval.episodes=4", drop=("algo.evader",))
    from rcmac.training.trainer import Trainer

    trainer = Trainer(cfg)
    assert trainer.learning == ["hunters"]
    summary = trainer.train()
    assert summary["episodes"] >= 4


def test_unknown_key_fails_with_hydra_message(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "rcmac.train", "train.episodez=3",
         f"hydra.run.dir={tmp_path}"], capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert "episodez" in proc.stderr
    assert not (Path(tmp_path) / "checkpoints").exists()


def test_bad_algorithm_value_is_named():
    from rcmac.algorithms import parse_algo_config

    with pytest.raises(ValueError, match="lr=-0.1"):
        parse_algo_config({"name": "rcmac", "lr": -0.1}, "hunters")
    with pytest.raises(ValueError, match="unknown algorithm 'rcmc'"):
        parse_algo_config({"name": "rcmc"}, "hunters")
    with pytest.raises(ValueError, match="num_cels"):
        parse_algo_config({"name": "rcmac", "num_cels": [3]}, "evader")


def test_wandb_offline_logging_needs_no_account(tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "logger=wandb", "train.episodes=4", "eval.episodes=4")
    trainer = Trainer(cfg)
    assert trainer.logger.wandb_run is not None and trainer.logger.run_id
    trainer.train()
    runs = list((tmp_path / "wandb").glob("offline-run-*"))
    assert runs, "no offline wandb run folder"
    state = load_checkpoint(tmp_path / "checkpoints" / "final.pt")
    assert state["wandb_run_id"] == trainer.logger.run_id


def test_failing_wandb_falls_back_to_csv(tmp_path, monkeypatch):
    import wandb

    def broken_init(*args, **kwargs):
        raise RuntimeError("network unreachable")

    monkeypatch.setattr(wandb, "init", broken_init)
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "logger=wandb", "train.episodes=4")
    with pytest.warns(UserWarning, match="wandb could not start.*CSV only"):
        trainer = Trainer(cfg)
    trainer.train()
    assert (tmp_path / "metrics" / "train.csv").exists()


def test_group_loaded_from_checkpoint_and_frozen(trained_run, tmp_path):
    import torch

    from rcmac.training.trainer import Trainer

    run, _ = trained_run
    cfg = compose_cfg(tmp_path, f"+algo.evader.checkpoint={run}", "algo.evader.frozen=true",
                      "train.episodes=4")
    trainer = Trainer(cfg)
    assert trainer.learning == ["hunters"]
    saved = load_checkpoint(run)["algorithms"]["evader"]
    loaded = trainer.algos["evader"].state_dict()
    assert all(torch.equal(saved[k], loaded[k]) for k in saved)
    trainer.train()
    after = trainer.algos["evader"].state_dict()
    assert all(torch.equal(saved[k], after[k]) for k in saved)  # frozen: never stepped


def test_prior_is_fitted_on_the_newest_window_of_the_buffer():
    import torch

    from rcmac.algorithms import GroupSpec, build_algorithm
    from rcmac.envs import AUVHuntEnv
    from rcmac.training.replay import group_transitions, make_buffer, sample_newest

    env = AUVHuntEnv("A", num_envs=4, seed=0)
    roll = env.rollout(30, break_when_any_done=False)  # 120 transitions
    spec = GroupSpec.from_env(env, "hunters")
    algo = build_algorithm({"name": "rcmac", "num_cells": [8, 8], "prior_window": 30}, spec,
                           "cpu")
    data = group_transitions(roll, "hunters")
    data["next", "hunters", "reward"] = torch.arange(120.0).view(120, 1, 1)  # write order
    buf = make_buffer(100, 16)  # wraps: the oldest 20 are overwritten
    buf.extend(data)
    assert algo.needs_newest
    marks = sample_newest(buf, algo.cfg.prior_window, 500)["next", "hunters", "reward"].flatten()
    assert marks.min() >= 90 and marks.max() == 119
    # the update fits the prior on what the sampler it is handed returns
    seen = []

    def newest(window, n):
        seen.append((window, n))
        return sample_newest(buf, window, n)

    out = algo.update(buf.sample(), newest=newest)
    assert seen == [(30, 16)] and "loss_prior" in out
    assert algo.optimizers["prior"].param_groups[0]["weight_decay"] > 0
    assert algo.optimizers["actor"].param_groups[0]["weight_decay"] == 0


def test_warmup_larger_than_buffer_is_refused():
    from rcmac.training.config import TrainConfig

    with pytest.raises(ValueError, match="warmup_frames=2048 > train.buffer_size=1024"):
        TrainConfig(buffer_size=1024)


def test_scripted_default_policy_depends_on_the_group(tmp_path):
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "agent@algo.evader=scripted", "agent@algo.hunters=scripted",
                      drop=("algo.",))
    trainer = Trainer(cfg)
    assert type(trainer.algos["hunters"].policy).__name__ == "InterceptHunters"
    assert type(trainer.algos["evader"].policy).__name__ == "StraightToTargetEvader"
    assert trainer.learning == []


def test_summary_splits_the_wall_time(trained_run):
    run, _ = trained_run
    s = json.loads((run / "metrics" / "train_summary.json").read_text())
    assert s["collect_s"] > 0 and s["update_s"] > 0 and s["other_s"] >= 0
    assert s["collect_s"] + s["update_s"] + s["other_s"] == pytest.approx(s["wall_time_s"],
                                                                           rel=1e-6)
    assert s["other_share"] == pytest.approx(s["other_s"] / s["wall_time_s"])
    assert s["updates_per_s"] == pytest.approx(s["updates"] / s["wall_time_s"])
    assert s["frames_per_s"] == pytest.approx(s["frames"] / s["wall_time_s"])
    assert s["time_to_capture_rate_s"] is None  # (no stop_capture_rate asked for)


def test_training_stops_at_the_capture_rate(tmp_path):
    # intercept hunters catch an untrained evader in A: the run stops long before 500
    # episodes, once the capture rate of the last (up to) 4 episodes reaches 3/4
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "scenario=a", "agent@algo.hunters=scripted",
                      "train.episodes=500", "train.stop_capture_rate=0.75",
                      "train.capture_window=4", "env.game.max_steps=400",
                      drop=("scenario", "env.game.max_steps", "train.episodes", "algo.hunters"))
    trainer = Trainer(cfg)
    summary = trainer.train()
    assert summary["episodes"] < 500
    assert summary["time_to_capture_rate_s"] is not None
    assert 0 < summary["time_to_capture_rate_s"] <= summary["wall_time_s"]
    window = trainer.tracker.episodes[-4:]  # the window when it stopped (counted from 1 on)
    assert sum(e.captured for e in window) / len(window) >= 0.75


def test_resume_with_another_capture_threshold_goes_on(tmp_path):
    # a run that stopped at 3/4 captures, resumed asking for a higher rate over a longer
    # window, trains on (it does not stop at once on the old threshold's time)
    from omegaconf import OmegaConf

    from rcmac.checkpoint import load_resumable
    from rcmac.training.trainer import Trainer

    over = ["scenario=a", "agent@algo.hunters=scripted", "train.episodes=500",
            "train.stop_capture_rate=0.75", "train.capture_window=4",
            "env.game.max_steps=400"]
    drop = ("scenario", "env.game.max_steps", "train.episodes", "algo.hunters")
    first = Trainer(compose_cfg(tmp_path, *over, drop=drop))
    done = first.train()
    assert done["time_to_capture_rate_s"] is not None
    state = load_resumable(tmp_path)
    cfg = OmegaConf.create(state["config"])
    cfg.train.stop_capture_rate, cfg.train.capture_window = 0.99, 40
    again = Trainer(cfg, resume=state)
    assert again.capture_reached_s is None
    again.train()
    assert again.counters["batches"] > done["batches"]


def test_an_alpha_per_action_component_trains_logs_and_loads(tmp_path):
    # algo.<group>.alpha_per_component: one tuned weight per action component, each logged
    # with its component's entropy, kept in the checkpoint and loaded by the evaluation
    from rcmac.evaluation.loading import load_algorithms

    run_training(compose_cfg(tmp_path, "algo.evader.alpha_per_component=true",
                             "algo.evader.target_entropy=-6"))
    header = (tmp_path / "metrics" / "train.csv").read_text().splitlines()[0].split(",")
    for k in range(3):
        assert f"evader/alpha_{k}" in header and f"evader/entropy_{k}" in header
    assert "hunters/alpha_0" not in header and "hunters/alpha" in header
    ckpt = load_checkpoint(tmp_path / "checkpoints" / "final.pt")
    assert ckpt["algorithms"]["evader"]["loss.log_alpha"].shape == (3,)
    assert ckpt["algorithms"]["hunters"]["loss.log_alpha"].shape == ()
    _, algos, _ = load_algorithms(tmp_path / "checkpoints" / "final.pt")
    loss = algos["evader"].loss
    assert loss.alpha_per_component and loss.alpha.shape == (3,)
    assert loss.target_entropy.tolist() == [-2.0, -2.0, -2.0]
    torch.testing.assert_close(loss.log_alpha.detach(), ckpt["algorithms"]["evader"]["loss.log_alpha"])
