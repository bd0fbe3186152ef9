"""A minimal RCMAC training loop on the differential game (docs/algorithm.md#differential-game): replay, Adam, SoftUpdate.

The settings follow ROMMEO's reference run of this game: iterations of 25 one-step games,
one gradient step per game on a minibatch of 512, learning rate 1e-2, two hidden layers of
100, the prior fitted on the 512 most recent transitions, and the entropy weight annealed
from about 500 to 0.1 (``alpha = alpha_end + alpha_start * exp(-alpha_decay * iteration)``),
which makes the first iterations explore the whole action square before the policies
settle. ROMMEO ran 200 iterations (5000 games); the default here is 100 (2500 games), by
which time alpha is down to 0.12 and the runs have settled, at half the CPU time.

The game is cooperative (both agents get the same reward), so ``competitor_mode="paper"``
is the meaningful setting; ``"adversarial"`` treats the partner as an opponent (its
competitor model then predicts a pessimistic partner; only a check of that code path).

``python -m rcmac.training.differential_game --seeds 0 1 2 3 4`` prints one line per seed.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence

import torch
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SoftUpdate

from rcmac.envs.differential_game import DifferentialGameEnv
from rcmac.modules import (
    CompetitorModel,
    CompetitorPrior,
    ConditionalActor,
    RCMACPolicy,
    TwinQCritic,
    other_actions,
)
from rcmac.objectives import RCMACLoss

__all__ = ["train_differential_game"]

GROUP = "agents"


def _collect(env, policy):
    """One batch of one-step games, with the others' actual actions added."""
    td = env.reset()
    with torch.no_grad():
        policy(td)
        td = env.step(td)
    td.set((GROUP, "other_action"), other_actions({GROUP: td.get((GROUP, "action"))}, GROUP))
    return td


def _evaluate(env, policy) -> dict:
    """Deterministic play: ``â = tanh(loc_rho)``, ``a = tanh(loc_pi(o, â))``."""
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = policy(env.reset())
        out = env.step(td)
    scale = env.action_scale
    return {
        "return": float(out.get(("next", GROUP, "reward"))[0, 0, 0]),
        "action_means": [float(v) for v in td.get((GROUP, "action"))[0, :, 0] * scale],
        "competitor_means": [
            float(v) for v in td.get((GROUP, "predicted_other_action"))[0, :, 0] * scale
        ],
    }


