"""Slow: the make-train preset learns to capture in scenario A. `make test-slow`."""

import json

import pytest
from hydra import compose, initialize_config_dir

from rcmac.cli import CONF_DIR
from rcmac.training.trainer import Trainer


@pytest.mark.slow
def test_hunters_learn_to_capture_in_scenario_a(tmp_path):
    # the make-train preset on a 6-minute budget; its full run first captured at episode 65
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        cfg = compose("config", overrides=["+preset=make_train", "train.max_minutes=6",
                                           "train.progress=false", f"run_dir={tmp_path}"])
    summary = Trainer(cfg).train()
    assert summary["first_capture_episode"] is not None, json.dumps(summary)
    assert summary["capture_rate"] > 0.05, json.dumps(summary)
