"""The faults of the reliability probe (docs/reliability.md#faults-tried): checkpoint files
that carry code, interrupted log rewrites, runs that meet in one folder, NaN/inf in the
config, eval values checked before training, signals in the test phase, orphaned temp
files, disk full, checkpoint size and mode, rcmac-report on bad folders."""

import csv
import os
import pickle
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from rcmac.checkpoint import CheckpointError, load_checkpoint
from rcmac.cli import run_training
from tests.test_training import compose_cfg

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["train.buffer_size=400", "train.episodes=4", "eval.episodes=4", "eval.trajectories=0"]


def cli(entry: str, *args, timeout=300):
    return subprocess.run([sys.executable, "-c", f"from rcmac.cli import {entry}; {entry}()",
                           *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A tiny finished run (small replay, so its checkpoints are small)."""
    run = tmp_path_factory.mktemp("finished")
    run_training(compose_cfg(run, *SMALL))
    return run


# ------------------------------------------------------------- 1. code in a checkpoint
class Payload:
    """Unpickling this runs code: it appends a line to ``marker``."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'a').write('code ran')",))


def _poisoned(finished, folder: Path, marker: Path) -> Path:
    """A copy of ``finished``'s final checkpoint with a payload in it (as a run folder)."""
    state = torch.load(finished / "checkpoints" / "final.pt", weights_only=False)
    state["wandb_run_id"] = Payload(marker)
    (folder / "checkpoints").mkdir(parents=True)
    for name in ("final.pt", "latest.pt"):
        torch.save(state, folder / "checkpoints" / name)
    return folder


def test_checkpoint_loading_never_runs_code_from_the_file(finished, tmp_path):
    marker = tmp_path / "PWNED"
    run = _poisoned(finished, tmp_path / "run", marker)
    bare, legacy = tmp_path / "bare.pt", tmp_path / "legacy.pt"
    torch.save(Payload(marker), bare)  # not even a checkpoint
    legacy.write_bytes(pickle.dumps(Payload(marker)))  # plain pickle, no torch zip
    for path in (run, run / "checkpoints" / "latest.pt", bare, legacy):
        with pytest.raises(CheckpointError) as info:
            load_checkpoint(path)
        assert str(path if path.suffix else path / "checkpoints" / "final.pt") in str(info.value)
        assert not marker.exists(), f"{path}: code from the file ran"
    assert "builtins.exec" in str(pytest.raises(CheckpointError, load_checkpoint, bare).value)
    # the project's own checkpoints (NumPy RNG state, TensorDicts) still load
    state = load_checkpoint(finished)
    assert state["rng"]["numpy"][1].dtype.name == "uint32"


def test_resume_eval_and_warm_start_refuse_a_poisoned_checkpoint(finished, tmp_path):
    marker = tmp_path / "PWNED"
    run = _poisoned(finished, tmp_path / "run", marker)
    with pytest.raises(CheckpointError, match="builtins.exec"):  # resume=
        run_training(compose_cfg(tmp_path / "h", f"resume={run}"))
    with pytest.raises(CheckpointError, match="builtins.exec"):  # +algo.<g>.checkpoint=
        run_training(compose_cfg(tmp_path / "warm", *SMALL, f"+algo.evader.checkpoint={run}"))
    proc = cli("evaluate", f"checkpoint={run}", "episodes=2", "trajectories=0")  # rcmac-eval
    assert proc.returncode == 2, proc.stderr[-2000:]
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith("rcmac-eval: ") and "final.pt: refused" in line and "exec" in line
    assert not marker.exists()


# --------------------------------------------------------- 2. logs survive interrupts
def _csv(path: Path, n: int) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "reward"])
        w.writerows([i, i * 0.5] for i in range(1, n + 1))


