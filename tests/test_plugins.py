"""Algorithms added without touching the package: entry-point plugins and Hydra ``_target_``.

The example plugin (``examples/iddpg_plugin``) is made discoverable the way ``pip install``
would, by a ``*.dist-info`` folder with its ``entry_points.txt`` on the path.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rcmac.algorithms import Algorithm, algorithm_class, load_plugins, register_algorithm

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "iddpg_plugin"
TINY = ["scenario=b", "env.num_envs=4", "env.game.max_steps=30", "train.episodes=6",
        "train.steps_per_batch=4", "train.updates_per_batch=2", "train.batch_size=16",
        "train.warmup_frames=16", "train.progress=false", "eval.episodes=6",
        "eval.trajectories=1"]


def dist_info(where: Path, name: str, entry_points: str) -> Path:
    d = where / f"{name}-0.1.0.dist-info"
    d.mkdir(parents=True)
    (d / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1.0\n")
    (d / "entry_points.txt").write_text(f"[rcmac.algorithms]\n{entry_points}\n")
    return where


def rcmac_train(tmp_path, *overrides, pythonpath):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(map(str, pythonpath)),
           "PYTHONWARNINGS": "ignore"}
    run = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-c", "from rcmac.cli import train; train()", *TINY, *overrides,
         f"hydra.run.dir={run}"], capture_output=True, text=True, env=env, timeout=600,
        cwd=ROOT)
    return proc, run


def test_entry_point_plugin_trains_through_rcmac_train(tmp_path):
    site = dist_info(tmp_path / "site", "rcmac_iddpg", "iddpg = rcmac_iddpg:IDDPG")
    proc, run = rcmac_train(tmp_path, "algo=iddpg", "algo.hunters.num_cells=[32,32]",
                            pythonpath=[PLUGIN, site])
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((run / "eval" / "summary.json").read_text())
    assert summary["players"] == {"hunters": "iddpg", "evader": "iddpg"}
    train = json.loads((run / "metrics" / "train_summary.json").read_text())
    assert train["updates"] > 0
    header = (run / "metrics" / "train.csv").read_text().splitlines()[0]
    assert "hunters/loss_qvalue" in header and "evader/loss_actor" in header


def test_target_class_without_installing(tmp_path):
    proc, run = rcmac_train(
        tmp_path, f"hydra.searchpath=[file://{PLUGIN / 'conf'}]", "algo=iddpg_target",
        "algo.evader.lr=0.001", "+algo.evader.exploration_sigma=0.2", pythonpath=[PLUGIN])
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((run / "eval" / "summary.json").read_text())
    assert summary["players"] == {"hunters": "iddpg", "evader": "iddpg"}
    saved = (run / "config.yaml").read_text()
    assert "exploration_sigma: 0.2" in saved and "lr: 0.001" in saved


def test_a_broken_plugin_is_named_and_does_not_stop_the_others(tmp_path, monkeypatch):
    site = dist_info(tmp_path / "site", "rcmac_broken",
                     "brokenalgo = rcmac_no_such_module:Algo")
    monkeypatch.syspath_prepend(str(site))
    load_plugins()
    with pytest.raises(ValueError, match="brokenalgo.*failed to load.*rcmac_no_such_module"):
        algorithm_class("brokenalgo")
    assert algorithm_class("rcmac").name == "rcmac"  # the built-ins are still there


def test_plugin_names_cannot_replace_a_builtin():
    class Impostor(Algorithm):
        name = "rcmac"

    with pytest.raises(ValueError, match="'rcmac' .* is taken"):
        register_algorithm(Impostor)
    assert algorithm_class("rcmac").__module__ == "rcmac.algorithms.rcmac"


def test_target_that_is_not_an_algorithm_is_refused():
    from rcmac.algorithms import parse_algo_config

    with pytest.raises(ValueError, match="not an rcmac Algorithm"):
        parse_algo_config({"_target_": "collections.OrderedDict"}, "hunters")
    with pytest.raises(ValueError, match="cannot be imported"):
        parse_algo_config({"_target_": "no_such_pkg.Algo"}, "evader")
