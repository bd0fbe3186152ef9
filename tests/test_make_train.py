"""`make train`'s command (the Makefile's `train` target, docs/quickstart.md#train) composes
the presets docs/training.md names, and each preset changes what its page says and nothing
else."""

import math
import shutil
import subprocess
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from rcmac.cli import CONF_DIR
from rcmac.training.trainer import Trainer

PRESETS = "+preset=[make_train,hunt,evader_guided,multistep,evader_sampled]"
ROOT = Path(__file__).resolve().parents[1]


def _make_commands(target):
    """The commands `make TARGET` would run, continuation lines joined (`make -n` runs
    nothing)."""
    out = subprocess.run(["make", "-n", target], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    return out.replace("\\\n", " ").splitlines()


def _compose(tmp_path, presets):
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        return compose("config", overrides=[presets, "algo=rcmac_hunt", f"run_dir={tmp_path}"])


def test_make_train_runs_multistep_and_evader_sampled_for_15_minutes(tmp_path):
    """``multistep`` (docs/training.md#multistep-15): 3-step returns and 12 gradient steps a
    batch for the hunters, 2-step returns for the evader, the hunters' entropy target at
    -9, no anchor on either side; ``evader_sampled`` (docs/training.md#evader-draws-15):
    the evader's pull on its own draws, its entropy target at -12 from a temperature of
    0.001."""
    cfg = _compose(tmp_path, PRESETS)
    plain = _compose(tmp_path, "+preset=[make_train,hunt,evader_guided]")
    h, e = plain.algo.hunters, plain.algo.evader
    assert (h.n_step, e.n_step, h.target_entropy, e.target_entropy) == (1, 1, "auto", "auto")
    assert (e.alpha_init, e.imitate_at, dict(plain.train.group_updates)) == (0.01, "rho_mean", {})
    h.n_step, h.target_entropy, e.n_step = 3, -9.0, 2  # multistep
    plain.train.group_updates = {"hunters": 12}
    e.target_entropy, e.alpha_init, e.imitate_at = -12.0, 0.001, "sample"  # evader_sampled
    assert OmegaConf.to_container(plain) == OmegaConf.to_container(cfg)
    assert dict(cfg.train.anchor) == {}

    trainer = Trainer(cfg)
    assert {g: r.n for g, r in trainer.n_steps.items()} == {"hunters": 3, "evader": 2}
    assert trainer.algos["hunters"].anchor_weight == trainer.algos["evader"].anchor_weight == 0.0
    assert math.exp(float(trainer.algos["evader"].loss.log_alpha.detach())) == pytest.approx(0.001)
    assert math.exp(float(trainer.algos["hunters"].loss.log_alpha.detach())) == pytest.approx(0.01)


@pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")
def test_make_train_and_bench_hunt_run_the_recipe():
    """`make train` runs the recipe for 15 minutes, and `make bench-hunt`'s self-play runs
    the same recipe (the Makefile writes it once, as RECIPE)."""
    recipe = f"'{PRESETS}' algo=rcmac_hunt"
    train = [c for c in _make_commands("train") if "rcmac-train" in c]
    assert len(train) == 1 and train[0].endswith(f"rcmac-train {recipe} train.max_minutes=15")
    selfplay = [c for c in _make_commands("bench-hunt") if "selfplay" in c and "rcmac-train" in c]
    assert len(selfplay) == 1 and f" {recipe} train.max_frames=null" in selfplay[0]
    assert "train.max_minutes=15" in selfplay[0]


def test_make_trains_old_command_is_the_same_but_for_the_anchor(tmp_path):
    """The command `make train` ran before `multistep` (with ``anchored``, the rows of
    docs/training.md#evader-draws-15) differs from today's in the hunters' anchor and the
    steps and updates ``multistep`` sets, nothing else: its rows are a baseline for it."""
    old = OmegaConf.to_container(
        _compose(tmp_path, "+preset=[make_train,hunt,evader_guided,anchored,evader_sampled]"))
    assert old["train"]["anchor"].pop("hunters") == {"weight": 10.0, "margin": 0.05, "hold": True}
    old["algo"]["hunters"]["n_step"], old["algo"]["evader"]["n_step"] = 3, 2
    old["train"]["group_updates"] = {"hunters": 12}
    assert old == OmegaConf.to_container(_compose(tmp_path, PRESETS))
