"""The kinematic AUV model (paper eq. 20-22, docs/game.md#vehicles) and the geometry helpers."""

import math

import torch

from rcmac.envs.physics import (
    PSI,
    U,
    W,
    X,
    Y,
    Z,
    closest_approach,
    kinematics_step,
    relative_coordinates,
    wrap_angle,
)

LIMITS = dict(w_max=1.0, action_scale=(0.5, 0.3, math.pi / 6), dt=1.0, box=(500.0, 500.0, 200.0))


def step(eta, action, v_max=2.5, **kw):
    eta = torch.tensor(eta, dtype=torch.float64).view(7, 1)
    action = torch.tensor(action, dtype=torch.float64).view(3, 1)
    return kinematics_step(eta, action, v_max=v_max, **{**LIMITS, **kw})[:, 0]


def test_straight_run_accelerates_then_moves_along_heading():
    eta = [100.0, 100.0, 50.0, 0.0, 0.0, 0.0, 0.0]
    out = step(eta, [1.0, 0.0, 0.0])
    assert math.isclose(out[U], 0.5)  # u += du_max
    assert math.isclose(out[X], 100.5) and math.isclose(out[Y], 100.0)  # uses the new u
    assert math.isclose(out[Z], 50.0)


def test_turn_changes_heading_and_sets_r():
    eta = [100.0, 100.0, 50.0, 0.0, 2.0, 0.0, 0.0]
    out = step(eta, [0.0, 0.0, 1.0])
    assert math.isclose(out[PSI], math.pi / 6, rel_tol=1e-9)
    assert math.isclose(out[6], math.pi / 6)  # r = dpsi / dt
    assert math.isclose(out[X], 100 + 2 * math.cos(math.pi / 6), rel_tol=1e-9)
    assert math.isclose(out[Y], 100 + 2 * math.sin(math.pi / 6), rel_tol=1e-9)


def test_forward_speed_clamped_to_zero_and_v_max():
    fast = step([100, 100, 50, 0, 2.4, 0, 0], [1, 0, 0], v_max=2.5)
    assert math.isclose(fast[U], 2.5)
    slow = step([100, 100, 50, 0, 0.2, 0, 0], [-1, 0, 0])
    assert slow[U] == 0.0  # no reversing


def test_depth_rate_clamped_to_w_max():
    out = step([100, 100, 50, 0, 0, 0.9, 0], [0, 1, 0], v_max=2.5)
    assert math.isclose(out[W], 1.0)
    assert math.isclose(out[Z], 51.0)
    down = step([100, 100, 50, 0, 0, -0.9, 0], [0, -1, 0], v_max=2.5)
    assert math.isclose(down[W], -1.0)


def test_total_speed_scaled_onto_v_max_sphere():
    out = step([100, 100, 50, 0, 2.5, 0.9, 0], [1, 1, 0], v_max=2.5)
    speed = math.hypot(out[U], out[W])
    assert math.isclose(speed, 2.5, rel_tol=1e-9)
    # the direction of (u, w) is kept: w/u as after the per-axis clamps (3.0 -> 2.5 first)
    assert math.isclose(out[W] / out[U], 1.0 / 2.5, rel_tol=1e-9)


def test_heading_wraps_to_half_open_interval():
    out = step([100, 100, 50, math.pi - 0.1, 0, 0, 0], [0, 0, 1])
    assert -math.pi < out[PSI] <= math.pi
    assert math.isclose(out[PSI], math.pi - 0.1 + math.pi / 6 - 2 * math.pi, rel_tol=1e-9)
    assert wrap_angle(torch.tensor(math.pi)).item() == torch.tensor(math.pi).item()
    assert math.isclose(wrap_angle(torch.tensor(-math.pi)).item(), math.pi, rel_tol=1e-6)
    assert math.isclose(wrap_angle(torch.tensor(3 * math.pi / 2)).item(), -math.pi / 2,
                        rel_tol=1e-6)


def test_actions_outside_unit_box_are_clipped():
    a = step([100, 100, 50, 0, 0, 0, 0], [5.0, -7.0, 3.0])
    b = step([100, 100, 50, 0, 0, 0, 0], [1.0, -1.0, 1.0])
    assert torch.equal(a, b)


def test_walls_are_hard():
    out = step([499.5, 100, 199.8, 0, 2.5, 0.9, 0], [0, 0, 0])
    assert out[X] == 500.0 and out[Z] == 200.0
    assert math.isclose(out[U], 2.5 * 2.5 / math.hypot(2.5, 0.9), rel_tol=1e-6)  # speed kept


def test_closest_approach_catches_a_pass_through():
    # two vehicles swap places: 1.5 m apart at both ends, they meet mid-step
    a0 = torch.tensor([[0.0], [0.0], [0.0]])
    a1 = torch.tensor([[2.7], [0.0], [0.0]])
    b0 = torch.tensor([[1.5], [0.3], [0.0]])
    b1 = torch.tensor([[-1.2], [0.3], [0.0]])
    assert closest_approach(a0, a1, b0, b1).item() == torch.tensor(0.3).item()
    # end points alone would say 1.5 m / 3.9 m apart
    assert (a1 - b1).norm() > 1.0 and (a0 - b0).norm() > 1.0


def test_closest_approach_of_static_points_is_their_distance():
    p = torch.tensor([[1.0], [2.0], [2.0]])
    q = torch.zeros(3, 1)
    assert math.isclose(closest_approach(p, p, q, q).item(), 3.0, rel_tol=1e-6)


def test_relative_coordinates_match_hand_values():
    c = relative_coordinates(torch.tensor([10.0, 20.0, 30.0]), torch.tensor([13.0, 24.0, 25.0]))
    assert math.isclose(c[0].item(), math.atan2(4, 3), rel_tol=1e-6)
    assert math.isclose(c[1].item(), 5.0, rel_tol=1e-6)
    assert math.isclose(c[2].item(), -5.0, rel_tol=1e-6)
