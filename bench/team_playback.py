"""How a team of hunters (B, C) closes on a scripted evader: each hunter's distance over time.

Plays 20 games at the scenario's fixed start (actions sampled, as in the test games) with the
checkpoint's hunters (``learned``) or the scripted intercept hunters (``guide``) against the
straight-to-target or potential-field evader, and prints every ``EVERY`` steps, over the
games still running: how many, each hunter's mean distance to the evader, the distance of
the team's centroid (the capture rule wants every hunter within 10 m, the centroid within
5 m and one hunter in contact, docs/game.md#outcomes), the hunters' forward speeds and the
evader's distance to its target T and speed. For hunters that are a residual on a scripted
player (docs/training.md#residual) it also prints their mean correction ``r`` on each action
component (forward speed, vertical speed, heading) over the steps played. ``mean`` plays the
learned hunters' mean action instead of samples. docs/training.md#shield-results and
#residual-results quote its output.

Usage::

    python bench/team_playback.py RUN_DIR_OR_CHECKPOINT [straight|potential] [learned|guide]
        [sampled|mean]
"""

from __future__ import annotations

import dataclasses
import sys

import torch
from tensordict.nn import TensorDictSequential
from torchrl.envs.utils import ExplorationType, set_exploration_type

import rcmac
from rcmac.policies import make_scripted_policy

GAMES, STEPS, EVERY = 20, 1000, 20


def main(argv: list[str]) -> None:
    if not argv or argv[1:2] not in ([], ["straight"], ["potential"]) or \
            argv[2:3] not in ([], ["learned"], ["guide"]) or \
            argv[3:4] not in ([], ["sampled"], ["mean"]):
        raise SystemExit(__doc__)
    evader_name = argv[1] if len(argv) > 1 else "straight"
    mode = argv[2] if len(argv) > 2 else "learned"
    kind = ExplorationType.DETERMINISTIC if argv[3:4] == ["mean"] else ExplorationType.RANDOM
    torch.set_num_threads(1)
    torch.manual_seed(0)  # the actions' samples
    model = rcmac.load(argv[0])
    env = model.make_env(num_envs=GAMES, seed=3)
    env.scenario = dataclasses.replace(env.scenario, start_jitter=0.0)
    scripted = make_scripted_policy(env, "intercept", evader_name)
    hunters = model.policies["hunters"] if mode == "learned" else scripted.policies["hunters"]
    with set_exploration_type(kind), torch.no_grad():
        ro = env.rollout(STEPS, TensorDictSequential(hunters, scripted.policies["evader"]),
                         break_when_any_done=False)
    nxt = ro["next"]
    done = nxt["done"].reshape(GAMES, -1).float()
    alive = (done.cumsum(-1) - done) == 0  # up to and including each game's last step
    hunter, evader = nxt["hunters", "eta"], nxt["evader", "eta"]
    dist = (hunter[..., :3] - evader[..., :3]).norm(dim=-1)  # [games, T, n]
    centroid = (hunter[..., :3].mean(-2) - evader[..., 0, :3]).norm(dim=-1)
    target = torch.tensor(env.game.target)
    to_target = (evader[..., 0, :3] - target).norm(dim=-1)
    for t in range(0, ro.shape[1], EVERY):
        sel = alive[:, t]
        if not bool(sel.any()):
            break
        print(f"step {t + 1:4d}: {int(sel.sum()):2d} running; hunters at "
              f"{[round(x, 1) for x in dist[sel, t].mean(0).tolist()]} m, centroid "
              f"{centroid[sel, t].mean():.1f} m, u {[round(x, 2) for x in hunter[sel, t, :, 4].mean(0).tolist()]}"
              f", evader {to_target[sel, t].mean():.0f} m from T at {evader[sel, t, 0, 4].mean():.2f} m/s")
    correction = ro.get(("hunters", "residual"), None)
    if correction is not None:
        played = correction[alive]  # [steps, n, 3]
        print("mean correction r per hunter (forward speed, vertical speed, heading):",
              [[round(x, 2) for x in h] for h in played.mean(0).tolist()])
    ends = nxt["outcome"].reshape(GAMES, -1)[alive & (done > 0)]
    print("ended:", {name: int((ends == code).sum()) for code, name in
                     enumerate(["running", "captured", "collision", "escaped", "timeout"])
                     if code}, f"of {GAMES} games in {STEPS} steps")


if __name__ == "__main__":
    main(sys.argv[1:])
