"""Nothing lost on a crash: exact resume after SIGKILL, checkpoints on SIGTERM, clear errors
for bad checkpoints, and training that stops on NaN keeping the last good checkpoint."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from rcmac.algorithms import GroupSpec, build_algorithm
from rcmac.checkpoint import CheckpointError, load_checkpoint, load_resumable
from rcmac.training.trainer import Trainer, TrainingDiverged
from tests.test_training import compose_cfg

ROOT = Path(__file__).resolve().parents[1]
# RCMAC hunters against a MASAC evader: the prior's window and MASAC's held-back next
# actions are both part of what must survive; 40 batches, a checkpoint every 10
RUN = ["scenario=a", "agent@algo.evader=masac", "env.num_envs=4", "env.game.max_steps=40",
       "train.episodes=100000", "train.max_frames=640", "train.steps_per_batch=4",
       "train.updates_per_batch=2", "train.batch_size=16", "train.warmup_frames=32",
       "train.buffer_size=400", "train.checkpoint_every_batches=10",
       "train.checkpoint_every_min=null", "train.log_every_batches=5", "train.num_threads=1",
       "train.progress=false", "algo.hunters.num_cells=[32,32]", "algo.evader.num_cells=[32,32]",
       "algo.hunters.prior_window=64", "eval.episodes=4", "eval.trajectories=0"]
TIMING = {"elapsed_s", "frames_per_s"}


def cli(*args):
    return [sys.executable, "-c", "from rcmac.cli import train; train()", *args]


def env():
    return {**os.environ, "PYTHONWARNINGS": "ignore"}


def run_cli(*args, timeout=600):
    return subprocess.run(cli(*args), capture_output=True, text=True, env=env(),
                          timeout=timeout, cwd=ROOT)


def start_and_signal(run_dir: Path, sig: int, after: str = "ckpt_00000010.pt"):
    """Start a run, send ``sig`` once its checkpoint ``after`` exists, return the process."""
    proc = subprocess.Popen(cli(*RUN, f"hydra.run.dir={run_dir}"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env(), cwd=ROOT)
    target = run_dir / "checkpoints" / after
    deadline = time.time() + 300
    while not target.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before it could be stopped: " + proc.stderr.read()
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=300)
    return proc.returncode, err


def read_rows(path: Path) -> list[dict]:
    with path.open() as f:
        return [{k: v for k, v in r.items() if k not in TIMING} for r in csv.DictReader(f)]


def assert_same_state(sa: dict, sb: dict):
    """Two checkpoints' counters and every weight of both groups are equal."""
    assert sa["counters"] == sb["counters"]
    for g in ("hunters", "evader"):
        pa, pb = sa["algorithms"][g], sb["algorithms"][g]
        assert pa.keys() == pb.keys()
        for k in pa:
            assert torch.equal(pa[k], pb[k]), (g, k)


