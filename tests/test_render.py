"""Watching games: the animation (GIF/MP4 through imageio) and the plotly 3-D viewer."""

import json
import os
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from rcmac.envs.rules import Outcome
from rcmac.evaluation.render import (
    animate,
    html_viewer,
    load_trajectories,
    save_trajectories,
)
from rcmac.evaluation.trajectories import GameTrajectory

ROOT = Path(__file__).resolve().parents[1]
BOX = (100.0, 100.0, 50.0)


def _games():
    t = np.linspace(0, 1, 11)[:, None]
    evader = np.hstack([10 + 80 * t, 50 + 0 * t, 25 + 0 * t])
    hunters = np.stack([evader + [0, 30, 0] * (1 - t), evader - [0, 30, 0] * (1 - t)], 1)
    return [GameTrajectory(hunters, evader, Outcome.CAPTURED),
            GameTrajectory(hunters[:6], evader[:6], Outcome.ESCAPED)]


def test_trajectories_round_trip(tmp_path):
    games = _games()
    save_trajectories(tmp_path / "t.npz", games, box=BOX, target=(90, 90, 25))
    back, box, target = load_trajectories(tmp_path / "t.npz")
    assert box == BOX and target == (90.0, 90.0, 25.0)
    assert [g.outcome for g in back] == [Outcome.CAPTURED, Outcome.ESCAPED]
    assert np.allclose(back[1].hunters, games[1].hunters)


@pytest.mark.parametrize("fmt", ["gif", "mp4"])
def test_animation_has_one_frame_per_step(tmp_path, fmt):
    path = animate(_games(), tmp_path / f"g.{fmt}", box=BOX, target=(90, 90, 25), dpi=40)
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 11  # steps 0..10 of the longest game
    assert frames.shape[-1] == 3 and frames.std() > 0  # not a blank picture


def test_animation_caps_its_frames(tmp_path):
    path = animate(_games(), tmp_path / "g.gif", box=BOX, max_frames=4, dpi=40)
    assert iio.imread(path, index=None).shape[0] == 4


def test_html_viewer_is_self_contained_with_a_time_slider(tmp_path):
    path = html_viewer(_games(), tmp_path / "g.html", box=BOX, target=(90, 90, 25))
    text = path.read_text()
    assert "plotly" in text and "<script src=\"https://" not in text  # opens offline
    assert text.count('"name":"10"') >= 1 and '"sliders"' in text
    assert "captured after 10 steps" in text


def test_rcmac_eval_video_writes_and_links_the_media(tiny_run, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "ignore"}
    out = subprocess.run([sys.executable, "-c", "from rcmac.cli import evaluate; evaluate()",
                          f"checkpoint={tiny_run.run_dir}", "episodes=2", "trajectories=1",
                          "video=true", f"out_dir={tmp_path / 'ev'}",
                          f"hydra.run.dir={tmp_path / 'h'}"],
                         capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    s = json.loads((tmp_path / "ev" / "summary.json").read_text())
    assert Path(s["video"]).name == "games.gif" and Path(s["video"]).exists()
    assert Path(s["viewer"]).name == "games.html" and Path(s["viewer"]).exists()


def test_rcmac_eval_refuses_an_unknown_video_format(tiny_run, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "ignore"}
    out = subprocess.run([sys.executable, "-c", "from rcmac.cli import evaluate; evaluate()",
                          f"checkpoint={tiny_run.run_dir}", "video=true", "video_format=avi",
                          f"hydra.run.dir={tmp_path / 'h'}"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines()[-1] == "rcmac-eval: video_format='avi': gif or mp4"
