"""How near a learned hunter comes without capturing: closest approaches to a scripted evader.

Plays ``--games`` games (default 100) at the scenario's fixed start, actions sampled as in
the test games, with a checkpoint's hunters against one scripted evader, and prints per
checkpoint: the outcomes, the median over games of the nearest any hunter came to the
evader (at the step ends; contact, < 1 m, is decided along each step's path, so a capture
can happen with no step end inside 1 m), the share of games that came within 1, 2, 3 and
5 m, the number of passes within 10 m per game (local minima of the distance), and the
hunters' mean actions (forward, vertical, heading) inside and outside ``--near`` metres.
docs/training.md#evasive-levers quotes its output.

Usage::

    python bench/closest_approach.py RUN_DIR_OR_CHECKPOINT... [--evader evasive]
        [--games 100] [--near 25]
"""

from __future__ import annotations

import argparse
import dataclasses

import torch
from tensordict.nn import TensorDictSequential
from torchrl.envs.utils import ExplorationType, set_exploration_type

import rcmac
from rcmac.policies import make_scripted_policy

OUTCOMES = ["running", "captured", "collision", "escaped", "timeout"]


def closest_approach(checkpoint: str, evader: str, games: int, near: float) -> dict:
    torch.manual_seed(0)  # the actions' samples
    model = rcmac.load(checkpoint)
    env = model.make_env(num_envs=games, seed=3)
    env.scenario = dataclasses.replace(env.scenario, start_jitter=0.0)
    scripted = make_scripted_policy(env, "intercept", evader)
    steps = env.game.max_steps
    with set_exploration_type(ExplorationType.RANDOM), torch.no_grad():
        ro = env.rollout(steps, TensorDictSequential(model.policies["hunters"],
                                                     scripted.policies["evader"]),
                         break_when_any_done=False)
    nxt = ro["next"]
    done = nxt["done"].reshape(games, -1)
    alive = (done.float().cumsum(-1) - done.float()) == 0  # up to each game's last step
    dist = (nxt["hunters", "eta"][..., :3]
            - nxt["evader", "eta"][..., :3]).norm(dim=-1).amin(-1)  # nearest hunter [G, T]
    far = torch.full_like(dist, float("inf"))
    nearest = torch.where(alive, dist, far).amin(-1)
    d = torch.where(alive, dist, far)
    passes = ((d[:, 1:-1] < d[:, :-2]) & (d[:, 1:-1] < d[:, 2:]) & (d[:, 1:-1] < 10)).sum(-1)
    action = ro["hunters", "action"]  # [G, T, n, 3]
    inside = (alive & (dist < near)).unsqueeze(-1).expand(action.shape[:-1])
    outside = (alive & (dist >= near)).unsqueeze(-1).expand(action.shape[:-1])
    ends = nxt["outcome"].reshape(games, -1)[alive & done]
    return {
        "outcomes": {n: int((ends == c).sum()) for c, n in enumerate(OUTCOMES) if c},
        "steps": float(alive.sum(-1).float().mean()),
        "median_closest_m": float(nearest.median()),
        "within_m": {r: float((nearest < r).float().mean()) for r in (1, 2, 3, 5)},
        "passes_within_10m": float(passes.float().mean()),
        "action_inside": [round(x, 2) for x in action[inside].mean(0).tolist()],
        "action_outside": [round(x, 2) for x in action[outside].mean(0).tolist()],
    }


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("checkpoints", nargs="+")
    p.add_argument("--evader", default="evasive", choices=["straight", "potential", "evasive"])
    p.add_argument("--games", type=int, default=100)
    p.add_argument("--near", type=float, default=25.0, help="the inside/outside split (m)")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    for ck in args.checkpoints:
        r = closest_approach(ck, args.evader, args.games, args.near)
        within = ", ".join(f"{k} m {v:.0%}" for k, v in r["within_m"].items())
        print(f"{ck} vs {args.evader}: {r['outcomes']} of {args.games} games, "
              f"{r['steps']:.0f} steps on average\n"
              f"  closest approach: median {r['median_closest_m']:.2f} m; within {within}; "
              f"{r['passes_within_10m']:.0f} passes within 10 m per game\n"
              f"  mean action (forward, vertical, heading) within {args.near:g} m "
              f"{r['action_inside']}, beyond {r['action_outside']}")


if __name__ == "__main__":
    main()
