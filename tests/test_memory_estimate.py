"""A run too big for the machine is refused before anything is allocated, with the
estimate, the memory available and the key to lower (docs/reliability.md#memory)."""

import time

import pytest

from rcmac.training.memory import estimate_memory, memory_problem
from rcmac.training.trainer import Trainer
from tests.test_reliability import cli
from tests.test_training import compose_cfg


def test_an_absurd_buffer_size_exits_2_with_the_estimate_before_allocating(tmp_path):
    run = tmp_path / "run"
    start = time.monotonic()
    proc = cli("train", "train.buffer_size=100000000000", f"hydra.run.dir={run}",
               "scenario=a", "train.progress=false", timeout=120)
    took = time.monotonic() - start
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert len(lines) == 1, proc.stderr[-2000:]
    line = lines[0]
    assert line.startswith("rcmac-train: train.buffer_size=100000000000: the run needs about ")
    assert "TB of memory" in line and "is available on this machine" in line
    assert line.endswith("lower train.buffer_size")
    assert took < 60, f"{took:.0f} s: something big was allocated first"
    assert not (run / "checkpoints").exists() and not (run / "metrics").exists()


@pytest.mark.parametrize("override, key", [
    ("env.num_envs=1000000000", "env.num_envs"),
    ("algo.hunters.num_cells=[1000000,1000000]", "algo.hunters.num_cells"),
    ("train.buffer_size=1000000000", "train.buffer_size"),
])
def test_each_big_part_names_its_key(tmp_path, override, key):
    problem = memory_problem(compose_cfg(tmp_path, override), available=16 * 10**9)
    assert problem is not None and problem.startswith(key + "=")
    assert problem.endswith(f"lower {key}") and "16.0 GB is available" in problem
    assert memory_problem(compose_cfg(tmp_path), available=16 * 10**9) is None


def test_the_replay_estimate_matches_the_storage_allocated(tmp_path):
    cfg = compose_cfg(tmp_path, "train.buffer_size=5000", "train.episodes=2")
    estimate = estimate_memory(cfg)["replay"]["bytes"]
    trainer = Trainer(cfg)
    trainer.train()
    allocated = sum(b.storage._storage.bytes() for b in trainer.buffers.values())
    assert 0.9 * allocated <= estimate <= 1.25 * allocated, (estimate, allocated)
