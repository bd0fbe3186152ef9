"""Critic calibration: does a learner's critic predict the return of the games it values?

Plays ``games`` games to their end (scripted players, or the checkpoint's own policies) and,
for every step of each game, sets the learner's critic against what actually followed:

* ``return``: the Monte-Carlo discounted return ``G_t = sum_k gamma^k r_{t+k}`` of the game
  from that step, with the learner's ``gamma``, times its ``reward_scale``: the critic regresses
  on scaled rewards, so the two are in the same units;
* ``q_played``: ``Q(s_t, a_i, a_-i)`` at the actions played (the minimum over twin critics);
* ``q_actor``: ``Q(s_t, a_i^actor, a_-i)`` with the agent's own action replaced by its actor's
  deterministic action, the others' as played.

The steps are grouped in bands of the hunter-evader distance at ``s_t`` (the nearest
hunter's): a critic that has learned the capture reward values the last metres before a
capture near the capture's return; one far below it there does not see the capture coming.
``actor_above_played`` is the share of agent-steps where the critic ranks its actor's action
above the played one.

``G_t`` is the return of the game as played; a soft critic's value (MASAC, RCMAC) adds its
entropy bonus, so a small gap is expected there. Only the first game of each env counts, and
only when it ends within ``steps`` (an unfinished game's return lacks its tail).

``rcmac-calibrate CHECKPOINT [--group hunters] [--hunters intercept] [--evader straight]
[--games 32] [--jitter 30] [--json OUT]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from rcmac.algorithms.base import Algorithm
from rcmac.checkpoint import CheckpointError
from rcmac.envs.config import make_env
from rcmac.envs.groups import EVADER, GROUPS, HUNTERS
from rcmac.envs.rules import Outcome
from rcmac.evaluation.loading import load_algorithms
from rcmac.evaluation.stats import json_safe
from rcmac.modules import other_actions
from rcmac.policies import (
    EVADER_POLICIES,
    HUNTER_POLICIES,
    JointPolicy,
    ResidualPolicy,
    residual_of,
    scripted_player,
)

#: the default distance bands' edges (m): [0, 3), [3, 10), [10, 30), [30, 100), [100, inf)
BANDS = (0.0, 3.0, 10.0, 30.0, 100.0, math.inf)
LEARNED = "learned"


def discounted_returns(reward: torch.Tensor, done: torch.Tensor, gamma: float) -> torch.Tensor:
    """``G_t = r_t + gamma (1 - done_t) G_{t+1}`` along dim 1 of ``reward`` ``[E, T, ...]``,
    restarting at every ``done`` ``[E, T]`` (a new game follows); 0 after the last step."""
    out = torch.empty_like(reward)
    g = torch.zeros_like(reward[:, 0])
    keep = (~done).to(reward.dtype).reshape(*done.shape, *(1,) * (reward.ndim - 2))
    for t in range(reward.shape[1] - 1, -1, -1):
        g = reward[:, t] + gamma * keep[:, t] * g
        out[:, t] = g
    return out


def first_game_mask(done: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(alive [E, T], finished [E])``: the steps of each env's first game, up to and
    including the step that ends it, and whether it ended within the rollout."""
    before = done.long().cumsum(1) - done.long()
    return before == 0, done.any(1)


def band_labels(edges: Sequence[float]) -> list[str]:
    """``"0-3"``, ``"3-10"``, ..., ``"100-inf"`` for consecutive edges."""
    def fmt(x: float) -> str:
        return "inf" if math.isinf(x) else f"{x:g}"

    return [f"{fmt(lo)}-{fmt(hi)}" for lo, hi in zip(edges[:-1], edges[1:], strict=True)]


def critic_inputs(rollout, group: str, policy=None) -> TensorDict:
    """What ``group``'s critic and actor read at each step of a ``[E, T]`` rollout: ``state``
    and per agent ``observation``, ``action`` and the others' played ``other_action``
    (``a_-i``), laid out as the replay's transitions (:mod:`rcmac.training.replay`). Where
    ``policy`` (the group's learned policy) is a residual on a scripted player
    (docs/training.md#residual), the group's own ``action`` is the correction that plays the
    action played, as in the learner's replay; the others see the action played."""
    actions = {g: rollout.get((g, "action")) for g in GROUPS}
    own = actions[group]
    if isinstance(policy, ResidualPolicy):
        flat = rollout.reshape(-1).clone(False)
        base = policy.base(flat).get((group, "action")).reshape(own.shape)
        own = residual_of(own, base, policy.scale)
    per_agent = {"observation": rollout.get((group, "observation")), "action": own,
                 "other_action": other_actions(actions, group, list(GROUPS))}
    bs = rollout.batch_size
    n = actions[group].shape[-2]
    return TensorDict({group: TensorDict(per_agent, [*bs, n]), "state": rollout.get("state")},
                      bs)


