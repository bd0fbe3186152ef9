"""Observation geometry against hand-computed values (paper eq. 22-23, docs/game.md#observations)."""

import math

import pytest
import torch

from rcmac.envs import AUVHuntEnv
from tests.helpers import eta_row, start_from


def rel(dx, dy, dz):
    dp = math.hypot(dx, dy)
    return [dy / dp, dx / dp, dp / 500.0, dz / 200.0]


def test_scenario_a_observations_by_hand():
    env = AUVHuntEnv("A", num_envs=2)
    td = start_from(env, [eta_row(200, 100, 80, psi=0.0, u=1.0, w=0.5, r=0.1)],
                    eta_row(350, 55, 65, psi=math.pi / 2, u=2.0))
    h = td["hunters", "observation"][0, 0]
    expected_h = [200 / 500, 100 / 500, 80 / 200, 0.0, 1.0, 1.0 / 2.7, 0.5, 0.1 / (math.pi / 6)]
    expected_h += rel(150, -45, -15) + [0.0]
    assert h.tolist() == pytest.approx(expected_h, abs=1e-6)

    e = td["evader", "observation"][0, 0]
    expected_e = [350 / 500, 55 / 500, 65 / 200, 1.0, 0.0, 2.0 / 2.5, 0.0, 0.0]
    expected_e += rel(-150, 45, 15)  # to the hunter
    expected_e += rel(100 - 350, 502 - 55, 175 - 65)  # to the target T
    expected_e += [0.0]
    assert e.tolist() == pytest.approx(expected_e, abs=1e-6)

    state = td["state"][0]
    assert state.shape == (17,)
    assert state[:8].tolist() == pytest.approx(expected_h[:8], abs=1e-6)
    assert state[8:16].tolist() == pytest.approx(expected_e[:8], abs=1e-6)
    # the physical values stay available
    assert td["hunters", "eta"][0, 0].tolist() == pytest.approx([200, 100, 80, 0, 1, 0.5, 0.1])


def test_slot_order_of_others_in_scenario_b():
    env = AUVHuntEnv("B", num_envs=1)
    hunters = [eta_row(100, 100, 50), eta_row(110, 100, 50), eta_row(100, 130, 50),
               eta_row(100, 100, 90)]
    td = start_from(env, hunters, eta_row(300, 300, 100))
    obs = td["hunters", "observation"][0]
    assert obs.shape == (4, 8 + 4 * 4 + 1)
    # hunter 1 sees hunter 0, hunter 2, hunter 3, then the evader
    o1 = obs[1, 8:24].view(4, 4)
    assert o1[0].tolist() == pytest.approx(rel(-10, 0, 0), abs=1e-6)
    assert o1[1].tolist() == pytest.approx(rel(-10, 30, 0), abs=1e-6)
    # hunter 3 is straight above hunter 1's x-y neighbour: d_p = 10, d_z = 40
    assert o1[2].tolist() == pytest.approx(rel(-10, 0, 40), abs=1e-6)
    assert o1[3].tolist() == pytest.approx(rel(190, 200, 50), abs=1e-6)
    # the evader sees the four hunters in order, then T
    e = td["evader", "observation"][0, 0, 8:].view(-1)
    assert e[:4].tolist() == pytest.approx(rel(-200, -200, -50), abs=1e-6)
    assert e[16:20].tolist() == pytest.approx(rel(100 - 300, 502 - 300, 75), abs=1e-6)


def test_vertical_neighbour_has_zero_angle():
    env = AUVHuntEnv("A", num_envs=1)
    td = start_from(env, [eta_row(100, 100, 50)], eta_row(100, 100, 80))
    assert td["hunters", "observation"][0, 0, 8:12].tolist() == pytest.approx(
        [0.0, 1.0, 0.0, 30 / 200], abs=1e-6)


def test_time_fraction_counts_steps():
    env = AUVHuntEnv("A", num_envs=3, max_steps=8)
    td = env.reset()
    for k in range(1, 4):
        td = env.rand_step(td)["next"]
        assert torch.allclose(td["hunters", "observation"][..., -1], torch.tensor(k / 8))
        assert torch.allclose(td["evader", "observation"][..., -1], torch.tensor(k / 8))
        assert torch.allclose(td["state"][..., -1], torch.tensor(k / 8))
        assert (td["step_count"] == k).all()


def test_initial_headings_face_evader_and_target():
    env = AUVHuntEnv("C", num_envs=1)
    td = env.reset()
    h = td["hunters", "eta"][0]
    e = td["evader", "eta"][0, 0]
    for i in range(6):
        expected = math.atan2(e[1] - h[i, 1], e[0] - h[i, 0])
        assert h[i, 3].item() == pytest.approx(expected, abs=1e-6)
    assert e[3].item() == pytest.approx(math.atan2(502 - 55, 100 - 350), abs=1e-6)
    assert (td["hunters", "eta"][..., 4:] == 0).all() and (td["evader", "eta"][..., 4:] == 0).all()


