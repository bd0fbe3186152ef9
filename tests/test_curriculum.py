"""Curricula (docs/training.md#curriculum): game parameters moved from easy values to the
configured game's own during training, and the start-distance option they can move."""

import csv
import math

import pytest
import torch

from rcmac.envs import AUVHuntEnv
from rcmac.training.config import CurriculumConfig, TrainConfig
from rcmac.training.curriculum import curriculum_stage
from tests.test_training import compose_cfg


def test_stage_moves_linearly_and_stops_at_the_game_itself():
    cur = {"capture_contact_radius": CurriculumConfig(start=5.0, until=0.5),
           "evader_v_max": CurriculumConfig(start=1.5, until=1.0)}
    final = {"capture_contact_radius": 1.0, "evader_v_max": 2.5}
    assert curriculum_stage(cur, final, 0.0) == {"capture_contact_radius": 5.0,
                                                 "evader_v_max": 1.5}
    mid = curriculum_stage(cur, final, 0.25)
    assert mid["capture_contact_radius"] == pytest.approx(3.0)
    assert mid["evader_v_max"] == pytest.approx(1.75)
    for used in (0.5, 0.8, 1.0, 1.3):  # reached at until, kept after
        assert curriculum_stage(cur, final, used)["capture_contact_radius"] == 1.0
    assert curriculum_stage(cur, final, 1.0)["evader_v_max"] == 2.5


def test_set_stage_changes_the_rules_and_refuses_what_it_cannot_move():
    env = AUVHuntEnv("B", num_envs=2, seed=0)
    final = env.stage()
    env.set_stage(capture_ring_radius=40.0, capture_centroid_radius=30.0, evader_v_max=1.5)
    assert env.game.capture_ring_radius == 40.0 and env.game.capture_centroid_radius == 30.0
    # the slower evader: full thrust for 10 steps reaches 1.5 m/s, not 2.5
    td = env.reset()
    for _ in range(10):
        td["hunters", "action"] = torch.zeros(2, 4, 3)
        td["evader", "action"] = torch.tensor([1.0, 0.0, 0.0]).expand(2, 1, 3).clone()
        td = env.step(td)["next"]
    assert td["evader", "eta"][..., 4].max().item() == pytest.approx(1.5)
    env.set_stage(**final)
    assert env.stage() == pytest.approx(final)
    with pytest.raises(ValueError, match="unknown key.*max_steps"):
        env.set_stage(max_steps=10)
    with pytest.raises(ValueError, match="capture_centroid_radius"):  # centroid > ring
        env.set_stage(capture_centroid_radius=20.0)


def test_start_scale_brings_every_hunter_nearer_the_evader():
    env = AUVHuntEnv("B", num_envs=1, start_scale=0.25)
    full = AUVHuntEnv("B", num_envs=1)
    e = env.reset()["evader", "eta"][0, 0, :3]
    near = env.reset()["hunters", "eta"][0, :, :3]
    far = full.reset()["hunters", "eta"][0, :, :3]
    torch.testing.assert_close((near - e).norm(dim=-1), 0.25 * (far - e).norm(dim=-1))
    with pytest.raises(ValueError, match="start_scale"):
        AUVHuntEnv("B", num_envs=1, start_scale=0.0)


def test_a_training_run_reaches_the_final_stage_and_logs_its_way_there(tmp_path):
    from rcmac.cli import run_training

    cfg = compose_cfg(tmp_path, "train.max_frames=320", "train.episodes=100000",
                      "+train.curriculum.capture_ring_radius={start:50,until:0.5}",
                      "+train.curriculum.start_scale={start:0.2,until:1.0}")
    run_training(cfg)
    rows = list(csv.DictReader(open(tmp_path / "metrics" / "train.csv")))
    ring = [float(r["stage/capture_ring_radius"]) for r in rows]
    scale = [float(r["stage/start_scale"]) for r in rows]
    assert ring[0] > 10.0 and ring == sorted(ring, reverse=True)  # easy first, then harder
    assert ring[-1] == 10.0  # the configured game's own value
    assert scale == sorted(scale) and scale[-1] == pytest.approx(1.0)


def test_a_curriculum_on_an_unknown_parameter_is_refused_in_one_line():
    with pytest.raises(ValueError, match="train.curriculum.max_steps.*capture_contact_radius"):
        TrainConfig(curriculum={"max_steps": {"start": 10, "until": 0.5}})
    with pytest.raises(ValueError, match="until"):
        TrainConfig(curriculum={"start_scale": {"start": 0.5, "until": 0.0}})
    with pytest.raises(ValueError, match="start"):
        TrainConfig(curriculum={"start_scale": {"start": math.nan}})