def _side_policy(name: str, group: str, env, algos):
    if name == LEARNED:
        return algos[group].policy
    try:
        return scripted_player(group, name, group, env)
    except ValueError as err:
        raise ValueError(f"{err}, or {LEARNED!r} (the checkpoint's own policy)") from None


def _nearest_distance(rollout) -> torch.Tensor:
    """The nearest hunter-evader distance at each step's state, ``[E, T]``."""
    d = rollout.get("nearest_distance", None)
    if d is not None:
        return d.squeeze(-1)
    h = rollout.get((HUNTERS, "eta"))[..., :3]
    e = rollout.get((EVADER, "eta"))[..., :3]
    return (h - e).norm(dim=-1).amin(-1)


@torch.no_grad()
def critic_calibration(checkpoint: str | Path, *, group: str = HUNTERS,
                       hunters: str = "intercept", evader: str = "straight", games: int = 32,
                       steps: int = 300, start_jitter: float = 30.0, seed: int = 3,
                       bands: Sequence[float] = BANDS, deterministic: bool = False,
                       device: str = "cpu") -> dict:
    """The critic of ``group`` in ``checkpoint`` against the returns of played games.

    ``hunters`` / ``evader``: a scripted player's name, or ``"learned"`` for the checkpoint's
    own policy of that side (sampled; ``deterministic``: its mean). ``bands``: increasing
    distance edges (m). Returns the settings, ``outcomes`` (counts of the first games'
    endings, ``unfinished`` those still running after ``steps``), ``alive_steps`` (the steps
    counted) and ``bands``: per band label, ``steps``, ``return_mean``, ``q_played_mean``,
    ``q_actor_mean`` (means over agent-steps, NaN for an empty band) and
    ``actor_above_played``.
    """
    edges = [float(b) for b in bands]
    if len(edges) < 2 or any(b <= a for a, b in zip(edges[:-1], edges[1:], strict=True)):
        raise ValueError(f"bands={list(bands)}: at least two increasing distance edges")
    if games < 1 or steps < 1:
        raise ValueError(f"games={games}, steps={steps}: both must be >= 1")
    cfg, algos, state = load_algorithms(checkpoint, device)  # (as rcmac.load)
    path = state["path"]
    if group not in algos:
        raise ValueError(f"{path}: no group {group!r} (it has {', '.join(algos)})")
    algo = algos[group]
    if type(algo).critic_value is Algorithm.critic_value:
        raise ValueError(f"{path}: {group} is played by {algo.name!r}, which has no critic")

    torch.manual_seed(seed)
    env = make_env(cfg.env, cfg.scenario, seed=seed, num_envs=games, device=device,
                   compile_step=False)
    env.scenario = dataclasses.replace(env.scenario, start_jitter=float(start_jitter))
    policy = JointPolicy({HUNTERS: _side_policy(hunters, HUNTERS, env, algos),
                          EVADER: _side_policy(evader, EVADER, env, algos)})
    kind = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
    with set_exploration_type(kind):
        rollout = env.rollout(steps, policy, break_when_any_done=False)

    batch = critic_inputs(rollout, group, algo.policy)  # [E, T]
    done = rollout.get(("next", "done")).squeeze(-1)
    alive, finished = first_game_mask(done)
    counted = alive & finished.unsqueeze(1)  # [E, T]
    gamma = float(algo.cfg.gamma)
    scale = float(getattr(algo.cfg, "reward_scale", 1.0))
    reward = rollout.get(("next", group, "reward")).squeeze(-1)  # [E, T, n]
    returns = discounted_returns(reward, done, gamma) * scale
    q_played = algo.critic_value(batch)
    actor = batch.clone(False)
    actor.set((group, "action"), algo.deterministic_action(batch))
    q_actor = algo.critic_value(actor)
    distance = _nearest_distance(rollout)

    end = done.long().argmax(1)  # the first game's last step (0 where it did not end)
    outcome = rollout.get(("next", "outcome")).squeeze(-1).gather(1, end[:, None]).squeeze(1)
    outcomes = {o.name.lower(): int(((outcome == int(o)) & finished).sum())
                for o in Outcome if o != Outcome.RUNNING}
    outcomes["unfinished"] = int((~finished).sum())

    per_band = {}
    for label, lo, hi in zip(band_labels(edges), edges[:-1], edges[1:], strict=True):
        m = counted & (distance >= lo) & (distance < hi)
        n = int(m.sum())
        cell = {"steps": n}
        for key, value in (("return_mean", returns), ("q_played_mean", q_played),
                           ("q_actor_mean", q_actor)):
            cell[key] = float(value[m].mean()) if n else math.nan
        cell["actor_above_played"] = float((q_actor[m] > q_played[m]).float().mean()) \
            if n else math.nan
        per_band[label] = cell
    return {
        "checkpoint": str(path), "group": group, "algorithm": algo.name,
        "hunters": hunters, "evader": evader, "games": games, "steps": steps,
        "start_jitter": float(start_jitter), "seed": seed, "deterministic": deterministic,
        "gamma": gamma, "reward_scale": scale, "band_edges": edges,
        "outcomes": outcomes, "alive_steps": int(counted.sum()), "bands": per_band,
    }


