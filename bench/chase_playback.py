"""How a learned hunter closes on the potential-field evader, beside the scripted intercept.

Plays 30 games at the scenario's fixed start (actions sampled, as in the test games) with the
checkpoint's hunters (``learned``) or the scripted intercept hunters (``guide``) against the
potential-field evader, for 600 steps, and prints per band of distance to the evader: the
hunter's and the evader's speed and vertical speed, and how far the hunter's action is from
the intercept's at the same state (mean and rms per action component: du, dw, dpsi).
Last line: the games' outcome codes after 600 steps (0 still running, 1 captured,
2 collision, 3 escaped, 4 timeout). docs/training.md#recipe-results quotes its output.

Usage::

    python bench/chase_playback.py RUN_DIR_OR_CHECKPOINT [learned|guide]
"""

from __future__ import annotations

import dataclasses
import sys

import torch
from tensordict.nn import TensorDictSequential
from torchrl.envs.utils import ExplorationType, set_exploration_type

import rcmac
from rcmac.policies import make_scripted_policy

BANDS = ((0, 2), (2, 4), (4, 6), (6, 10), (10, 20))


def main(argv: list[str]) -> None:
    if not argv or argv[1:2] not in ([], ["learned"], ["guide"]):
        raise SystemExit(__doc__)
    mode = argv[1] if len(argv) > 1 else "learned"
    torch.set_num_threads(1)
    torch.manual_seed(0)  # the actions' samples
    model = rcmac.load(argv[0])
    env = model.make_env(num_envs=30, seed=3)
    env.scenario = dataclasses.replace(env.scenario, start_jitter=0.0)
    evader = make_scripted_policy(env, "pursuit", "potential").policies["evader"]
    guide = make_scripted_policy(env, "intercept", "potential").policies["hunters"]
    hunters = model.policies["hunters"] if mode == "learned" else guide
    with set_exploration_type(ExplorationType.RANDOM), torch.no_grad():
        ro = env.rollout(600, TensorDictSequential(hunters, evader), break_when_any_done=False)
        wanted = torch.stack([guide(ro[:, t].clone())["hunters", "action"][:, 0]
                              for t in range(ro.shape[1])], 1)
    done = ro["next", "done"][..., 0].float()
    alive = (done.cumsum(-1) - done) == 0  # up to and including each game's last step
    d = ro["next", "nearest_distance"][..., 0]
    action = ro["hunters", "action"][:, :, 0]
    hunter, target = ro["hunters", "eta"][:, :, 0], ro["evader", "eta"][:, :, 0]
    for lo, hi in BANDS:
        sel = alive & (d >= lo) & (d < hi)
        if not bool(sel.any()):
            continue
        diff = action[sel] - wanted[sel]
        print(f"d {lo:2d}-{hi:2d} m: {int(sel.sum()):5d} steps; hunter u {hunter[sel][:, 4].mean():.2f}"
              f" |w| {hunter[sel][:, 5].abs().mean():.2f}, evader u {target[sel][:, 4].mean():.2f}"
              f" |w| {target[sel][:, 5].abs().mean():.2f}; action - intercept's: mean "
              f"{[round(x, 2) for x in diff.mean(0).tolist()]}, rms "
              f"{[round(x, 2) for x in diff.pow(2).mean(0).sqrt().tolist()]}")
    outcome = torch.where(alive & (done > 0), ro["next", "outcome"][..., 0], 0).amax(-1)
    print("outcomes (running, captured, collision, escaped, timeout):",
          outcome.bincount(minlength=5).tolist())


if __name__ == "__main__":
    main(sys.argv[1:])