def train_differential_game(
    seed: int = 0,
    episodes: int = 2500,
    *,
    episodes_per_iteration: int = 25,
    updates_per_iteration: int | None = None,
    batch_size: int = 512,
    buffer_size: int = 100_000,
    prior_window: int = 512,
    lr: float = 1e-2,
    num_cells: Sequence[int] = (100, 100),
    share_params: bool = False,
    alpha_start: float = 500.0,
    alpha_end: float = 0.1,
    alpha_decay: float = 0.1,
    beta: float = 1.0,
    gamma: float = 0.99,
    tau: float = 0.01,
    rho_action: str = "fresh",
    competitor_mode: str = "paper",
    success_return: float = 9.0,
    verbose: bool = False,
) -> dict:
    """Train two RCMAC agents on the differential game and report where they ended.

    Args:
        seed: torch seed (networks, sampling).
        episodes: one-step games played in total.
        episodes_per_iteration: games played at once per iteration (the env batch).
        updates_per_iteration: gradient steps per iteration; default
            ``episodes_per_iteration`` (one per game, as ROMMEO).
        batch_size, buffer_size, prior_window: minibatch, replay capacity, and the number of
            most recent transitions the prior is fitted on.
        lr: Adam learning rate of every network.
        num_cells, share_params: network widths; shared or per-agent parameters.
        alpha_start, alpha_end, alpha_decay: the annealed entropy weight per iteration
            ``alpha_end + alpha_start * exp(-alpha_decay * it)``; ``alpha_start=0`` fixes it.
        beta, gamma, tau, rho_action, competitor_mode: passed to :class:`RCMACLoss` /
            :class:`SoftUpdate`.
        success_return: the deterministic return that counts as the global optimum.
        verbose: print progress every 20 iterations.

    Returns:
        ``seed``, ``return`` (deterministic final return), ``action_means`` and
        ``competitor_means`` (physical units, per agent), ``success``, ``seconds``,
        ``iterations`` and ``history`` (per iteration: deterministic return, mean sampled
        return, alpha).
    """
    start = time.perf_counter()
    torch.manual_seed(seed)
    n, obs_dim, act_dim, other_dim, state_dim = 2, 1, 1, 1, 1
    kw = dict(share_params=share_params, num_cells=tuple(num_cells), log_std_bounds=(-20.0, 2.0))
    actor = ConditionalActor(obs_dim, act_dim, other_dim, n, **kw)
    competitor = CompetitorModel(obs_dim, other_dim, n, **kw)
    prior = CompetitorPrior(obs_dim, other_dim, n, **kw)
    critic = TwinQCritic(state_dim, act_dim, other_dim, n, share_params=share_params,
                         num_cells=tuple(num_cells))
    loss = RCMACLoss(actor, competitor, prior, critic, group=GROUP, gamma=gamma, beta=beta,
                     alpha_init=alpha_end + alpha_start, fixed_alpha=True, rho_action=rho_action,
                     competitor_mode=competitor_mode, prior_in_forward=False,
                     opponent_mask=torch.zeros(other_dim, dtype=torch.bool)
                     if competitor_mode == "paper" else torch.ones(other_dim, dtype=torch.bool))
    updater = SoftUpdate(loss, tau=tau)
    policy = RCMACPolicy(actor, competitor, group=GROUP)
    # one Adam for all four networks: each loss term reaches only its own network
    optimiser = torch.optim.Adam(loss.parameters(), lr=lr)
    env = DifferentialGameEnv(num_envs=episodes_per_iteration)
    eval_env = DifferentialGameEnv(num_envs=1)
    replay = ReplayBuffer(storage=LazyTensorStorage(buffer_size), batch_size=batch_size)
    recent = ReplayBuffer(storage=LazyTensorStorage(prior_window), batch_size=prior_window)
    updates = episodes_per_iteration if updates_per_iteration is None else updates_per_iteration

    while len(replay) < batch_size:  # warm-up with the initial (very wide) policy
        td = _collect(env, policy)
        replay.extend(td)
        recent.extend(td)

    iterations = max(1, math.ceil(episodes / episodes_per_iteration))
    history = []
    for it in range(iterations):
        alpha = alpha_end + alpha_start * math.exp(-alpha_decay * it)
        loss.set_alpha(alpha)
        td = _collect(env, policy)
        replay.extend(td)
        recent.extend(td)
        for _ in range(updates):
            out = loss(replay.sample())
            total = out["loss_qvalue"] + out["loss_actor"] + out["loss_competitor"]
            window = recent.storage.get(torch.arange(len(recent)))
            total = total + loss.prior_loss(window)
            optimiser.zero_grad(set_to_none=True)
            total.backward()
            optimiser.step()
            updater.step()
        ev = _evaluate(eval_env, policy)
        history.append({"return": ev["return"],
                        "sampled_return": float(td.get(("next", GROUP, "reward")).mean()),
                        "alpha": alpha})
        if verbose and (it % 20 == 0 or it == iterations - 1):
            print(f"seed {seed} it {it:4d} alpha {alpha:8.3f} return {ev['return']:7.2f} "
                  f"sampled {history[-1]['sampled_return']:7.2f} actions {ev['action_means']} "
                  f"rho {ev['competitor_means']}", flush=True)
    final = _evaluate(eval_env, policy)
    return {
        "seed": seed,
        **final,
        "success": final["return"] > success_return,
        "seconds": time.perf_counter() - start,
        "iterations": iterations,
        "history": history,
    }


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--episodes", type=int, default=2500)
    parser.add_argument("--competitor-mode", default="paper")
    parser.add_argument("--share-params", action="store_true")
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    wins = 0
    for seed in args.seeds:
        r = train_differential_game(seed, args.episodes, competitor_mode=args.competitor_mode,
                                    share_params=args.share_params, verbose=args.verbose)
        wins += r["success"]
        acts = ", ".join(f"{v:+.2f}" for v in r["action_means"])
        rho = ", ".join(f"{v:+.2f}" for v in r["competitor_means"])
        print(f"seed {seed}: return {r['return']:+.3f} actions ({acts}) rho ({rho}) "
              f"success {r['success']} {r['seconds']:.1f}s", flush=True)
    print(f"global optimum in {wins}/{len(args.seeds)} seeds")


if __name__ == "__main__":
    main()