def test_an_interrupted_log_rewrite_keeps_the_history(tmp_path, monkeypatch):
    from rcmac.training.logging import CSVWriter

    path = tmp_path / "episodes.csv"
    _csv(path, 1000)
    before = path.read_bytes()

    def interrupted(self, rows):  # Ctrl-C once the rewrite has begun
        for i, r in enumerate(rows):
            if i == 10:
                raise KeyboardInterrupt
            self.writerow(r)

    monkeypatch.setattr(csv.DictWriter, "writerows", interrupted)
    with pytest.raises(KeyboardInterrupt):
        CSVWriter(path).truncate(500)  # a resume drops the rows after its checkpoint
    assert path.read_bytes() == before  # nothing lost
    with pytest.raises(KeyboardInterrupt):  # the same when a new column grows the header
        w = CSVWriter(path)
        w.truncate(1000)
        w.write({"index": 1001, "reward": 0.0, "new_column": 1.0})
    assert path.read_bytes() == before
    monkeypatch.undo()
    w = CSVWriter(path)
    w.truncate(500)  # the next resume works
    assert len(list(csv.DictReader(path.open()))) == 500
    assert not list(tmp_path.glob(".*.tmp"))


# ------------------------------------------------------- 3. one owner per run folder
HOLD = ("import sys, time; from rcmac.training.rundir import claim_run_dir; "
        "claim_run_dir(sys.argv[1], fresh=False); print('held', flush=True); time.sleep(600)")


