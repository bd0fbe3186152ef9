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
