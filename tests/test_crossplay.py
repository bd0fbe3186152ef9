"""rcmac-crossplay: the capture matrix of hunter sources against evader sources."""

import csv
import json

import numpy as np
import pytest
import torch

from rcmac.cli import run_training
from rcmac.evaluation.crossplay import crossplay, main, matrix_game_value
from tests.test_training import compose_cfg


def test_matrix_game_value_and_mixtures():
    value, x, y = matrix_game_value(np.array([[1.0, 0.0], [0.0, 1.0]]))
    assert value == pytest.approx(0.5) and x == pytest.approx([0.5, 0.5])
    assert y == pytest.approx([0.5, 0.5])
    value, x, _ = matrix_game_value(np.array([[0.2, 0.9], [0.6, 0.7]]))  # saddle point
    assert value == pytest.approx(0.6) and x == pytest.approx([0.0, 1.0])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    a = tmp_path_factory.mktemp("a")
    # scenario A with room for a capture (the intercept hunter catches the straight evader
    # in about 45 steps)
    game = ["scenario=a", "env.game.max_steps=120", "train.episodes=4"]
    run_training(compose_cfg(a, *game, "train.snapshot_every_batches=2"))
    b = tmp_path_factory.mktemp("b")
    run_training(compose_cfg(b, *game, "env.game.observe_velocity=true"))
    return a, b


def test_crossplay_writes_the_matrix_and_its_summaries(runs, tmp_path, capsys):
    a, _ = runs
    snap = sorted((a / "snapshots").glob("hunters_*.pt"))[0]
    out = tmp_path / "cp"
    code = main([str(snap), str(a), "intercept", "--evaders", str(a), "straight",
                 "--games", "6", "--out", str(out)])
    assert code == 0
    assert (out / "crossplay.csv").exists() and (out / "crossplay.png").exists()
    res = crossplay(["intercept"], [str(a / "checkpoints" / "final.pt"), "straight"], games=6)
    assert np.asarray(res["capture_rate"]).shape == (1, 2)
    assert res["capture_rate"][0][1] == 1.0  # intercept always catches the straight evader
    assert 0.0 <= res["game_value"] <= 1.0
    assert "game value" in capsys.readouterr().out
    # the summaries are read off the matrix the CSV holds: rows [snapshot, final, intercept],
    # columns [final, straight]; final-vs-final is the last learned row against the last
    # learned column
    written = json.loads((out / "crossplay.json").read_text())
    m = np.asarray(written["capture_rate"])
    with (out / "crossplay.csv").open() as f:
        rows = list(csv.reader(f))
    assert rows[0][1:] == written["evaders"] and len(rows) == 1 + len(written["hunters"])
    assert np.allclose([[float(v) for v in r[1:]] for r in rows[1:]], m, atol=1e-4)
    assert written["final_vs_final"] == m[1, 0]
    assert np.allclose(written["hunters_mean"], m.mean(1))
    assert np.allclose(written["hunters_worst"], m.min(1))
    assert np.allclose(written["evaders_mean_caught"], m.mean(0))
    assert np.allclose(written["evaders_worst_caught"], m.max(0))
    assert np.isclose(sum(written["hunters_mixture"]), 1.0)


def test_crossplay_refuses_players_of_different_games(runs, capsys):
    a, b = runs
    assert main([str(a), "--evaders", str(b), "--games", "2"]) == 2
    assert "observe_velocity" in capsys.readouterr().err
    assert main(["nobody", "--evaders", "straight"]) == 2


def test_a_checkpoint_from_before_a_new_game_setting_plays_a_newer_one(runs, tmp_path, capsys):
    # a setting added since (here observe_turn_rate) is at its default in the older config
    a, b = runs
    state = torch.load(a / "checkpoints" / "final.pt", weights_only=False)
    del state["config"]["env"]["game"]["observe_turn_rate"]
    older = tmp_path / "older.pt"
    torch.save(state, older)
    assert main([str(older), "--evaders", str(a), "--games", "2",
                 "--out", str(tmp_path / "cp")]) == 0
    # ... and a real difference is still named, whichever side is older
    assert main([str(older), "--evaders", str(b), "--games", "2"]) == 2
    assert "(env.game.observe_velocity)" in capsys.readouterr().err
