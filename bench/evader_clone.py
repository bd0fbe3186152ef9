"""Can the evader's actor hold the scripted evasive manoeuvre? (docs/diagnostics.md#evader-clone)

Behaviour cloning with DAgger, no reinforcement learning: the evader's actor of the
training recipe (``+preset=[make_train,hunt,evader_guided] algo=rcmac_hunt``, scenario A)
is fitted to the scripted ``evasive`` evader's action at the states of games against the
scripted intercept hunters: first the guide's own games, then (each round) the clone's own
games labelled by the guide, all rounds' states kept. After each round the clone plays
the intercept and pursuit hunters; the scripted evasive evader is caught by neither in A.
If the clone is caught where its guide is not, the imitation term of the recipe cannot
make an evader that escapes however strong it is (the actor cannot represent the
manoeuvre, or not from these observations); if it escapes, the recipe's evader is held
back by its reward, not by its network.

    python bench/evader_clone.py [--rounds 4] [--games 200] [--steps 3000]

Writes bench/results/evader_clone.json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from tensordict import TensorDict

from rcmac.algorithms import build_algorithm
from rcmac.algorithms.base import GroupSpec
from rcmac.api import compose
from rcmac.envs.config import make_env, to_plain
from rcmac.envs.groups import EVADER, HUNTERS
from rcmac.evaluation.evaluate import play_test_episodes
from rcmac.evaluation.metrics import wilson_interval
from rcmac.policies import SCRIPTED_POLICIES, GuideLabel, JointPolicy

OUT = Path(__file__).resolve().parent / "results" / "evader_clone.json"


def collect(env, hunters, evader_policy, guide, steps: int):
    """``steps`` env steps of every game: the evader's observations and the guide's labels."""
    policy = JointPolicy({HUNTERS: hunters, EVADER: GuideLabel(EVADER, evader_policy, guide)})
    with torch.no_grad():
        td = env.rollout(steps, policy, break_when_any_done=False)
    obs = td.get((EVADER, "observation")).reshape(-1, *td.get((EVADER, "observation")).shape[2:])
    lab = td.get((EVADER, "guide_action")).reshape(-1, *td.get((EVADER, "guide_action")).shape[2:])
    return obs, lab


def fixed_start(cfg) -> dict:
    """The scenario at its fixed start (the test's, and the target's)."""
    return {**to_plain(cfg.scenario), "start_jitter": 0.0}


def play(cfg, algo, hunter: str, games: int, seed: int, deterministic: bool) -> dict:
    env = make_env(cfg.env, fixed_start(cfg), seed=seed, num_envs=games, compile_step=False)
    joint = JointPolicy({HUNTERS: SCRIPTED_POLICIES[HUNTERS][hunter].from_env(env),
                         EVADER: algo.policy})
    with torch.no_grad():
        eps, _ = play_test_episodes(env, joint, deterministic=deterministic, record=0)
    k = sum(e.captured for e in eps)
    return {"caught": k / games, "caught_ci95": list(wilson_interval(k, games)),
            "games": games}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--games", type=int, default=200)
    p.add_argument("--steps", type=int, default=3000, help="gradient steps per round")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    cfg = compose(["+preset=[make_train,hunt,evader_guided]", "algo=rcmac_hunt", "scenario=a",
                   "scenario.start_jitter=10"])
    env = make_env(cfg.env, cfg.scenario, seed=args.seed, num_envs=64, compile_step=False)
    acfg = to_plain(cfg.algo)[EVADER]
    acfg.pop("checkpoint", None)
    algo = build_algorithm(acfg, GroupSpec.from_env(env, EVADER), env.device, env=env)
    guide = SCRIPTED_POLICIES[EVADER]["evasive"].from_env(env)
    hunters = SCRIPTED_POLICIES[HUNTERS]["intercept"].from_env(env)
    actor_params = [q for q in algo.parameters() if q.requires_grad]
    opt = torch.optim.Adam(actor_params, lr=1e-3)
    data_obs, data_lab = [], []
    rows = []
    t0 = time.time()
    for rnd in range(args.rounds + 1):
        plays = guide if rnd == 0 else algo.policy
        obs, lab = collect(env, hunters, plays, guide, steps=400)
        data_obs.append(obs)
        data_lab.append(lab)
        o, a = torch.cat(data_obs), torch.cat(data_lab)
        losses = []
        for _ in range(args.steps):
            idx = torch.randint(0, o.shape[0], (256,))
            batch = TensorDict({(EVADER, "observation"): o[idx]}, batch_size=[256])
            mse = (algo.deterministic_action(batch) - a[idx]).pow(2).sum(-1).mean()
            opt.zero_grad()
            mse.backward()
            opt.step()
            losses.append(float(mse))
        tail = losses[-100:]
        row = {"round": rnd, "states": int(o.shape[0]), "mse_last_100": sum(tail) / len(tail),
               "minutes": (time.time() - t0) / 60}
        for h in ("intercept", "pursuit"):
            for det in (True, False):
                row[f"{h}_{'mean' if det else 'sampled'}"] = play(cfg, algo, h, args.games,
                                                                 1000 + rnd, det)
        rows.append(row)
        print(json.dumps(row), flush=True)
    guide_row = {}
    for h in ("intercept", "pursuit"):
        env_h = make_env(cfg.env, fixed_start(cfg), seed=7, num_envs=args.games,
                         compile_step=False)
        joint = JointPolicy({HUNTERS: SCRIPTED_POLICIES[HUNTERS][h].from_env(env_h),
                             EVADER: SCRIPTED_POLICIES[EVADER]["evasive"].from_env(env_h)})
        with torch.no_grad():
            eps, _ = play_test_episodes(env_h, joint, record=0)
        guide_row[h] = sum(e.captured for e in eps) / args.games
    OUT.write_text(json.dumps({"benchmark": "evader_clone", "args": vars(args),
                               "scenario": "A", "collected_at_start_jitter": 10.0,
                               "played_at_start_jitter": 0.0,
                               "guide_caught": guide_row, "rounds": rows}, indent=2))
    print(f"guide (scripted evasive) caught by: {guide_row}\nwrote {OUT}")


if __name__ == "__main__":
    main()