def test_body_frame_measures_bearings_and_velocities_from_own_heading():
    """``game.body_frame``: the hunter heading +Y sees an evader 150 m ahead-right at bearing
    -90 deg turned into its own axes; the evader's velocity becomes (forward, left, up)."""
    env = AUVHuntEnv("A", num_envs=1, game={"body_frame": True, "observe_velocity": True})
    td = start_from(env, [eta_row(200, 100, 80, psi=math.pi / 2, u=1.0)],
                    eta_row(350, 100, 65, psi=math.pi, u=2.0))
    h = td["hunters", "observation"][0, 0]
    # world vector (150, 0, -15); in the hunter's axes (forward +Y, left -X): (0, -150, -15)
    assert h[8:12].tolist() == pytest.approx([-1.0, 0.0, 150 / 500, -15 / 200], abs=1e-6)
    # evader velocity (-2, 0, 0) minus own (0, 1, 0) = (-2, -1, 0): forward -1, left +2
    assert h[12:15].tolist() == pytest.approx([-1 / 2.7, 2 / 2.7, 0.0], abs=1e-6)
    # the evader heading -X: T at world (-250, 402) is forward 250, left -402
    e = td["evader", "observation"][0, 0]
    dp = math.hypot(250, 402)
    assert e[15:19].tolist() == pytest.approx([-402 / dp, 250 / dp, dp / 500, 110 / 200],
                                              abs=1e-6)


def test_body_frame_is_blind_to_turning_the_world():
    """Turning every vehicle about the vertical axis leaves the body-frame bearings and
    velocities unchanged (the world-frame ones turn with it)."""
    def play(turn, body):
        env = AUVHuntEnv("B", num_envs=1, game={"body_frame": body, "observe_velocity": True})
        c, s = math.cos(turn), math.sin(turn)

        def row(x, y, z, psi, u):
            x, y = 250 + c * (x - 250) - s * (y - 250), 250 + s * (x - 250) + c * (y - 250)
            return eta_row(x, y, z, psi=psi + turn, u=u)
        hunters = [row(200, 200, 50, 0.3, 1.0), row(220, 260, 60, -1.0, 2.0),
                   row(300, 230, 70, 2.0, 0.5), row(260, 300, 90, 0.0, 1.5)]
        td = start_from(env, hunters, row(250, 250, 100, 1.2, 2.0))
        return td["hunters", "observation"][0, :, 8:-1], td["evader", "observation"][0, 0, 8:-1]

    h0, e0 = play(0.0, True)
    h1, e1 = play(0.7, True)
    # the evader's to-target block is not rotation invariant (T stays put): compare the rest
    assert torch.allclose(h0, h1, atol=1e-5)
    assert torch.allclose(e0[:28], e1[:28], atol=1e-5)
    w0, _ = play(0.0, False)
    w1, _ = play(0.7, False)
    assert not torch.allclose(w0, w1, atol=1e-3)


def test_near_field_vector_gives_metres_near_and_the_direction_far():
    env = AUVHuntEnv("A", num_envs=1, game={"near_field_radius": 10.0, "near_field_vector": True})
    near = start_from(env, [eta_row(200, 100, 80)], eta_row(203, 100, 76))
    h = near["hunters", "observation"][0, 0]
    assert h.shape == (8 + 8 + 1,)
    assert h[12].item() == pytest.approx(5 / 10)  # min(d, R) / R
    assert h[13:16].tolist() == pytest.approx([0.3, 0.0, -0.4], abs=1e-6)  # d_vec / R
    far = start_from(env, [eta_row(200, 100, 80)], eta_row(230, 100, 40))
    assert far["hunters", "observation"][0, 0, 13:16].tolist() == pytest.approx(
        [0.6, 0.0, -0.8], abs=1e-6)  # the unit direction
    # in the body frame the same vector in the hunter's axes (heading +Y: forward 0, left -3)
    body = AUVHuntEnv("A", num_envs=1, game={"near_field_radius": 10.0,
                                             "near_field_vector": True, "body_frame": True})
    td = start_from(body, [eta_row(200, 100, 80, psi=math.pi / 2)], eta_row(203, 100, 76))
    assert td["hunters", "observation"][0, 0, 13:16].tolist() == pytest.approx(
        [0.0, -0.3, -0.4], abs=1e-6)
    with pytest.raises(ValueError, match="near_field_vector"):
        AUVHuntEnv("A", num_envs=1, game={"near_field_vector": True})


