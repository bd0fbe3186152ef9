"""The Python API (docs/python.md): rcmac.train / load / make_env / evaluate, the example
script, and no matplotlib backend switch on import."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

import rcmac
from rcmac.envs import AUVHuntEnv
from rcmac.training.config import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def test_train_returns_the_run_folder_and_the_test_summary(tiny_run):
    assert (tiny_run.run_dir / "checkpoints" / "final.pt").exists()
    assert tiny_run.checkpoint.exists()
    on_disk = json.loads((tiny_run.run_dir / "eval" / "summary.json").read_text())
    assert tiny_run.summary["capture_rate"] == on_disk["capture_rate"]
    assert tiny_run.summary["episodes"] == 6
    assert tiny_run.config.scenario.name == "B"


def test_train_refuses_a_bad_value_with_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="train.batch_size"):
        rcmac.train(["train.batch_size=0"], run_dir=tmp_path / "bad")


def test_load_gives_both_policies_that_act_in_the_runs_game(tiny_run):
    model = rcmac.load(tiny_run.run_dir)
    assert set(model.policies) == {"hunters", "evader"}
    assert model.config.scenario.name == "B"
    env = model.make_env(num_envs=3, seed=1)
    td = env.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        a = model.policy(td.clone())
        b = model.policy(td.clone())
    for g in ("hunters", "evader"):
        assert a[g, "action"].shape == (3, env.group_sizes[g], 3)
        assert torch.equal(a[g, "action"], b[g, "action"])  # deterministic
        assert a[g, "action"].abs().max() <= 1


def test_make_env_composes_the_same_config_as_the_command_line():
    env = rcmac.make_env("c", num_envs=5, overrides=["env.game.max_steps=77",
                                                     "scenario.n_hunters=6"])
    assert isinstance(env, AUVHuntEnv)
    assert env.num_envs == 5 and env.n_hunters == 6 and env.game.max_steps == 77
    assert env.scenario.name == "C"


def test_evaluate_a_checkpoint_against_a_scripted_evader(tiny_run, tmp_path):
    s = rcmac.evaluate(tiny_run.run_dir, episodes=4, evader="potential", out_dir=tmp_path)
    assert s["episodes"] == 4 and s["players"]["evader"] == "potential"
    assert (tmp_path / "summary.json").exists()


def test_importing_rcmac_keeps_the_users_matplotlib_backend(tmp_path):
    (tmp_path / "none.csv").write_text("index,outcome,steps,hunters_reward,evader_reward\n")
    code = ("import matplotlib; import rcmac.evaluation.evaluate, rcmac.report, rcmac.api; "
            "from rcmac.evaluation.curves import plot_training_curves; "
            f"plot_training_curves('{tmp_path}/none.csv', '{tmp_path}/c.png'); "
            "print(matplotlib.get_backend())")
    env = {**os.environ, "MPLBACKEND": "svg", "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "svg"
    assert (tmp_path / "c.png").exists()


def test_import_rcmac_is_light():
    out = subprocess.run([sys.executable, "-c", "import sys, rcmac; "
                          "print('torch' in sys.modules, callable(rcmac.train))"],
                         capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.stdout.split() == ["False", "True"], out.stderr[-2000:]


def test_the_example_script_runs(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RCMAC_EXAMPLE_OUT": str(tmp_path),
           "RCMAC_EXAMPLE_TINY": "1", "OMP_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "python_api.py")],
                         capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "max abs error vs PyTorch" in out.stdout
    assert (tmp_path / "run" / "checkpoints" / "final.pt").exists()
    assert (tmp_path / "hunters.pt2").exists()
    assert (tmp_path / "eval_potential" / "summary.json").exists()