def _holder(folder: Path) -> subprocess.Popen:
    """Another process that owns ``folder`` (as a run training in it would)."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], stdout=subprocess.PIPE,
                            text=True, cwd=ROOT)
    assert proc.stdout.readline().strip() == "held"
    return proc


def _copy(finished, dest: Path) -> Path:
    import shutil

    shutil.copytree(finished, dest, ignore=shutil.ignore_patterns(".rcmac.lock"))
    return dest


def test_a_folder_in_use_is_refused_for_a_new_run_and_a_resume(finished, tmp_path):
    from rcmac.training.config import ConfigError

    busy = tmp_path / "busy"
    busy.mkdir()
    run = _copy(finished, tmp_path / "running")
    holders = [_holder(busy), _holder(run)]
    try:
        with pytest.raises(ConfigError, match=rf"in use by pid {holders[0].pid} on "):
            run_training(compose_cfg(busy, *SMALL))
        assert sorted(p.name for p in busy.iterdir()) == [".rcmac.lock"]  # nothing written
        rows = (run / "metrics" / "episodes.csv").read_bytes()
        with pytest.raises(ConfigError, match=rf"in use by pid {holders[1].pid} .*resume"):
            run_training(compose_cfg(tmp_path / "h", f"resume={run}"))
        assert (run / "metrics" / "episodes.csv").read_bytes() == rows
    finally:
        for p in holders:
            p.kill()
            p.wait()
    # the owner died (SIGKILL): its lock is stale and the resume goes on
    summary = run_training(compose_cfg(tmp_path / "h", f"resume={run}"))
    assert summary["episodes"] == 4 and (run / "eval" / "summary.json").exists()
    assert (run / ".rcmac.lock").read_text() == ""  # released when the run ended


def test_a_fresh_run_never_replaces_a_finished_one(finished, tmp_path):
    run = _copy(finished, tmp_path / "done")
    before = (run / "checkpoints" / "final.pt").read_bytes()
    rows = (run / "metrics" / "episodes.csv").read_bytes()
    proc = cli("train", "scenario=b", "env.num_envs=4", "seed=5", f"hydra.run.dir={run}")
    assert proc.returncode == 2, proc.stderr[-2000:]
    line = proc.stderr.strip().splitlines()[-1]
    assert line == (f"rcmac-train: {run}: already holds a run (checkpoints, metrics, "
                    f"config.yaml); continue it with rcmac-train resume={run}, or start the "
                    "new run in another folder (hydra.run.dir=...)")
    assert (run / "checkpoints" / "final.pt").read_bytes() == before
    assert (run / "metrics" / "episodes.csv").read_bytes() == rows


def test_default_run_folders_differ_for_jobs_started_in_the_same_second(tmp_path):
    code = ("from hydra import compose, initialize_config_dir; from rcmac.cli import CONF_DIR\n"
            "with initialize_config_dir(config_dir=CONF_DIR, version_base='1.3'):\n"
            "    c = compose('config', return_hydra_config=True)\n"
            "print(c.hydra.run.dir)")
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                              cwd=ROOT) for _ in range(2)]
    dirs = [p.communicate(timeout=120)[0].strip() for p in procs]
    assert all(d.startswith("runs/") for d in dirs) and dirs[0] != dirs[1]
    assert all(d.endswith(f"_A_{p.pid}") for d, p in zip(dirs, procs, strict=True))


# ------------------------------------------- 5, 6. NaN/inf and eval.* before training
@pytest.mark.parametrize("override, message", [
    ("scenario.evader_start=[nan,nan,nan]", "scenario.evader_start=[nan, nan, nan]: must be "
                                            "a finite number"),
    ("scenario.hunter_starts=[[nan,1.0,1.0]]", "scenario.hunter_starts=[[nan, 1.0, 1.0]]"),
    ("scenario.hunter_v_max=nan", "scenario.hunter_v_max=nan: must be a finite number"),
    ("scenario.evader_v_max=inf", "scenario.evader_v_max=inf: must be a finite number"),
    ("scenario.start_jitter=nan", "scenario.start_jitter=nan"),
    ("scenario.start_jitter=inf", "scenario.start_jitter=inf"),
    ("scenario.random_margin=nan", "scenario.random_margin=nan"),
    ("env.game.dt=inf", "env.game.dt=inf: must be a finite number"),
    ("env.game.box=[inf,inf,inf]", "env.game.box=[inf, inf, inf]"),
    ("env.reward.finish_capture=nan", "env.reward.finish_capture=nan"),
    ("env.reward.detect_radius=nan", "env.reward.detect_radius=nan"),
    ("env.reward.hunter_terms.finish=inf", "env.reward.hunter_terms.finish=inf"),
    ("env.reward.detect_radius=inf", None),  # inf means "always detected": the default
    ("algo.hunters.lr=nan", "algo.hunters.lr=nan: must be a finite number"),
    ("algo.hunters.grad_clip=nan", "algo.hunters.grad_clip=nan"),
    ("algo.evader.alpha_init=nan", "algo.evader.alpha_init=nan"),
    ("algo.hunters.beta=inf", "algo.hunters.beta=inf"),
    ("train.max_minutes=nan", "train.max_minutes=nan"),
    ("train.max_minutes=inf", "train.max_minutes=inf: must be a finite number (null: no limit)"),
    ("train.checkpoint_every_min=nan", "train.checkpoint_every_min=nan"),
    ("train.stop_capture_rate=nan", "train.stop_capture_rate=nan"),
    ("logger.init_timeout_s=nan", "logger.init_timeout_s=nan"),
    ("eval.hunters=foo", "eval.hunters='foo': the scripted hunters are intercept, lookahead, pursuit"),
    ("eval.evader=foo", "eval.evader='foo': the scripted evader are evasive, potential, straight"),
    ("eval.seed=-1", "eval.seed=-1: must be >= 0"),
    ("seed=99999999999999999999", "seed=99999999999999999999: must be < 2**63"),
])
def test_nan_inf_and_eval_values_are_refused_before_training(tmp_path, override, message):
    from tests.test_validation import assert_refused_in_one_line

    assert_refused_in_one_line(tmp_path, override, message)


def test_dataclasses_refuse_nan_and_inf_when_built_from_python():
    import math

    from rcmac.algorithms import parse_algo_config
    from rcmac.envs.params import GameParams, RewardParams

    with pytest.raises(ValueError, match="dt=inf: must be a finite number"):
        GameParams(dt=math.inf)
    with pytest.raises(ValueError, match="detect_radius=nan"):
        RewardParams(detect_radius=math.nan)
    with pytest.raises(ValueError, match="exploration_sigma=nan"):
        parse_algo_config({"name": "maddpg", "exploration_sigma": math.nan}, "hunters")


def test_rcmac_eval_checks_its_values_before_reading_the_checkpoint(tmp_path):
    for args, line in [
        (["episodes=0"], "rcmac-eval: episodes=0: must be >= 1 (test episodes)"),
        (["evader=foo"], "rcmac-eval: evader='foo': the scripted evader are evasive, "
                         "potential, straight (or null: the learned ones)"),
        (["device=cuda:3"], "rcmac-eval: device='cuda:3': no CUDA device is available here; "
                            "use cpu"),
    ]:
        if torch.cuda.is_available() and args == ["device=cuda:3"]:
            continue
        proc = cli("evaluate", f"checkpoint={tmp_path / 'nothing.pt'}", *args)
        assert proc.returncode == 2 and proc.stderr.strip().splitlines()[-1] == line, \
            proc.stderr[-2000:]


# ------------------------------------------------------ 7. signals outside the loop
def test_sigterm_in_the_last_batch_stops_the_run(tmp_path, monkeypatch):
    import signal

    from rcmac.training.trainer import Trainer, TrainingInterrupted

    cfg = compose_cfg(tmp_path, *SMALL, "train.episodes=100000", "train.max_frames=64",
                      "train.checkpoint_every_min=null")
    trainer = Trainer(cfg)
    step = trainer._step

    def last_batch(batch):
        step(batch)
        if trainer.counters["frames"] >= 64:  # the budget's last batch
            os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(trainer, "_step", last_batch)
    with pytest.raises(TrainingInterrupted) as info:
        trainer.train()
    assert info.value.signum == signal.SIGTERM
    assert info.value.checkpoint.name == "ckpt_00000004.pt"
    assert not (tmp_path / "checkpoints" / "final.pt").exists()  # no test phase was played


def test_sigterm_in_the_test_phase_says_how_to_finish(tmp_path):
    import signal
    import time

    run = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-c", "from rcmac.cli import train; train()", *SMALL,
         "scenario=b", "env.num_envs=4", "env.game.max_steps=30", "train.steps_per_batch=4",
         "train.updates_per_batch=1", "train.batch_size=16", "train.warmup_frames=16",
         "train.progress=false", "algo.hunters.num_cells=[16]", "algo.evader.num_cells=[16]",
         "eval.episodes=400", "eval.scripted_opponents=true", f"hydra.run.dir={run}"],
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, cwd=ROOT,
        env={**os.environ, "PYTHONWARNINGS": "ignore"})
    final = run / "checkpoints" / "final.pt"
    deadline = time.time() + 300
    while not final.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    assert proc.poll() is None, proc.stderr.read()[-2000:]
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 128 + signal.SIGTERM, err[-2000:]
    lines = err.strip().splitlines()
    assert lines[-2] == ("rcmac-train: stopped by SIGTERM outside the training loop; the "
                         "checkpoints are intact")
    assert lines[-1] == (f"  continue with: rcmac-train resume={run} (it plays the test "
                         "episodes again)")
    assert not (run / "eval" / "summary.json").exists()
    run_training(compose_cfg(tmp_path / "h", f"resume={run}"))  # ... which finishes it
    assert (run / "eval" / "summary.json").exists()


# --------------------------------------- 8, 9, 10. temp files, disk full, size and mode
def test_temp_files_of_a_killed_write_are_removed_on_the_next_start(finished, tmp_path):
    run = _copy(finished, tmp_path / "run")
    orphans = [run / "checkpoints" / ".ckpt_00000002.pt.qbxfs93o.tmp",
               run / "checkpoints" / ".latest.pt.4242.tmp",
               run / "metrics" / ".episodes.csv.4242.tmp"]
    for f in orphans:
        f.write_bytes(b"\0" * 1000)
    run_training(compose_cfg(tmp_path / "h", f"resume={run}"))
    assert not any(f.exists() for f in orphans)


def test_disk_full_names_the_file_and_the_cause(tmp_path, monkeypatch):
    import errno

    from rcmac.checkpoint import save_checkpoint

    def full(obj, f, *a, **k):
        f.write(b"x" * 100)
        raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 1224960 "
                           "vs 1224848")

    monkeypatch.setattr(torch, "save", full)
    path = tmp_path / "checkpoints" / "ckpt_00000003.pt"
    with pytest.raises(CheckpointError) as info:
        save_checkpoint({"x": 1}, path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: the checkpoint could not be written (") and "\n" not in msg
    assert "MB free there (disk full?)" in msg and "previous checkpoint is intact" in msg

    def no_space(obj, f, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", no_space)
    with pytest.raises(CheckpointError, match="no space left on the device"):
        save_checkpoint({"x": 1}, path)
    assert list(path.parent.iterdir()) == []  # no temp file left behind


def test_checkpoint_mode_follows_the_umask(tmp_path):
    from rcmac.checkpoint import save_checkpoint

    old = os.umask(0o022)
    try:
        path = save_checkpoint({"x": torch.zeros(2)}, tmp_path / "a.pt")
        assert path.stat().st_mode & 0o777 == 0o644
        os.umask(0o077)
        path = save_checkpoint({"x": torch.zeros(2)}, tmp_path / "b.pt")
        assert path.stat().st_mode & 0o777 == 0o600
    finally:
        os.umask(old)


# ------------------------------------------------------------------ 4. rcmac-report
def test_report_names_bad_folders_lists_unfinished_ones_and_never_pools_configs(tmp_path,
                                                                              capsys):
    import json

    import yaml

    from rcmac.report import main
    from tests.test_report import fake_run

    root = tmp_path / "sweep"
    for i, seed in enumerate((0, 1)):
        fake_run(root, f"a{i}", "rcmac", "A", seed, capture=0.5)
    other = fake_run(root, "longer", "rcmac", "A", 0, capture=0.9)  # another budget
    cfg = yaml.safe_load((other / "config.yaml").read_text())
    cfg["train"]["episodes"] = 4000
    (other / "config.yaml").write_text(yaml.safe_dump(cfg))
    again = fake_run(root, "a0_again", "rcmac", "A", 0, capture=0.5)  # seed 0 once more
    broken = {"cut": '{"capture_rate": 0.5, "esc', "list": "[]",
              "null": json.dumps({"capture_rate": None, "escape_rate": 0.1})}
    for name, text in broken.items():
        run = fake_run(root, name, "rcmac", "A", 7, capture=0.5)
        (run / "eval" / "summary.json").write_text(text)
    bad_yaml = fake_run(root, "yaml", "rcmac", "A", 8, capture=0.5)
    (bad_yaml / "config.yaml").write_text("seed: [1,\n  scenario: {")
    unfinished = fake_run(root, "unfinished", "rcmac", "A", 9, capture=0.5)
    (unfinished / "eval" / "summary.json").unlink()
    partial = fake_run(root, "partial", "rcmac", "A", 10, capture=0.5)  # killed in its panel
    summary = json.loads((partial / "eval" / "summary.json").read_text())
    del summary["training_wall_time_s"]
    (partial / "eval" / "summary.json").write_text(json.dumps(summary))

    assert main([str(root)]) == 0
    err = capsys.readouterr().err
    for name in broken:
        assert f"{root / name / 'eval' / 'summary.json'}: " in err
    assert f"{bad_yaml / 'config.yaml'}: unreadable" in err
    assert f"{unfinished}: unfinished" in err
    assert f"{partial}: unfinished (eval/summary.json is the test games' partial one" in err
    assert f"{again}: the same config and seed 0" in err
    md = (root / "report" / "report.md").read_text()
    assert "## Not included" in md and f"{unfinished}: unfinished" in md
    table = md.split("## Test episodes against the learned opponent")[1].split("\n## ")[0]
    rows = [ln for ln in table.splitlines() if ln.startswith("| A | rcmac")]
    assert len(rows) == 2, rows  # the two budgets are two rows, never one mean
    assert any("[train.episodes=1000] | 2 |" in r for r in rows)
    assert any("[train.episodes=4000] | 1 |" in r for r in rows)
    report = json.loads((root / "report" / "report.json").read_text())
    assert sorted(v["seeds"] for v in report.values()) == [[0], [0, 1]]


# ----------------------------------------------------------- 11. one line, status 2
def test_correct_integer_starts_are_accepted(tmp_path):
    from rcmac.training.config import validate_config

    validate_config(compose_cfg(tmp_path, "scenario=a", "scenario.hunter_starts=[[200,100,80]]",
                                drop=("scenario",)))


def test_a_deleted_log_or_a_pipe_is_one_line_not_a_traceback_or_a_hang(finished, tmp_path):
    from rcmac.training.config import ConfigError

    run = _copy(finished, tmp_path / "run")
    (run / "metrics" / "train.csv").unlink()
    with pytest.raises(ConfigError, match=r"train.csv: missing, but the checkpoint counts \d+ "
                                          "rows in it; put the file back"):
        run_training(compose_cfg(tmp_path / "h", f"resume={run}"))
    fifo = tmp_path / "fifo.pt"
    os.mkfifo(fifo)
    with pytest.raises(CheckpointError, match="fifo.pt: not a regular file"):
        load_checkpoint(fifo)  # (opening a FIFO for reading would wait for a writer)


STOP_MID_TEST = """
import os, signal
import rcmac.evaluation.evaluate as ev
play = ev.play_test_episodes
def stopping(env, policy, **kw):  # SIGTERM once some test games have ended, not all
    def act(td):
        done = td.get("done", None)
        if done is not None and done.any() and not done.all():
            os.kill(os.getpid(), signal.SIGTERM)
        return policy(td)
    return play(env, act, **kw)
