"""Which noise gets a learned RCMAC team beaten: its competitor model's draw or its own?

An RCMAC agent samples twice per step (docs/algorithm.md): the others' actions from its
competitor model, ``â_-i ~ rho(. | o_i)``, then its own, ``a_i ~ pi(. | o_i, â_-i)``. A
team that wins with its mean actions and loses with sampled ones loses to one of the two.
This plays a checkpoint's group against its fixed-opponent panel (rcmac.evaluation.panel,
the cells of ``eval/panel.json``) four ways: both sampled (the test games), rho's mean with
the actor sampled, rho sampled with the actor's mean, and both means.

Writes ``bench/results/noise_sources.json``: per checkpoint and group, each way's capture
rate per panel cell with its 95% Wilson interval, and the actor's pre-tanh mean and standard
deviation per action component over the games played by the means at the fixed start
(``|loc|`` median, std median, the share of steps with ``|loc| > 2``, where the tanh is
saturated).

Usage::

    python bench/noise_sources.py CHECKPOINT [CHECKPOINT ...] [--group evader] [--games 200]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from types import SimpleNamespace

import torch

from rcmac.evaluation.loading import load_algorithms
from rcmac.evaluation.panel import play_panel
from rcmac.modules.policy import RCMACPolicy

OUT = Path(__file__).resolve().parent / "results" / "noise_sources.json"
#: (name, rho's mean, the actor's mean)
WAYS = (("both sampled", False, False), ("rho mean, actor sampled", True, False),
        ("rho sampled, actor mean", False, True), ("both mean", True, True))


class PartlyMean(RCMACPolicy):
    """An RCMAC policy on another's modules whose chosen draws get zero noise (their mean,
    ``tanh(loc)``), through :meth:`RCMACPolicy.act`'s own noise arguments; under a
    deterministic exploration type both are means. With ``record`` (a list) it appends the
    actor's pre-tanh ``(loc, log_std)``, flattened to ``[-1, action_dim]``, at each step."""

    def __init__(self, base: RCMACPolicy, rho_mean: bool, actor_mean: bool, record=None):
        super().__init__(base.actor, base.competitor, observation_key=base.observation_key,
                         action_key=base.action_key,
                         predicted_other_action_key=base.predicted_other_action_key)
        self.rho_mean, self.actor_mean, self.record = rho_mean, actor_mean, record

    def act(self, observation, *, deterministic=None, competitor_noise=None, actor_noise=None):
        def zeros(net):
            return observation.new_zeros(*observation.shape[:-1], net.out_dim)

        action, predicted = super().act(
            observation, deterministic=deterministic,
            competitor_noise=zeros(self.competitor) if self.rho_mean else competitor_noise,
            actor_noise=zeros(self.actor) if self.actor_mean else actor_noise)
        if self.record is not None:
            loc, log_std = self.actor(observation, predicted)
            self.record.append((loc.reshape(-1, loc.shape[-1]), log_std.reshape(-1, loc.shape[-1])))
        return action, predicted


def cells(results: dict) -> dict:
    return {k: {"capture_rate": v["capture_rate"], "capture_rate_ci95": v["capture_rate_ci95"]}
            for k, v in results.items() if isinstance(v, dict)}


def measure(checkpoint: str, group: str, games: int) -> dict:
    cfg, algos, _ = load_algorithms(checkpoint)
    base = algos[group].policy
    if not isinstance(base, RCMACPolicy):
        raise SystemExit(f"{checkpoint}: group {group} is not an RCMAC policy "
                         f"({type(base).__name__}); only RCMAC samples a competitor model")
    out = {}
    for name, rho_mean, actor_mean in WAYS:
        played = {**algos, group: SimpleNamespace(policy=PartlyMean(base, rho_mean, actor_mean))}
        out[name] = cells(play_panel(cfg.env, cfg.scenario, played, episodes=games,
                                     jitters=(0.0, 10.0), groups=[group]))
        print(f"{checkpoint} {group} {name:24s} " + " ".join(
            f"{k.split('_vs_')[1]}={100 * v['capture_rate']:.1f}%" for k, v in out[name].items()),
            flush=True)
    record: list = []
    played = {**algos, group: SimpleNamespace(policy=PartlyMean(base, True, True, record))}
    with torch.no_grad():
        play_panel(cfg.env, cfg.scenario, played, episodes=20, jitters=(0.0,), groups=[group])
    loc = torch.cat([r[0] for r in record])
    std = torch.cat([r[1] for r in record]).exp()
    out["actor"] = [{"abs_loc_median": float(loc[:, d].abs().median()),
                     "std_median": float(std[:, d].median()),
                     "saturated_share": float((loc[:, d].abs() > 2).float().mean())}
                    for d in range(loc.shape[-1])]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("checkpoints", nargs="+")
    ap.add_argument("--group", default="evader", choices=("hunters", "evader"))
    ap.add_argument("--games", type=int, default=200)
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = json.loads(OUT.read_text()) if OUT.exists() else {}
    for ckpt in args.checkpoints:
        rows[f"{ckpt}:{args.group}"] = {"games": args.games, **measure(ckpt, args.group, args.games)}
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_text(json.dumps(rows, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
