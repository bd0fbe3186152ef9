"""Test episodes (paper Sec. 4; docs/training.md#test-episodes): every game played once,
summary numbers and figures.

Evaluation reads policies (from a trainer or a checkpoint), never the trainer's
internals. ``N`` test episodes are ``N`` games run side by side in one batched
env, each from the scenario's start, until every one has ended.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from rcmac.checkpoint import run_dir_of
from rcmac.envs.config import make_env, to_plain
from rcmac.envs.groups import EVADER, GROUPS, HUNTERS
from rcmac.envs.rules import Outcome
from rcmac.evaluation.loading import load_algorithms
from rcmac.evaluation.metrics import Episode, summarize, wilson_interval
from rcmac.evaluation.render import save_trajectories
from rcmac.evaluation.trajectories import GameTrajectory, plot_trajectories
from rcmac.policies import EVADER_POLICIES, HUNTER_POLICIES, JointPolicy


@torch.no_grad()
def play_test_episodes(env, policy, *, deterministic: bool = False, record: int = 4,
                       progress: bool = False):
    """Play each of ``env``'s games once with ``policy``.

    Returns ``(episodes, trajectories)``: one :class:`Episode` per game (in game
    order) and the :class:`GameTrajectory` of the first ``record`` games.
    """
    B = env.num_envs
    kind = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
    ended = torch.zeros(B, dtype=torch.bool, device=env.device)
    outcome = torch.zeros(B, dtype=torch.long, device=env.device)
    steps = torch.zeros(B, dtype=torch.long, device=env.device)
    sums = {g: torch.zeros(B, device=env.device) for g in GROUPS}
    shielded = torch.zeros(B, dtype=torch.long, device=env.device)
    has_shield = env.game.shield_radius > 0 and env.n_hunters > 1
    k = min(record, B)
    td = env.reset()
    path_h = [td.get((HUNTERS, "eta"))[:k, :, :3].cpu()]
    path_e = [td.get((EVADER, "eta"))[:k, 0, :3].cpu()]

    def episode(b: int) -> Episode:
        return Episode(index=b + 1, outcome=int(outcome[b]), steps=int(steps[b]),
                       hunters_reward=float(sums[HUNTERS][b]),
                       evader_reward=float(sums[EVADER][b]),
                       shielded_steps=int(shielded[b]) if has_shield else None)

    try:
        with set_exploration_type(kind):
            for _ in range(env.game.max_steps):
                td = env.step(policy(td))
                nxt = td.get("next")
                live = ~ended
                for g in GROUPS:
                    sums[g] += torch.where(live, nxt.get((g, "reward")).mean(dim=(-2, -1)), 0.0)
                if has_shield:
                    shielded += (nxt.get("shielded").view(B) & live).long()
                done = nxt.get("done").view(B) & live
                outcome = torch.where(done, nxt.get("outcome").view(B), outcome)
                steps = torch.where(done, nxt.get("step_count").view(B), steps)
                path_h.append(nxt.get((HUNTERS, "eta"))[:k, :, :3].cpu())
                path_e.append(nxt.get((EVADER, "eta"))[:k, 0, :3].cpu())
                ended |= done
                if ended.all():
                    break
                td = env.step_mdp(td)
    except BaseException as err:  # a signal mid-game: the games that had ended, for the caller
        err.finished_episodes = [episode(b) for b in ended.nonzero().flatten().tolist()]
        raise
    episodes = [episode(b) for b in range(B)]
    h = torch.stack(path_h, 1).numpy()  # [k, T+1, n, 3]
    e = torch.stack(path_e, 1).numpy()
    trajs = [GameTrajectory(h[b, : episodes[b].steps + 1], e[b, : episodes[b].steps + 1],
                            Outcome(episodes[b].outcome)) for b in range(k)]
    return episodes, trajs


def evaluation_summary(episodes: list[Episode]) -> dict:
    s = summarize(episodes)
    n = len(episodes)
    if n == 0:
        return s
    captured = sum(e.captured for e in episodes)
    lo, hi = wilson_interval(captured, n)
    s["capture_rate_ci95"] = [lo, hi]
    return s


def write_evaluation(out_dir: Path, episodes: list[Episode], trajs: list[GameTrajectory],
                     env, extra: dict | None = None, figures_dir: Path | None = None) -> dict:
    """``summary.json`` + ``episodes.csv`` in ``out_dir``; trajectory plot in ``figures_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = {**evaluation_summary(episodes), **(extra or {})}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    for stale in (PARTIAL, "episodes.partial.csv"):  # of a test stopped earlier
        (out_dir / stale).unlink(missing_ok=True)
    with (out_dir / "episodes.csv").open("w") as f:
        f.write("index,outcome,steps,hunters_reward,evader_reward\n")
        for e in episodes:
            f.write(f"{e.index},{e.outcome},{e.steps},{e.hunters_reward:.4f},"
                    f"{e.evader_reward:.4f}\n")
    figures_dir = Path(figures_dir) if figures_dir is not None else out_dir
    if trajs:  # the recorded games, for rcmac-eval video=true (rcmac.evaluation.render)
        save_trajectories(out_dir / "trajectories.npz", trajs, box=env.game.box,
                          target=env.game.target)
        plot_trajectories(
            trajs, figures_dir / "trajectories.png", target=env.game.target, box=env.game.box,
            title=(f"scenario {env.scenario.name}: capture {summary['capture_rate']:.0%} of "
                   f"{len(episodes)} test episodes"),
        )
    return summary


