"""What each command says about itself (--help), one truth about the timeout, and presets
that compose with a scripted or frozen group."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch

import rcmac
from rcmac.envs import AUVHuntEnv
from rcmac.training.config import validate_config

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
ENTRY = {"rcmac-train": "from rcmac.cli import train; train()",
         "rcmac-eval": "from rcmac.cli import evaluate; evaluate()",
         "rcmac-export": "from rcmac.export import main; main()"}


def _help(command: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "ignore"}
    out = subprocess.run([sys.executable, "-c", ENTRY[command], "--help"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


@pytest.mark.parametrize("command", sorted(ENTRY))
def test_help_names_the_command(command):
    text = _help(command)
    assert text.startswith(f"{command}: ")
    assert f"Usage: {command} " in text
    assert "cli is powered by Hydra" not in text and "== Config ==" in text


def test_train_help_describes_every_config_group():
    text = _help("rcmac-train")
    groups = sorted(p.name for p in CONF.iterdir() if p.is_dir() and p.name != "hydra")
    for g in groups:
        assert re.search(rf"^  {g} +\S.+$", text, re.M), f"group {g!r} has no description"
        options = sorted(p.stem for p in (CONF / g).glob("*.yaml"))
        assert re.search(rf"^{g}: .*{'.*'.join(options)}", text, re.M), g


def test_eval_help_lists_its_keys_not_the_training_groups():
    text = _help("rcmac-eval")
    for key in ("checkpoint", "episodes", "hunters", "evader", "start_jitter", "video"):
        assert re.search(rf"^  {key} +\S", text, re.M), key
    assert not re.search(r"^(scenario|algo|agent|preset): ", text, re.M)


def test_the_timeout_is_terminal_in_the_env():
    env = AUVHuntEnv("A", num_envs=2, game={"max_steps": 3})
    td = env.reset()
    for _ in range(3):  # standing still far apart: nothing ends the game but the clock
        td["hunters", "action"] = torch.zeros(2, env.n_hunters, 3)
        td["evader", "action"] = torch.zeros(2, 1, 3)
        td = env.step(td)
        nxt = td["next"]
        td = env.step_mdp(td)
    assert (nxt["outcome"] == 4).all()  # Outcome.TIMEOUT
    assert nxt["terminated"].all() and nxt["done"].all() and not nxt["truncated"].any()
    assert nxt["hunters", "terminated"].all() and nxt["evader", "terminated"].all()


def test_no_text_says_a_timeout_is_not_terminal():
    """Code, comments and docs agree with the env: the timeout is terminal."""
    claim = re.compile(r"timeout[^.;]{0,40}\bnot\s+terminal|not\s+terminal[^.;]{0,40}timeout",
                       re.I | re.S)
    found = []
    for path in [*ROOT.glob("rcmac/**/*.py"), *ROOT.glob("docs/*.md"), ROOT / "README.md"]:
        for m in claim.finditer(path.read_text()):
            found.append(f"{path.relative_to(ROOT)}: {m.group(0)!r}")
    assert not found, "\n".join(found)


@pytest.mark.parametrize("preset", ["make_train", "paper", "reproduce"])
@pytest.mark.parametrize("group", ["hunters", "evader"])
def test_presets_compose_with_a_scripted_group(preset, group):
    cfg = rcmac.compose([f"+preset={preset}", f"agent@algo.{group}=scripted"])
    validate_config(cfg)
    assert cfg.algo[group].name == "scripted"


def test_presets_compose_with_a_frozen_group():
    cfg = rcmac.compose(["+preset=make_train", "algo.evader.frozen=true"])
    validate_config(cfg)
    assert cfg.algo.evader.frozen and cfg.algo.evader.num_cells == [128, 128]


def test_a_scripted_group_still_refuses_keys_of_no_algorithm():
    from rcmac.training.config import ConfigError

    cfg = rcmac.compose(["agent@algo.evader=scripted", "+algo.evader.num_cels=[8]"])
    with pytest.raises(ConfigError, match="num_cels"):
        validate_config(cfg)