def test_state_relative_holds_each_hunters_view_of_the_evader():
    """``game.state_relative``: the global state ends with every hunter's block of the evader
    from its own observation (here 11: bearing and distance 4, velocity 3, near field 4), so a
    critic sees a 1 m contact and a 3 m miss apart as the actor does."""
    game = {"observe_velocity": True, "body_frame": True, "near_field_radius": 5.0,
            "near_field_vector": True}
    env = AUVHuntEnv("B", num_envs=2, game={**game, "state_relative": True})
    plain = AUVHuntEnv("B", num_envs=2, game=game)
    hunters = [eta_row(200, 200, 50, psi=0.3, u=1.0), eta_row(220, 260, 60, psi=-1.0, u=2.0),
               eta_row(300, 230, 70, psi=2.0, u=0.5), eta_row(252, 249, 101, psi=0.0, u=1.5)]
    td = start_from(env, hunters, eta_row(250, 250, 100, psi=1.2, u=2.0))
    td_plain = start_from(plain, hunters, eta_row(250, 250, 100, psi=1.2, u=2.0))
    per, nh = 11, 4
    state, base = td["state"][0], td_plain["state"][0]
    assert env.observation_spec["state"].shape[-1] == state.shape[-1] == base.shape[-1] + per * nh
    assert torch.equal(state[:base.shape[-1]], base)  # the paper's state first, unchanged
    obs = td["hunters", "observation"][0]  # own 8, then the others (the evader last), time
    evader_block = obs[:, 8 + per * (nh - 1):8 + per * nh]
    assert torch.equal(state[base.shape[-1]:].view(nh, per), evader_block)
    # the hunter 2.4 m away: its near-field distance reads 2.4 / 5, not 2.4 / 500
    assert evader_block[3, 7].item() == pytest.approx(math.sqrt(4 + 1 + 1) / 5, abs=1e-5)


def test_observe_turn_rate_adds_each_others_last_heading_change():
    """``game.observe_turn_rate``: after each other agent's velocity, its turn rate
    ``r / (dpsi_max / dt)``; a hunter then sees the evader turning at full rate as 1, where
    its velocity alone is the same for a straight and a turning evader."""
    game = {"observe_velocity": True, "body_frame": True, "near_field_radius": 5.0,
            "near_field_vector": True}
    env = AUVHuntEnv("B", num_envs=1, game={**game, "observe_turn_rate": True})
    plain = AUVHuntEnv("B", num_envs=1, game=game)
    r_max = math.pi / 6  # dpsi_max / dt
    hunters = [eta_row(200, 200, 50, psi=0.3, u=1.0), eta_row(220, 260, 60, psi=-1.0, u=2.0),
               eta_row(300, 230, 70, psi=2.0, u=0.5), eta_row(252, 249, 101, psi=0.0, u=1.5)]
    for i, r in enumerate((0.5, -1.0, 0.0, 0.25)):
        hunters[i][6] = r * r_max
    evader = eta_row(250, 250, 100, psi=1.2, u=2.0)
    evader[6] = -r_max  # turning right at full rate
    td, td_plain = start_from(env, hunters, evader), start_from(plain, hunters, evader)
    per, nh = 12, 4
    assert env.observation_spec["hunters", "observation"].shape[-1] == 8 + per * nh + 1
    assert env.observation_spec["evader", "observation"].shape[-1] == 8 + per * nh + 4 + 1
    obs, base = td["hunters", "observation"][0], td_plain["hunters", "observation"][0]
    blocks = obs[:, 8:8 + per * nh].reshape(nh, nh, per)  # [hunter, its k-th other, feature]
    plain_blocks = base[:, 8:8 + 11 * nh].reshape(nh, nh, 11)
    # the turn rate sits after the 4 bearing-distance and 3 velocity features; the rest as before
    assert torch.equal(torch.cat((blocks[..., :7], blocks[..., 8:]), -1), plain_blocks)
    assert blocks[:, -1, 7].tolist() == pytest.approx([-1.0] * nh)  # the evader, for every hunter
    assert blocks[0, :3, 7].tolist() == pytest.approx([-1.0, 0.0, 0.25])  # hunter 0's mates
    e = td["evader", "observation"][0, 0, 8:8 + per * nh].reshape(nh, per)
    assert e[:, 7].tolist() == pytest.approx([0.5, -1.0, 0.0, 0.25])  # the hunters, in order
    # the critics' state_relative block carries the same 12 features of the evader
    rel_env = AUVHuntEnv("B", num_envs=1, game={**game, "observe_turn_rate": True,
                                                "state_relative": True})
    state = start_from(rel_env, hunters, evader)["state"][0]
    assert state.shape[-1] == rel_env.observation_spec["state"].shape[-1] == 8 * 5 + 1 + per * nh
    assert torch.equal(state[8 * 5 + 1:].view(nh, per), blocks[:, -1])