def evaluation_policy(env, algos: dict, hunters: str | None = None, evader: str | None = None):
    """The joint policy for testing: each group's learned policy, or a scripted stand-in."""
    members = {g: a.policy for g, a in algos.items()}
    for group, name, table in ((HUNTERS, hunters, HUNTER_POLICIES),
                               (EVADER, evader, EVADER_POLICIES)):
        if name:
            if name not in table:
                raise ValueError(f"eval.{group}={name!r}: scripted {group} are "
                                 f"{', '.join(sorted(table))}")
            members[group] = table[name].from_env(env)
    return JointPolicy(members)


def evaluate_algorithms(cfg, algos: dict, *, episodes: int, deterministic: bool = False,
                        hunters: str | None = None, evader: str | None = None,
                        trajectories: int = 4, seed: int = 12345, device: str = "cpu",
                        out_dir: Path, figures_dir: Path | None = None,
                        start_jitter: float | None = None) -> dict:
    """Play ``episodes`` test games with the given group algorithms and write the results
    (``start_jitter``: of the test games, m; None: the scenario's own)."""
    torch.manual_seed(seed)
    env = make_env(cfg.env, with_start_jitter(cfg.scenario, start_jitter), seed=seed,
                   num_envs=int(episodes), device=device, compile_step=False)
    policy = evaluation_policy(env, algos, hunters, evader)
    opponents = {HUNTERS: hunters or algos[HUNTERS].name, EVADER: evader or algos[EVADER].name}
    extra = {"scenario": env.scenario.name, "players": opponents,
             "deterministic": deterministic, "seed": seed,
             "start_jitter": float(env.scenario.start_jitter)}
    try:
        eps, trajs = play_test_episodes(env, policy, deterministic=deterministic,
                                        record=trajectories)
    except BaseException as err:
        if not isinstance(err, Exception) and hasattr(err, "finished_episodes"):
            write_partial_evaluation(out_dir, err, int(episodes), extra)
        raise
    return write_evaluation(out_dir, eps, trajs, env, figures_dir=figures_dir, extra=extra)


PARTIAL = "summary.partial.json"


def write_partial_evaluation(out_dir: Path, err: BaseException, planned: int,
                             extra: dict) -> Path:
    """The games that had ended when ``err`` (a signal: SIGTERM, SIGINT) stopped the test
    episodes, as ``out_dir/summary.partial.json`` and ``episodes.partial.csv``, marked
    ``"partial": true``; ``summary.json`` is left to a complete test. Short games end first,
    so these rates lean towards the quick outcomes. Sets ``err.partial = (path, finished,
    planned)`` for the message."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    eps = err.finished_episodes
    summary = {**evaluation_summary(eps), **extra, "partial": True,
               "episodes_planned": planned, "episodes_finished": len(eps)}
    path = out_dir / PARTIAL
    path.write_text(json.dumps(summary, indent=2))
    with (out_dir / "episodes.partial.csv").open("w") as f:
        f.write("index,outcome,steps,hunters_reward,evader_reward\n")
        for e in eps:
            f.write(f"{e.index},{e.outcome},{e.steps},{e.hunters_reward:.4f},"
                    f"{e.evader_reward:.4f}\n")
    err.partial = (path, len(eps), planned)
    return path


def with_start_jitter(scenario, start_jitter: float | None):
    """The scenario config with its start jitter replaced (None: unchanged)."""
    if start_jitter is None:
        return scenario
    return {**to_plain(scenario), "start_jitter": float(start_jitter)}


def evaluate_against_scripted(cfg, algos: dict, *, episodes: int, out_dir: Path,
                              seed: int = 12345, device: str = "cpu",
                              deterministic: bool = False,
                              start_jitter: float | None = None) -> dict:
    """Each learned group against every scripted opponent (docs/baselines.md).

    Writes ``out_dir/<group>_vs_<policy>/summary.json``; returns ``{"<group>_vs_<policy>":
    {capture_rate, escape_rate, ...}}``. Groups that are themselves scripted are skipped.
    """
    results = {}
    for group, other, table in ((HUNTERS, EVADER, EVADER_POLICIES),
                                (EVADER, HUNTERS, HUNTER_POLICIES)):
        if algos[group].name == "scripted":
            continue
        for name in sorted(table):
            tag = f"{group}_vs_{name}"
            s = evaluate_algorithms(cfg, algos, episodes=episodes, seed=seed, device=device,
                                    deterministic=deterministic, trajectories=0,
                                    out_dir=Path(out_dir) / tag, start_jitter=start_jitter,
                                    **{other: name})
            results[tag] = {k: s[k] for k in ("episodes", "capture_rate", "escape_rate",
                                              "collision_rate", "timeout_rate",
                                              "mean_steps_to_capture")}
    return results


def evaluate_checkpoint(checkpoint: str | Path, *, episodes: int = 500, out_dir=None,
                        figures_dir=None, device: str = "cpu", **kwargs) -> dict:
    """Rebuild both groups from a checkpoint and play test episodes (``rcmac-eval``); with
    ``start_jitter`` None, at the run's own test games' start jitter."""
    cfg, algos, state = load_algorithms(checkpoint, device)
    if kwargs.get("start_jitter") is None:
        kwargs["start_jitter"] = cfg.get("eval", {}).get("start_jitter")
    ckpt = Path(state["path"]).resolve()
    run_dir = run_dir_of(ckpt)
    if out_dir is None:  # beside the run's own eval/, never over it
        tag = "".join(f"_{g}-{kwargs[g]}" for g in GROUPS if kwargs.get(g))
        out_dir = run_dir / f"eval_{ckpt.stem}{tag}"
    out_dir = Path(out_dir)
    summary = evaluate_algorithms(cfg, algos, episodes=episodes, device=device, out_dir=out_dir,
                                  figures_dir=figures_dir or out_dir, **kwargs)
    return {**summary, "out_dir": str(out_dir)}
