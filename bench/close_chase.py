"""How a run's hunters play the last metres against the evasive evader in A: the close chase.

Against the scripted evasive evader (docs/baselines.md) the learned hunters of A either catch
it in most games or in almost none (docs/training.md#speed-ramp-results). This plays a
checkpoint's hunters (sampled, as in the test games) against it at the fixed start and
describes the steps spent within ``--near`` m of the evader: how many, at what speed, how
often the heading action is at a full turn and always the same way, how much the depth
action is used, and the size of the heading's pre-tanh mean there (docs/training.md#close-chase,
docs/algorithm.md#loc-penalty). One JSON line per run on stdout.

Usage::

    python bench/close_chase.py RUN [RUN ...] [--games 20] [--near 8]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from rcmac.envs import Outcome
from rcmac.envs.config import make_env
from rcmac.envs.physics import U, W
from rcmac.evaluation.loading import load_algorithms
from rcmac.policies import EvasiveEvader, JointPolicy


@torch.no_grad()
def close_chase(run: str, games: int, near: float, checkpoint: str = "final.pt") -> dict:
    path = Path(run) / "checkpoints" / checkpoint if Path(run).is_dir() else Path(run)
    cfg, algos, _ = load_algorithms(path)
    scenario = {**dict(cfg.scenario), "start_jitter": 0.0}
    env = make_env(cfg.env, scenario, num_envs=games, seed=1, compile_step=False)
    hunters = algos["hunters"].policy
    policy = JointPolicy({"hunters": hunters, "evader": EvasiveEvader.from_env(env)})
    # the actor's pre-tanh mean of each step (RCMAC's and MASAC's tanh-Gaussian actors):
    # where |loc| is large the tanh is flat (docs/algorithm.md#loc-penalty)
    seen_loc = []
    actor = getattr(hunters, "actor", None)
    hook = (actor.register_forward_hook(lambda m, i, out: seen_loc.append(out[0].detach()))
            if isinstance(actor, torch.nn.Module) else None)
    heading_loc = []
    td = env.reset()
    playing = torch.ones(games, dtype=torch.bool)
    captured = torch.zeros(games, dtype=torch.bool)
    steps_to_capture = []
    speed, turn, same_way, depth = [], [], [], []
    last_turn_sign = torch.zeros(games)
    for t in range(int(cfg.env.game.max_steps) + 1):
        seen_loc.clear()
        td = policy(td)
        h = td["hunters", "eta"][:, 0]
        e = td["evader", "eta"][:, 0]
        a = td["hunters", "action"][:, 0]
        close = playing & (torch.linalg.vector_norm(e[:, :3] - h[:, :3], dim=-1) < near)
        if bool(close.any()):
            v = torch.sqrt(h[:, U] ** 2 + h[:, W] ** 2)
            sign = torch.sign(a[:, 2])
            speed.append(v[close])
            turn.append((a[close, 2].abs() > 0.9).float())
            same_way.append((sign[close] == last_turn_sign[close]).float())
            depth.append(a[close, 1].abs())
            last_turn_sign = torch.where(close, sign, last_turn_sign)
            if seen_loc:
                heading_loc.append(seen_loc[-1].reshape(games, -1, a.shape[-1])[:, 0, 2][close])
        td = env.step(td)
        done = td["next", "done"].view(-1) & playing
        cap = done & (td["next", "outcome"].view(-1) == int(Outcome.CAPTURED))
        captured |= cap
        steps_to_capture += [t + 1] * int(cap.sum())
        playing &= ~done
        if not bool(playing.any()):
            break
        td = td["next"]
    if hook is not None:
        hook.remove()

    def cat(xs):
        return (torch.cat(xs) if xs else torch.zeros(0))
    v, tr, sw, dp, hl = cat(speed), cat(turn), cat(same_way), cat(depth), cat(heading_loc)
    return {"run": str(run), "checkpoint": checkpoint, "games": games, "near_m": near,
            "captured": float(captured.float().mean()),
            "mean_steps_to_capture": (sum(steps_to_capture) / len(steps_to_capture)
                                      if steps_to_capture else None),
            "steps_near_per_game": v.numel() / games,
            "speed_near_mean": float(v.mean()) if v.numel() else None,
            "share_near_below_2ms": float((v < 2.0).float().mean()) if v.numel() else None,
            "share_near_full_turn": float(tr.mean()) if tr.numel() else None,
            "share_near_turn_same_way": float(sw.mean()) if sw.numel() else None,
            "depth_action_near_mean_abs": float(dp.mean()) if dp.numel() else None,
            # the heading's pre-tanh mean within `near` m: its median size, and how often it
            # is beyond 3 (1 - tanh^2 < 0.01 there)
            "heading_loc_near_median_abs": (float(hl.abs().median()) if hl.numel() else None),
            "share_heading_loc_near_beyond_3": (float((hl.abs() > 3).float().mean())
                                                if hl.numel() else None)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="run folders (their checkpoints/final.pt) or files")
    p.add_argument("--games", type=int, default=20)
    p.add_argument("--near", type=float, default=8.0)
    p.add_argument("--checkpoint", default="final.pt")
    args = p.parse_args()
    torch.set_num_threads(1)
    for run in args.runs:
        print(json.dumps(close_chase(run, args.games, args.near, args.checkpoint)), flush=True)


if __name__ == "__main__":
    main()