def format_table(result: dict) -> str:
    """The bands as a text table, under a line naming the settings and outcomes."""
    head = (f"{result['group']} critic ({result['algorithm']}, gamma {result['gamma']:g}, "
            f"reward_scale {result['reward_scale']:g}) of {result['checkpoint']}\n"
            f"{result['games']} games, hunters {result['hunters']} vs evader "
            f"{result['evader']}, start jitter {result['start_jitter']:g} m: "
            + ", ".join(f"{k} {v}" for k, v in result["outcomes"].items() if v)
            + f"\nreturn and Q in the critic's units (reward x {result['reward_scale']:g}), "
            f"means over the {result['alive_steps']} steps of the finished games")

    def cell(v: float, spec: str, width: int) -> str:
        return f"{v:{width}{spec}}" if math.isfinite(v) else f"{'-':>{width}s}"

    rows = [f"{'distance (m)':>12s} {'steps':>6s} {'return':>9s} {'Q played':>9s} "
            f"{'Q actor':>9s} {'actor>played':>12s}"]
    for label, c in result["bands"].items():
        rows.append(" ".join([f"{label:>12s}", f"{c['steps']:6d}",
                              *(cell(c[k], ".3f", 9) for k in
                                ("return_mean", "q_played_mean", "q_actor_mean")),
                              cell(c["actor_above_played"], ".0%", 12)]))
    return "\n".join([head, *rows])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="rcmac-calibrate", description=__doc__.split("\n\n")[0])
    p.add_argument("checkpoint", help="a checkpoint file or a run folder (its final.pt)")
    p.add_argument("--group", default=HUNTERS, choices=(HUNTERS, EVADER),
                   help="whose critic (default hunters)")
    p.add_argument("--hunters", default="intercept", help="who plays the hunters: "
                   f"{', '.join(sorted(HUNTER_POLICIES))} or learned (default intercept)")
    p.add_argument("--evader", default="straight", help="who plays the evader: "
                   f"{', '.join(sorted(EVADER_POLICIES))} or learned (default straight)")
    p.add_argument("--games", type=int, default=32, help="games (default 32)")
    p.add_argument("--steps", type=int, default=300, help="steps played (default 300)")
    p.add_argument("--jitter", type=float, default=30.0, help="start jitter, m (default 30)")
    p.add_argument("--seed", type=int, default=3)
    p.add_argument("--deterministic", action="store_true", help="play the learned means")
    p.add_argument("--json", metavar="OUT", help="also write the result to this JSON file")
    args = p.parse_args(argv)
    try:
        result = critic_calibration(args.checkpoint, group=args.group, hunters=args.hunters,
                                    evader=args.evader, games=args.games, steps=args.steps,
                                    start_jitter=args.jitter, seed=args.seed,
                                    deterministic=args.deterministic)
    except (CheckpointError, ValueError) as err:
        print(f"rcmac-calibrate: {err}", file=sys.stderr)
        return 2
    print(format_table(result))
    if args.json:
        out = Path(args.json)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(json_safe(result), indent=2))
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
