"""A group's trained policy as one self-contained model for a vehicle (docs/deploy.md).

``rcmac-export checkpoint=RUN group=hunters format=onnx out=hunters.onnx`` writes a model
that maps the vehicles' raw states to the group's actions, deterministically:

* input ``eta``  ``[B, n_hunters + 1, 7]`` float32: every vehicle's ``x, y, z`` (m),
  ``psi`` (rad), ``u, w`` (m/s), ``r`` (rad/s), hunters in index order, then the evader;
* input ``steps`` ``[B]`` int64: steps already taken in the episode (the time feature);
* output ``action`` ``[B, n_agents, 3]`` float32 in ``[-1, 1]``: ``(du, dw, dpsi)`` per agent
  of the group, in units of ``du_max, dw_max, dpsi_max`` per step (in the sidecar JSON).

The observation builder (scaling by the box, the speed limits and the episode length,
the relative bearings) is inside the model, so the vehicle needs nothing from rcmac.
``format=pt2`` writes a ``torch.export`` program (``torch.export.load(path).module()``);
``format=onnx`` an ONNX model (ONNX Runtime, needs ``pip install 'rcmac[export]'``). Each
export is checked against the PyTorch policy on ``check_states`` random game states, and
the largest difference is printed and kept in ``<out>.json``.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from rcmac.envs.groups import EVADER, GROUPS, HUNTERS

FORMATS = ("onnx", "pt2")


class ExportError(ValueError):
    """An export request is wrong (group, format, missing package): the message says what."""


class VehiclePolicy(nn.Module):
    """``(eta [B, n, 7], steps [B]) -> action [B, n_group, 3]``: a group's deterministic
    policy with the env's observation builder in front of it (plain tensors in and out)."""

    def __init__(self, policy: nn.Module, env, group: str):
        super().__init__()
        if group not in GROUPS:
            raise ExportError(f"group={group!r}: one of {', '.join(GROUPS)}")
        self.policy = policy
        self.group = group
        self.observer = env._observer  # the env's own builder: the same scales and order
        self.n_vehicles = env.n_hunters + 1

    def observation(self, eta: torch.Tensor, steps: torch.Tensor) -> torch.Tensor:
        """The group's observation ``[B, n_group, D]``, as the env computes it."""
        obs_h, obs_e, _ = self.observer(eta.permute(2, 1, 0), steps)
        return (obs_h if self.group == HUNTERS else obs_e).permute(2, 1, 0)

    def forward(self, eta: torch.Tensor, steps: torch.Tensor) -> torch.Tensor:
        from tensordict import TensorDict
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        obs = self.observation(eta, steps)
        # no batch size: it would turn the symbolic batch dimension into a constant
        td = TensorDict({(self.group, "observation"): obs}, batch_size=[])
        # a residual policy's scripted base (docs/training.md#residual) reads the vehicles
        n_h = self.n_vehicles - 1
        td.set(("hunters", "eta"), eta[:, :n_h])
        td.set(("evader", "eta"), eta[:, n_h:])
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            td = self.policy(td)
        return td.get((self.group, "action"))


def random_states(env, n: int, *, generator: torch.Generator | None = None,
                  ) -> tuple[torch.Tensor, torch.Tensor]:
    """``n`` random valid game states of ``env``'s game: ``(eta [n, vehicles, 7], steps [n])``,
    positions anywhere in the box, any heading, speeds within every vehicle's limits."""
    g = env.game
    nv = env.n_hunters + 1
    u01 = lambda *s: torch.rand(*s, generator=generator)  # noqa: E731
    box = torch.tensor(g.box, dtype=torch.float32)
    v_max = torch.tensor([env.scenario.hunter_v_max] * env.n_hunters + [env.scenario.evader_v_max])
    pos = u01(n, nv, 3) * box
    psi = (u01(n, nv) * 2 - 1) * math.pi
    w = (u01(n, nv) * 2 - 1) * torch.minimum(torch.tensor(float(g.w_max)), v_max)
    u = u01(n, nv) * torch.sqrt(torch.clamp_min(v_max ** 2 - w ** 2, 0.0))
    r = (u01(n, nv) * 2 - 1) * (g.dpsi_max / g.dt)
    eta = torch.cat((pos, psi[..., None], u[..., None], w[..., None], r[..., None]), -1)
    steps = torch.randint(0, int(g.max_steps), (n,), generator=generator)
    return eta, steps


@dataclass
class ExportResult:
    path: Path
    metadata_path: Path
    max_abs_error: float
    states_checked: int


def _metadata(model: VehiclePolicy, env, cfg, checkpoint: Path, fmt: str) -> dict[str, Any]:
    g = env.game
    return {
        "format": fmt, "group": model.group, "checkpoint": str(checkpoint),
        "algorithm": cfg.algo[model.group].name, "scenario": env.scenario.name,
        "inputs": {"eta": {"shape": ["B", model.n_vehicles, 7], "dtype": "float32",
                           "components": ["x", "y", "z", "psi", "u", "w", "r"],
                           "order": f"{env.n_hunters} hunters, then the evader"},
                   "steps": {"shape": ["B"], "dtype": "int64",
                             "meaning": "steps already taken in the episode"}},
        "outputs": {"action": {"shape": ["B", env.group_sizes[model.group], 3],
                               "dtype": "float32", "range": [-1.0, 1.0],
                               "components": ["du", "dw", "dpsi"]}},
        "action_scale": {"du_max": g.du_max, "dw_max": g.dw_max, "dpsi_max": g.dpsi_max},
        "dt": g.dt, "max_steps": g.max_steps, "box": list(g.box), "target": list(g.target),
        "v_max": {HUNTERS: env.scenario.hunter_v_max, EVADER: env.scenario.evader_v_max},
        "w_max": g.w_max,
    }


