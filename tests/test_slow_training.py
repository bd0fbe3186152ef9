"""Slow: the make-train preset learns to capture in scenario A, and `make train`'s recipe
learns hunters that catch the scripted evaders. `make test-slow`."""

import json

import pytest
from hydra import compose, initialize_config_dir

from rcmac.cli import CONF_DIR
from rcmac.training.trainer import Trainer
from tests.test_make_train import PRESETS


@pytest.mark.slow
def test_hunters_learn_to_capture_in_scenario_a(tmp_path):
    # the make-train preset on a frame budget (a 6-minute one made 149k frames beside another
    # test and never captured; alone it passed), so the run is the same under any load
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        cfg = compose("config", overrides=["+preset=make_train", "train.max_minutes=null",
                                           "train.max_frames=250000", "seed=0",
                                           "train.progress=false", f"run_dir={tmp_path}"])
    summary = Trainer(cfg).train()
    assert summary["first_capture_episode"] is not None, json.dumps(summary)
    assert summary["capture_rate"] > 0.05, json.dumps(summary)


@pytest.mark.slow
def test_make_trains_recipe_learns_hunters_that_catch_fixed_evaders(tmp_path):
    """`make train`'s recipe (self-play, the campaign's A budget of 480,000 frames, 5-20
    minutes on one core of a 2-core machine): its hunters catch the scripted
    straight-to-target and potential-field evaders. In the campaign's five A seeds best.pt
    caught them in 100% and 98.2-100% of 500 games each, final.pt in 100% and 95.8-100%
    (docs/results.md#a-runs); with `anchored`, at these frames, final.pt caught them in 100%
    and 99.8-100% in 3 seeds of 3 (docs/training.md#anchor-results); with `evader_sampled`,
    in 15 minutes (0.60-0.64M frames), in 100% and 98.6-100% in 4 seeds of 4 (at the fixed
    start and at 10 m, docs/training.md#evader-draws-15); with `multistep` in place of
    `anchored`, in 15 minutes (0.45-0.48M frames), at the fixed start in 100% and 96.4-100%
    in 4 seeds of 4 (docs/training.md#multistep-15). Snapshots and panels
    here are every so many batches instead
    of minutes, so the run is the same on a fast machine and a slow one (the pool of past
    snapshots is part of the evader's opponents)."""
    from rcmac.evaluation.loading import load_algorithms
    from rcmac.evaluation.panel import play_panel

    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        cfg = compose("config", overrides=[
            PRESETS, "algo=rcmac_hunt",  # make train's (tests/test_make_train.py checks it)
            "train.max_minutes=null", "train.max_frames=480000", "train.num_threads=1",
            "train.progress=false", "train.panel_every_min=null",
            "train.panel_every_batches=150", "train.snapshot_every_min=null",
            "train.snapshot_every_batches=100", "seed=0", f"run_dir={tmp_path}"])
    Trainer(cfg).train()

    def hunters_vs(checkpoint):
        _, algos, _ = load_algorithms(tmp_path / "checkpoints" / checkpoint)
        panel = play_panel(cfg.env, cfg.scenario, algos, episodes=100, jitters=[0.0],
                           groups=["hunters"])
        return {e: panel[f"hunters_vs_{e}@0"]["capture_rate"] for e in ("straight", "potential")}

    best, final = hunters_vs("best.pt"), hunters_vs("final.pt")
    assert min(best.values()) >= 0.9, (best, final)
    assert final["straight"] >= 0.9, (best, final)