def assert_same_run(a: Path, b: Path):
    assert_same_state(load_checkpoint(a / "checkpoints" / "final.pt"),
                      load_checkpoint(b / "checkpoints" / "final.pt"))
    assert (a / "metrics" / "episodes.csv").read_text() == \
        (b / "metrics" / "episodes.csv").read_text()
    assert read_rows(a / "metrics" / "train.csv") == read_rows(b / "metrics" / "train.csv")


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    run = tmp_path_factory.mktemp("whole") / "run"
    proc = run_cli(*RUN, f"hydra.run.dir={run}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return run


def test_sigkill_between_checkpoints_then_resume_is_the_same_run(uninterrupted, tmp_path):
    run = tmp_path / "killed"
    code, _ = start_and_signal(run, signal.SIGKILL)
    assert code == -signal.SIGKILL
    assert not (run / "checkpoints" / "final.pt").exists()
    before = load_checkpoint(run / "checkpoints" / "latest.pt")["counters"]["batches"]
    assert 10 <= before < 40
    proc = run_cli(f"resume={run}", f"hydra.run.dir={tmp_path / 'h'}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert not (tmp_path / "h").exists()  # the resumed run writes into its own folder only
    assert_same_run(uninterrupted, run)


def test_sigterm_checkpoints_and_exits_then_resumes(uninterrupted, tmp_path):
    run = tmp_path / "stopped"
    code, err = start_and_signal(run, signal.SIGTERM)
    assert code == 128 + signal.SIGTERM
    assert "SIGTERM" in err and f"rcmac-train resume={run}" in err
    state = load_checkpoint(run / "checkpoints" / "latest.pt")
    assert state["counters"]["batches"] >= 10
    ckpts = sorted((run / "checkpoints").glob("ckpt_*.pt"))
    assert ckpts and len(ckpts) <= 3  # train.keep_checkpoints
    proc = run_cli(f"resume={run}", "train.progress=true", f"hydra.run.dir={tmp_path / 'h'}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert_same_run(uninterrupted, run)


def test_bad_checkpoints_are_named_and_nothing_is_overwritten(uninterrupted, tmp_path):
    latest = uninterrupted / "checkpoints" / "latest.pt"
    broken = tmp_path / "broken"
    (broken / "checkpoints").mkdir(parents=True)
    data = latest.read_bytes()
    (broken / "checkpoints" / "latest.pt").write_bytes(data[: len(data) // 2])  # truncated
    before = sorted(p.name for p in broken.rglob("*"))
    proc = run_cli(f"resume={broken}", f"hydra.run.dir={tmp_path / 'h'}")
    assert proc.returncode == 2
    line = proc.stderr.strip().splitlines()[-1]
    assert str(broken / "checkpoints" / "latest.pt") in line and "truncated" in line
    assert sorted(p.name for p in broken.rglob("*")) == before
    assert (broken / "checkpoints" / "latest.pt").read_bytes() == data[: len(data) // 2]
    with pytest.raises(CheckpointError, match="no checkpoints/latest.pt"):
        load_resumable(tmp_path)
    with pytest.raises(CheckpointError, match="not found"):
        load_resumable(tmp_path / "nothing.pt")
    state = torch.load(latest, weights_only=False)
    state["format_version"] = 99
    torch.save(state, tmp_path / "future.pt")
    with pytest.raises(CheckpointError, match="future.pt: checkpoint format 99"):
        load_resumable(tmp_path / "future.pt")


def test_resume_refuses_to_change_the_game(uninterrupted, tmp_path):
    proc = run_cli(f"resume={uninterrupted}", "env.num_envs=8",
                   f"hydra.run.dir={tmp_path / 'h'}")
    assert proc.returncode == 2
    assert "env.num_envs: a resumed run keeps its own config" in proc.stderr


def test_resume_a_finished_run_with_a_larger_budget(uninterrupted, tmp_path):
    run = tmp_path / "more"
    shutil.copytree(uninterrupted, run)
    proc = run_cli(f"resume={run}", "train.max_frames=800", f"hydra.run.dir={tmp_path / 'h'}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    state = load_checkpoint(run / "checkpoints" / "final.pt")
    assert state["counters"]["frames"] == 800 and state["config"]["train"]["max_frames"] == 800


def test_a_run_killed_in_its_test_games_plays_them_again_on_resume(uninterrupted, tmp_path):
    """Killed after training, while its test games or panel were played (eval/ half
    written): the resume trains nothing more and writes the test and the panel."""
    run = tmp_path / "in_test"
    shutil.copytree(uninterrupted, run)
    shutil.rmtree(run / "eval")
    before = load_checkpoint(run / "checkpoints" / "final.pt")
    proc = run_cli(f"resume={run}", "eval.panel=true", "eval.scripted_episodes=2",
                   f"hydra.run.dir={tmp_path / 'h'}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert_same_state(before, load_checkpoint(run / "checkpoints" / "final.pt"))
    assert json.loads((run / "eval" / "summary.json").read_text())["episodes"] == 4
    panel = json.loads((run / "eval" / "panel.json").read_text())
    assert "final" in panel and panel["final"]


def test_nan_stops_training_naming_the_loss_group_and_update(tmp_path):
    cfg = compose_cfg(tmp_path, "train.checkpoint_every_batches=2",
                      "train.checkpoint_every_min=null", "train.episodes=1000",
                      "train.max_frames=2000")
    trainer = Trainer(cfg)
    evader = trainer.algos["evader"]
    real_update, calls = evader.update, []

    def poisoned(batch, **kw):
        calls.append(1)
        if len(calls) == 9:  # corrupt one critic weight: the next critic loss is NaN
            next(evader.loss.qvalue_network_params.values(True, True)).data.fill_(float("nan"))
        return real_update(batch, **kw)

    evader.update = poisoned
    with pytest.raises(TrainingDiverged) as info:
        trainer.train()
    msg = str(info.value)
    assert "group evader, update 9 (rcmac)" in msg and "loss_qvalue=nan" in msg
    assert "last good checkpoint" in msg
    assert not (tmp_path / "checkpoints" / "final.pt").exists()
    good = load_checkpoint(tmp_path / "checkpoints" / "latest.pt")
    assert good["counters"]["updates"] < 9
    for v in good["algorithms"]["evader"].values():
        assert torch.isfinite(v.float()).all()


def test_a_kill_while_naming_a_checkpoint_leaves_latest_to_resume_from(tmp_path, monkeypatch):
    """The state goes to latest.pt before it gets its name (ckpt_N.pt, final.pt): a run killed
    between the two still resumes, and no named checkpoint exists without its latest.pt."""
    import rcmac.training.trainer as trainer_module

    cfg = compose_cfg(tmp_path, "train.checkpoint_every_batches=1000",
                      "train.checkpoint_every_min=null", "train.max_frames=400")
    trainer = Trainer(cfg)
    trainer.train()
    done = load_checkpoint(tmp_path / "checkpoints" / "final.pt")["counters"]

    def killed(src, dst):
        raise KeyboardInterrupt  # the process dies before the named link is made

    monkeypatch.setattr(trainer_module, "link_or_copy", killed)
    trainer.counters["batches"] += 1
    with pytest.raises(KeyboardInterrupt):
        trainer.save("ckpt_99999999")
    assert not (tmp_path / "checkpoints" / "ckpt_99999999.pt").exists()
    state = load_resumable(tmp_path)
    assert state["counters"]["batches"] == done["batches"] + 1


def test_gradient_clipping_per_network():
    spec = GroupSpec(group="hunters", n_agents=2, observation_dim=5, action_dim=3,
                     state_dim=9, group_sizes={"hunters": 2, "evader": 1})
    from tests.test_baselines import fake_batch

    algo = build_algorithm({"name": "masac", "num_cells": [16], "grad_clip": 100.0,
                            "grad_clip_per_network": {"actor": 1e-4}}, spec, "cpu")
    assert algo.grad_clip_limits() == {"actor": 1e-4, "qvalue": 100.0, "alpha": 100.0}
    algo.update(fake_batch(spec))
    actor = torch.nn.utils.get_total_norm([p.grad for p in algo._param_groups["actor"]])
    critic = torch.nn.utils.get_total_norm([p.grad for p in algo._param_groups["qvalue"]])
    assert actor <= 1.0001e-4 and critic > 1e-3
    with pytest.raises(ValueError, match=r"unknown network\(s\) \['critic'\].*'actor'"):
        build_algorithm({"name": "masac", "grad_clip_per_network": {"critic": 1.0}}, spec, "cpu")


def test_resumed_run_continues_its_wandb_run(tmp_path, monkeypatch):
    from rcmac.cli import run_training

    monkeypatch.setenv("WANDB_SILENT", "true")
    cfg = compose_cfg(tmp_path, "logger=wandb", "logger.mode=offline")
    run_training(cfg)
    first = load_checkpoint(tmp_path / "checkpoints" / "final.pt")["wandb_run_id"]
    assert first
    again = compose_cfg(tmp_path / "elsewhere", "logger=wandb", "logger.mode=offline",
                        f"resume={tmp_path}")
    run_training(again)
    state = load_checkpoint(tmp_path / "checkpoints" / "final.pt")
    assert state["wandb_run_id"] == first
    runs = sorted(p.name for p in (tmp_path / "wandb").glob("offline-run-*"))
    assert len(runs) == 2 and all(r.endswith(first) for r in runs)


@pytest.mark.slow
def test_resumes_killed_at_random_moments_keep_the_history_and_finish(uninterrupted, tmp_path):
    """SIGKILL a resume at seeded random moments (while it imports, rewrites the metrics,
    trains or writes a checkpoint), several times; after each kill the metrics written up to
    the newest checkpoint are those of the run never interrupted, and the last resume ends
    with the same run."""
    import random

    rng = random.Random(15)
    run = tmp_path / "killed"
    code, _ = start_and_signal(run, signal.SIGKILL)
    assert code == -signal.SIGKILL
    # how long a whole resume takes here: the kills fall inside that span
    shutil.copytree(run, tmp_path / "timed")
    start = time.time()
    assert run_cli(f"resume={tmp_path / 'timed'}", f"hydra.run.dir={tmp_path / 'h'}"
                   ).returncode == 0
    span = time.time() - start
    whole = {k: read_rows(uninterrupted / "metrics" / f"{k}.csv") for k in ("train", "episodes")}
    deadline = time.time() + 10 * span + 120
    kills, batch = 0, 10
    for attempt in range(5):
        # every other try (while checkpoints lie ahead) just after the next interval
        # checkpoint appears: inside training, a log row or the next write; else a moment
        # anywhere in the resume's span (imports, metric rewrites, test episodes)
        ahead = [b for b in (20, 30) if b > batch]
        when = ((f"ckpt_{ahead[0]:08d}.pt", rng.uniform(0.0, 0.3)) if ahead and attempt % 2 == 0
                else (None, rng.uniform(0.05, 0.9) * span))
        proc = subprocess.Popen(cli(f"resume={run}", f"hydra.run.dir={tmp_path / 'h'}"),
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                env=env(), cwd=ROOT)
        if when[0] is not None:
            while not (run / "checkpoints" / when[0]).exists() and proc.poll() is None and \
                    time.time() < deadline:
                time.sleep(0.005)
        try:
            proc.wait(timeout=when[1])
        except subprocess.TimeoutExpired:
            proc.kill()
        err = proc.communicate(timeout=60)[1]
        assert proc.returncode in (0, -signal.SIGKILL), (attempt, when, err[-2000:])
        kills += proc.returncode == -signal.SIGKILL
        state = load_checkpoint(run / "checkpoints" / "latest.pt")
        batch = state["counters"]["batches"]
        print(f"resume {attempt}: killed at {when}, status {proc.returncode}, latest: batch "
              f"{batch}")
        for k, n in state["log_rows"].items():
            rows = read_rows(run / "metrics" / f"{k}.csv")
            assert len(rows) >= n and rows[:n] == whole[k][:n], (attempt, when, k)
        assert time.time() < deadline, "the resumes took too long"
    assert kills >= 2, f"only {kills} of 5 resumes were killed before they ended"
    proc = run_cli(f"resume={run}", f"hydra.run.dir={tmp_path / 'h'}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert_same_run(uninterrupted, run)