def load_exported(path: str | Path):
    """A callable ``(eta, steps) -> action`` (torch tensors) for an exported file: the
    ``torch.export`` module for ``.pt2``, an ONNX Runtime session for ``.onnx``."""
    path = Path(path)
    if path.suffix == ".onnx":
        import onnxruntime as ort

        sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])

        def run(eta: torch.Tensor, steps: torch.Tensor) -> torch.Tensor:
            out = sess.run(["action"], {"eta": eta.numpy().astype("float32"),
                                        "steps": steps.numpy().astype("int64")})[0]
            return torch.from_numpy(out)
        return run
    return torch.export.load(str(path)).module()


def export_policy(checkpoint: str | Path, group: str = HUNTERS, format: str = "onnx",
                  out: str | Path | None = None, *, check_states: int = 1000,
                  seed: int = 0) -> ExportResult:
    """Export ``group``'s policy of a checkpoint (file or run folder) to ``out``; see the
    module docstring. Returns the path and the largest difference from the PyTorch policy
    over ``check_states`` random states."""
    from rcmac.evaluation.loading import load_algorithms

    if format not in FORMATS:
        raise ExportError(f"format={format!r}: one of {', '.join(FORMATS)}")
    if group not in GROUPS:
        raise ExportError(f"group={group!r}: one of {', '.join(GROUPS)}")
    if format == "onnx":
        import importlib.util

        missing = [m for m in ("onnx", "onnxscript", "onnxruntime")
                   if importlib.util.find_spec(m) is None]
        if missing:
            raise ExportError(f"format=onnx needs {', '.join(missing)}: "
                              "pip install 'rcmac[export]'")
    cfg, algos, state = load_algorithms(checkpoint, "cpu")
    from rcmac.envs.config import make_env

    env = make_env(cfg.env, cfg.scenario, num_envs=1, device="cpu", compile_step=False)
    model = VehiclePolicy(algos[group].policy, env, group).eval()
    ckpt = Path(state["path"])
    out = Path(out) if out is not None else ckpt.parent.parent / f"{group}.{format}"
    out.parent.mkdir(parents=True, exist_ok=True)
    gen = torch.Generator().manual_seed(seed)
    eta, steps = random_states(env, 8, generator=gen)
    batch = torch.export.Dim("batch", min=1)
    dynamic = {"eta": {0: batch}, "steps": {0: batch}}
    with torch.no_grad():
        if format == "pt2":
            program = torch.export.export(model, (eta, steps), dynamic_shapes=dynamic,
                                          strict=False)
            torch.export.save(program, str(out))
        else:
            torch.onnx.export(model, (eta, steps), str(out), dynamo=True,
                              input_names=["eta", "steps"], output_names=["action"],
                              dynamic_shapes=dynamic, verbose=False)
        exported = load_exported(out)
        eta, steps = random_states(env, check_states, generator=gen)
        err = float((exported(eta, steps) - model(eta, steps)).abs().max())
    meta = {**_metadata(model, env, cfg, ckpt, format),
            "check": {"states": check_states, "max_abs_error": err}}
    meta_path = out.with_name(out.name + ".json")
    meta_path.write_text(json.dumps(meta, indent=2))
    return ExportResult(out, meta_path, err, check_states)


@dataclass
class ExportJobConfig:
    """``rcmac-export checkpoint=RUN group=hunters format=onnx out=PATH``."""

    checkpoint: str = "???"  # a run folder (its final.pt, else latest.pt) or a .pt file
    group: str = HUNTERS  # hunters | evader
    format: str = "onnx"  # onnx | pt2
    out: str | None = None  # default: <run>/<group>.<format>
    check_states: int = 1000  # random game states the export is checked on
    seed: int = 0


def _register() -> None:
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name="export_schema", node=ExportJobConfig)


_register()


def _main():
    import hydra

    from rcmac.checkpoint import CheckpointError
    from rcmac.resources import conf_dir

    @hydra.main(config_path=str(conf_dir()), config_name="export", version_base="1.3")
    def main(cfg) -> None:
        import logging

        for name in ("onnx_ir", "onnxscript", "torch.onnx"):  # (Hydra logs INFO: too chatty)
            logging.getLogger(name).setLevel(logging.WARNING)
        try:
            res = export_policy(cfg.checkpoint, cfg.group, cfg.format, cfg.out,
                                check_states=cfg.check_states, seed=cfg.seed)
        except (ExportError, CheckpointError) as err:
            print(f"rcmac-export: {err}", file=sys.stderr)
            sys.exit(2)
        print(f"{res.path} ({cfg.format}, {cfg.group}); layout in {res.metadata_path}")
        print(f"  checked against the PyTorch policy on {res.states_checked} random game "
              f"states: max abs error {res.max_abs_error:.3g}")

    main()


def main() -> None:
    """``rcmac-export`` (console script)."""
    _main()
