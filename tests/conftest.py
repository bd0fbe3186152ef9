"""Test-session settings."""

import os

import pytest
import torch

# pytest -n 2 runs two workers on a 2-core machine: one torch thread each avoids
# oversubscribing the cores (four spinning threads on two cores run several times slower)
if os.environ.get("PYTEST_XDIST_WORKER"):
    torch.set_num_threads(1)


#: a training job small enough for a test (seconds), for the tests that need a run folder
TINY_RUN = [
    "scenario=b", "env.num_envs=4", "env.game.max_steps=30", "train.episodes=6",
    "train.steps_per_batch=4", "train.updates_per_batch=2", "train.batch_size=16",
    "train.warmup_frames=16", "train.progress=false", "train.log_every_batches=2",
    "algo.hunters.num_cells=[32,32]", "algo.evader.num_cells=[32,32]",
    "eval.episodes=6", "eval.trajectories=2",
]


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """A finished tiny run through the Python API: ``rcmac.TrainResult``."""
    import rcmac

    return rcmac.train(TINY_RUN, run_dir=tmp_path_factory.mktemp("tiny") / "run")
