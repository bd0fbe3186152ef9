"""Policy export (docs/deploy.md): raw vehicle states -> the group's actions, one file.

The exported model is checked against the PyTorch policy acting on the env's own
observations, on 1,000 random game states per model (ONNX Runtime for ONNX)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from rcmac.algorithms import build_algorithms
from rcmac.envs import AUVHuntEnv
from rcmac.export import VehiclePolicy, export_policy, load_exported, random_states

ROOT = Path(__file__).resolve().parents[1]
STATES = 1000
#: float32 rounding of the same graph run by another engine; the measured worst case over
#: the cases below is about 1e-7 (ONNX Runtime), torch.export gives 0
TOL = 1e-5


def _algos(name, env):
    net = {"num_cells": [32, 32]}
    return build_algorithms({g: {"name": name, **net} for g in ("hunters", "evader")}, env,
                            "cpu", warm_start=False)


def _reference(env, policy, group, eta, steps):
    """The PyTorch policy acting on the observations the env itself makes of the states."""
    n = env.n_hunters
    big = AUVHuntEnv(env.scenario, num_envs=eta.shape[0], game=env.game)
    td = big.reset(TensorDict({("hunters", "eta"): eta[:, :n], ("evader", "eta"): eta[:, n:]},
                              batch_size=[eta.shape[0]]), set_state=True)
    state = big.game_state()
    state["steps"] = steps.clone()
    big.load_game_state(state)
    obs_h, obs_e, _ = big._observer(big._eta, big._steps)  # the env's builder, its own state
    obs = (obs_h if group == "hunters" else obs_e).permute(2, 1, 0)
    if bool((steps == 0).all()):
        assert torch.equal(obs, td[group, "observation"])
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        out = policy(TensorDict({(group, "observation"): obs}, batch_size=[eta.shape[0]]))
    return out[group, "action"]


@pytest.mark.parametrize("algo,group,fmt", [
    ("rcmac", "hunters", "onnx"), ("rcmac", "evader", "pt2"),
    ("maddpg", "hunters", "pt2"), ("masac", "evader", "onnx"),
])
def test_exported_policy_matches_the_pytorch_policy(algo, group, fmt, tmp_path):
    env = AUVHuntEnv("B", num_envs=1)
    algos = _algos(algo, env)
    model = VehiclePolicy(algos[group].policy, env, group).eval()
    eta, steps = random_states(env, 8, generator=torch.Generator().manual_seed(0))
    path = tmp_path / f"{group}.{fmt}"
    batch = torch.export.Dim("batch", min=1)
    dyn = {"eta": {0: batch}, "steps": {0: batch}}
    if fmt == "pt2":
        torch.export.save(torch.export.export(model, (eta, steps), dynamic_shapes=dyn,
                                              strict=False), str(path))
    else:
        torch.onnx.export(model, (eta, steps), str(path), dynamo=True, dynamic_shapes=dyn,
                          input_names=["eta", "steps"], output_names=["action"])
    run = load_exported(path)
    gen = torch.Generator().manual_seed(1)
    eta, steps = random_states(env, STATES, generator=gen)
    zero = torch.zeros_like(steps)
    err = 0.0
    for s in (zero, steps):  # at the start (checked against the env's reset too) and later
        with torch.no_grad():
            got = torch.as_tensor(run(eta, s))
        ref = _reference(env, algos[group].policy, group, eta, s)
        assert got.shape == (STATES, env.group_sizes[group], 3)
        err = max(err, float((got - ref).abs().max()))
    print(f"{algo} {group} {fmt}: max abs error {err:.3g} over {2 * STATES} states")
    assert err <= TOL


def test_random_states_are_valid_game_states():
    env = AUVHuntEnv("A", num_envs=STATES)
    eta, steps = random_states(env, STATES)
    n = env.n_hunters
    env.reset(TensorDict({("hunters", "eta"): eta[:, :n], ("evader", "eta"): eta[:, n:]},
                         batch_size=[STATES]), set_state=True)  # validates every state
    assert int(steps.min()) >= 0 and int(steps.max()) < env.game.max_steps


def test_export_of_a_checkpoint_writes_the_model_and_its_layout(tiny_run, tmp_path):
    res = export_policy(tiny_run.run_dir, "hunters", "pt2", tmp_path / "h.pt2",
                        check_states=STATES)
    assert res.max_abs_error <= TOL and res.states_checked == STATES
    meta = json.loads(res.metadata_path.read_text())
    n = AUVHuntEnv("B").n_hunters
    assert meta["inputs"]["eta"]["shape"] == ["B", n + 1, 7]  # the hunters, then the evader
    assert meta["outputs"]["action"]["shape"] == ["B", n, 3]
    assert meta["check"]["max_abs_error"] == res.max_abs_error
    # the model alone, with torch and nothing of rcmac, maps raw states to actions
    code = ("import torch, sys; sys.modules['rcmac'] = None; "
            f"m = torch.export.load('{res.path}').module(); "
            f"print(tuple(m(torch.zeros(2, {n + 1}, 7) + 1.0, torch.zeros(2, dtype=torch.long)).shape))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.stdout.strip() == f"(2, {n}, 3)", out.stderr[-2000:]


@pytest.mark.parametrize("args,message", [
    (["group=sharks"], "group='sharks': one of hunters, evader"),
    (["format=tflite"], "format='tflite': one of onnx, pt2"),
])
def test_rcmac_export_refuses_a_bad_request_with_status_2(tiny_run, tmp_path, args, message):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "ignore"}
    out = subprocess.run([sys.executable, "-c", "from rcmac.export import main; main()",
                          f"checkpoint={tiny_run.run_dir}", *args,
                          f"hydra.run.dir={tmp_path}"], capture_output=True, text=True,
                         env=env, timeout=300)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines()[-1] == f"rcmac-export: {message}"