ev.play_test_episodes = stopping
from rcmac.cli import train
train()
"""


def test_sigterm_in_the_test_episodes_writes_the_finished_games(tmp_path):
    import json
    import signal

    run = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-c", STOP_MID_TEST, *SMALL, "scenario=a", "env.num_envs=4",
         "env.game.max_steps=200", "train.max_frames=64", "train.steps_per_batch=4",
         "train.updates_per_batch=1", "train.batch_size=16", "train.warmup_frames=16",
         "train.progress=false", "algo.hunters.num_cells=[16]", "algo.evader.num_cells=[16]",
         "eval.episodes=64", "eval.hunters=intercept",  # (captures at different steps)
         f"hydra.run.dir={run}"], capture_output=True, text=True, cwd=ROOT, timeout=300,
        env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr[-2000:]
    partial = run / "eval" / "summary.partial.json"
    s = json.loads(partial.read_text())
    rows = (run / "eval" / "episodes.partial.csv").read_text().splitlines()[1:]
    assert s["partial"] is True and s["episodes_planned"] == 64
    assert 0 < s["episodes_finished"] == s["episodes"] == len(rows) < 64
    assert 0 <= s["capture_rate"] <= 1 and "capture_rate_ci95" in s
    lines = proc.stderr.strip().splitlines()
    assert lines[-3] == (f"rcmac-train: the {len(rows)} of 64 test games that had ended are in "
                         f"{partial} (marked partial)")
    assert lines[-2].endswith("the checkpoints are intact")
    assert lines[-1].startswith(f"  continue with: rcmac-train resume={run}")
    assert not (run / "eval" / "summary.json").exists()
    run_training(compose_cfg(tmp_path / "h", f"resume={run}"))  # finishes the test
    assert json.loads((run / "eval" / "summary.json").read_text())["episodes"] == 64
    assert not partial.exists() and not (run / "eval" / "episodes.partial.csv").exists()
