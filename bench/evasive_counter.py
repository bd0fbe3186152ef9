"""Can a scripted hunter catch the evasive evader in A? Two that know its rule.

In A neither scripted hunter team catches the evasive evader (docs/baselines.md: its break
turn, across the hunter's line of approach near contact, makes a faster hunter overshoot),
and the learned hunters catch it in 0-64% (docs/training.md#evasive-levers). This plays two
hunters that use the evader's rule (rcmac.policies.EvasiveEvader), to show how far knowing
it goes:

- ``break_lead``: the intercept hunter, but within the break radius it aims where the evader
  will be if it breaks: ``p_e + lead * v_e_max * t_go * (side + vert * sign(dz) z)``, with
  ``side`` the unit component of ``p_e - p_h`` across the hunter's velocity (the evader's
  break direction) and ``t_go = |p_e - p_h| / v_max``.
- ``lookahead``: the scripted lookahead hunter (rcmac.policies.LookaheadHunters,
  docs/baselines.md#lookahead): within 15 m of the evader, every one of the 27
  corner-and-centre actions (each component -1, 0 or 1) held for 3 steps, the evader's rule
  played against it through the game's own kinematics; the hunter takes the one whose path
  comes closest; farther away, the intercept hunter.

Writes ``bench/results/evasive_counter.json``: capture rate with its 95% Wilson interval,
timeouts and mean steps to capture per hunter and evader, ``--games`` games (500) at
``--jitter`` m (10; both players are deterministic, so at the fixed start every game is the
same game). ``--evaders`` plays them against other scripted evaders too (the lookahead
hunter expects a break turn the straight and potential-field evaders never make), and
``--hunters`` takes lookahead variants planning against several evaders
(docs/training.md#lookahead-guide-results).

Usage::

    python bench/evasive_counter.py [--games 500] [--jitter 10]
    python bench/evasive_counter.py --games 100 --evaders straight potential evasive \
        --hunters intercept lookahead lookahead:evasive,straight,potential:max:3:15 \
        --out bench/results/lookahead_variants.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from rcmac.envs.auv_hunt import AUVHuntEnv
from rcmac.evaluation.evaluate import play_test_episodes
from rcmac.evaluation.metrics import summarize, wilson_interval
from rcmac.policies import (
    EVADER_POLICIES,
    InterceptHunters,
    JointPolicy,
    LookaheadHunters,
    scripted_player,
)
from rcmac.policies.scripted import velocity_of


class BreakLeadHunter(InterceptHunters):
    """The intercept hunter aiming at where the evasive evader's break takes it."""

    def __init__(self, *args, lead: float = 0.5, vert: float = 0.5, break_radius: float = 25.0,
                 evader_speed: float = 2.5, **kwargs):
        super().__init__(*args, **kwargs)
        self.lead, self.vert = lead, vert
        self.break_radius, self.evader_speed = break_radius, evader_speed

    def aim_points(self, hunters, evader):
        aim = super().aim_points(hunters, evader)
        p_e, p_h = evader[..., :3], hunters[..., :3]
        away = p_e - p_h
        d = torch.linalg.vector_norm(away, dim=-1, keepdim=True)
        v_h = velocity_of(hunters)
        v_dir = v_h / torch.linalg.vector_norm(v_h, dim=-1, keepdim=True).clamp_min(1e-9)
        side = away - (away * v_dir).sum(-1, keepdim=True) * v_dir
        side = side / torch.linalg.vector_norm(side, dim=-1, keepdim=True).clamp_min(1e-9)
        side = side + self.vert * torch.sign(away[..., 2:3]) * torch.tensor([0.0, 0.0, 1.0])
        pred = p_e + self.lead * self.evader_speed * side * (d / self.limits.v_max)
        return torch.where(d < self.break_radius, pred, aim)


def make_hunters(name: str, env):
    """``intercept``, ``break_lead``, ``lookahead``, or a lookahead variant
    ``lookahead:<evaders>:<combine>:<steps>:<radius>`` (``lookahead:evasive,potential:max:3:15``:
    planning against both, the worst case)."""
    if name == "intercept":
        return InterceptHunters.from_env(env)
    if name == "break_lead":
        return BreakLeadHunter.from_env(env)
    if name == "lookahead":
        return LookaheadHunters.from_env(env)
    kind, evaders, combine, steps, radius = name.split(":")
    if kind != "lookahead":
        raise ValueError(f"--hunters {name!r}: intercept, break_lead, lookahead or "
                         "lookahead:<evaders>:<combine>:<steps>:<radius>")
    models = [scripted_player("evader", n, f"--hunters {name}", env) for n in evaders.split(",")]
    return LookaheadHunters.from_env(env, model=models, combine=combine, steps=int(steps),
                                     radius=float(radius))


def play(name: str, games: int, jitter: float, evader_name: str = "evasive") -> dict:
    env = AUVHuntEnv("A", num_envs=games, seed=0, start_jitter=jitter)
    evader = EVADER_POLICIES[evader_name].from_env(env)
    hunters = make_hunters(name, env)
    t0 = time.time()
    eps, _ = play_test_episodes(env, JointPolicy({"hunters": hunters, "evader": evader}),
                                record=0)
    s = summarize(eps)
    n = len(eps)
    lo, hi = wilson_interval(round(s["capture_rate"] * n), n)
    return {"hunters": name, "evader": evader_name, "games": n, "start_jitter": jitter,
            "capture_rate": s["capture_rate"], "ci95": [lo, hi],
            "timeout_rate": s["timeout_rate"], "mean_steps_to_capture": s["mean_steps_to_capture"],
            "seconds": round(time.time() - t0, 1)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--games", type=int, default=500)
    p.add_argument("--jitter", type=float, default=10.0)
    p.add_argument("--hunters", nargs="+", default=["intercept", "break_lead", "lookahead"],
                   help="intercept, break_lead, lookahead, lookahead:<evaders>:<combine>:"
                        "<steps>:<radius>")
    p.add_argument("--evaders", nargs="+", default=["evasive"], choices=sorted(EVADER_POLICIES))
    p.add_argument("--out", default="bench/results/evasive_counter.json")
    args = p.parse_args()
    torch.set_num_threads(1)
    rows = []
    for name in args.hunters:
        for evader in args.evaders:
            rows.append(play(name, args.games, args.jitter, evader))
            r = rows[-1]
            print(f"{name:<11s} vs {evader:<9s} {100 * r['capture_rate']:5.1f}% "
                  f"[{100 * r['ci95'][0]:.1f}, {100 * r['ci95'][1]:.1f}]  timeouts "
                  f"{100 * r['timeout_rate']:.1f}%  ({r['seconds']:.0f} s)", flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"scenario": "A", "evaders": args.evaders,
                                          "rows": rows}, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
