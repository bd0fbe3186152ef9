"""Every config mistake fails before anything runs, with one line naming key, value and
what is allowed; a failing wandb never stops or hangs training."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException

from rcmac.cli import CONF_DIR, run_training
from rcmac.training.config import ConfigError, validate_config
from tests.test_training import compose_cfg

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("override, message", [
    ("env.num_envs=0", "env.num_envs=0: must be >= 1"),
    ("env.device=gpu7", "env.device='gpu7': not a torch device"),
    ("device=cuda:3", "no CUDA device is available here"),
    ("scenario=random", None),  # valid: the random scenario with its default 4 hunters
    ("scenario.name=D", "scenario.name='D': one of A, B, C, random"),
    ("scenario.n_hunters=0", "scenario.n_hunters=0: the game needs at least 1 hunter"),
    ("scenario.start_jitter=-1", "scenario.start_jitter=-1.0: must be >= 0"),
    ("scenario.evader_v_max=0", "scenario.evader_v_max=0.0: must be > 0"),
    ("algo.hunters.lr=-0.001", "lr=-0.001: must be > 0"),
    ("algo.evader.gamma=1.5", "gamma=1.5: must be in (0, 1]"),
    ("algo.hunters.num_cells=[0]", "num_cells=[0]"),
    ("algo.hunters.rho_action=sometimes", "rho_action='sometimes'"),
    ("env.game.capture_centroid_radius=20", "capture_centroid_radius=20.0 > capture_ring_radius"),
    ("env.game.capture_contact_radius=12", "capture_contact_radius=12.0 > capture_ring_radius"),
    ("env.game.max_steps=0", "max_steps=0: must be >= 1"),
    ("env.reward.holding_near=20", "holding_near=20.0 must be <= holding_far"),
    ("train.batch_size=0", "train.batch_size=0: must be >= 1"),
    ("train.max_minutes=-5", "train.max_minutes=-5.0: must be > 0"),
    ("train.keep_checkpoints=0", "train.keep_checkpoints=0: must be >= 1"),
    ("eval.episodes=0", "eval.episodes=0"),
    ("logger.backend=mlflow", "logger.backend='mlflow': csv, wandb or tensorboard"),
    ("seed=-1", "seed=-1: must be >= 0"),
])
def test_out_of_range_values_are_named(tmp_path, override, message):
    assert_refused_in_one_line(tmp_path, override, message)


def assert_refused_in_one_line(tmp_path, override: str, message: str | None) -> None:
    """``override`` passes validation (``message`` None) or fails with one line holding
    ``message``."""
    cfg = compose_cfg(tmp_path, override)
    if message is None:
        validate_config(cfg)
        return
    with pytest.raises(ConfigError) as info:
        validate_config(cfg)
    text = str(info.value)
    assert message in text and "\n" not in text


def test_wrong_types_and_unknown_keys_fail_at_composition():
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        with pytest.raises(ConfigCompositionException, match="num_envs"):
            compose("config", overrides=["env.num_envs=many"])
        with pytest.raises(ConfigCompositionException, match="nmu_envs"):
            compose("config", overrides=["env.nmu_envs=4"])
        # the per-group algorithm configs are checked against their algorithm's own schema
        cfg = compose("config", overrides=["algo.hunters.lr=fast"])
    with pytest.raises(ConfigError, match="algo.hunters.*lr.*fast"):
        validate_config(cfg)


def test_cli_refuses_a_bad_value_leaving_nothing_behind(tmp_path):
    run = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-c", "from rcmac.cli import train; train()", "env.num_envs=0",
         f"hydra.run.dir={run}"], capture_output=True, text=True, timeout=300, cwd=ROOT,
        env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1] == \
        "rcmac-train: env.num_envs=0: must be >= 1 (games run at once)"
    assert not run.exists()


def test_unreachable_wandb_falls_back_to_csv_without_hanging(tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_BASE_URL", "http://127.0.0.1:9")  # nothing listens there
    monkeypatch.setenv("WANDB_API_KEY", "x" * 40)
    monkeypatch.delenv("WANDB_MODE", raising=False)
    cfg = compose_cfg(tmp_path, "logger=wandb", "logger.mode=online",
                      "logger.init_timeout_s=10")
    start = time.perf_counter()
    with pytest.warns(UserWarning, match="wandb could not start") as record:
        run_training(cfg)
    assert time.perf_counter() - start < 120
    assert sum("wandb" in str(w.message) for w in record) == 1  # said once
    assert (tmp_path / "metrics" / "train.csv").exists()
