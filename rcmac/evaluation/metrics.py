"""Episode bookkeeping and the summary numbers of the paper's Sec. 4 (docs/training.md#test-episodes).

:class:`EpisodeTracker` follows every game of a batched env through collected
batches (``[num_envs, T]`` tensordicts, with partial resets) and records each
finished episode: its outcome, length and each group's total reward. The
:func:`summarize` of a list of episodes gives the rates the paper reports.
Rewards are always per group: a return averaged across the two opposing teams
means nothing in a competitive game.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from tensordict import TensorDictBase

from rcmac.envs.groups import GROUPS
from rcmac.envs.rules import Outcome
from rcmac.policies.mixture import member_key


@dataclass
class Episode:
    """One finished game. Rewards are each group's mean over its agents, summed over steps."""

    index: int  # 1-based order of completion
    outcome: int
    steps: int
    hunters_reward: float
    evader_reward: float
    # steps in which the hunters' separation shield changed an action (docs/game.md#shield);
    # None where the game has no shield
    shielded_steps: int | None = None
    # which member of each group's opponent mixture played the game (training games with
    # train.play; rcmac.policies.MixturePolicy); None where the group plays alone
    hunters_member: int | None = None
    evader_member: int | None = None

    @property
    def captured(self) -> bool:
        return self.outcome == int(Outcome.CAPTURED)


class EpisodeTracker:
    """Accumulates per-game rewards across batches and emits finished episodes."""

    def __init__(self, num_envs: int, device: torch.device | str = "cpu"):
        self.num_envs = num_envs
        self._sums = {g: torch.zeros(num_envs, device=device) for g in GROUPS}
        self.episodes: list[Episode] = []

    def update(self, batch: TensorDictBase) -> list[Episode]:
        """Consume a collected batch of shape ``[num_envs, T]``; return the episodes it ended."""
        if batch.batch_dims == 1:
            batch = batch.unsqueeze(-1)
        nxt = batch.get("next")
        done = nxt.get("done").squeeze(-1)  # [B, T]
        # running per-game sums: cumulative over the batch on top of what came before
        cums = {g: self._sums[g].unsqueeze(1) + nxt.get((g, "reward")).mean(dim=(-2, -1))
                .cumsum(1) for g in GROUPS}
        events = done.nonzero().tolist()  # (b, t) of every finished game
        events.sort(key=lambda bt: (bt[1], bt[0]))  # in order of completion
        new: list[Episode] = []
        if events:
            outcome = nxt.get("outcome").squeeze(-1).cpu()
            steps = nxt.get("step_count").squeeze(-1).cpu()
            c = {g: cums[g].cpu() for g in GROUPS}
            members = {g: batch.get(member_key(g)).cpu() for g in GROUPS
                       if member_key(g) in batch.keys()}
            offset = {g: torch.zeros(self.num_envs) for g in GROUPS}
            for b, t in events:
                rewards = {}
                for g in GROUPS:
                    rewards[g] = float(c[g][b, t] - offset[g][b])
                    offset[g][b] = c[g][b, t]
                new.append(Episode(
                    index=len(self.episodes) + len(new) + 1, outcome=int(outcome[b, t]),
                    steps=int(steps[b, t]), hunters_reward=rewards["hunters"],
                    evader_reward=rewards["evader"],
                    **{f"{g}_member": int(m[b, t]) for g, m in members.items()},
                ))
            for g in GROUPS:
                self._sums[g] = cums[g][:, -1] - offset[g].to(cums[g].device)
        else:
            for g in GROUPS:
                self._sums[g] = cums[g][:, -1]
        self.episodes.extend(new)
        return new

    def state_dict(self) -> dict:
        """The running sums of the games in progress and every finished episode."""
        return {"sums": {g: s.clone() for g, s in self._sums.items()},
                "episodes": [asdict(e) for e in self.episodes]}

    def load_state_dict(self, state: dict) -> None:
        device = next(iter(self._sums.values())).device
        self._sums = {g: s.to(device) for g, s in state["sums"].items()}
        self.episodes = [Episode(**e) for e in state["episodes"]]


def summarize(episodes: list[Episode]) -> dict[str, float | int | None]:
    """Capture, escape, collision and timeout rates, steps to capture, reward per group."""
    n = len(episodes)
    if n == 0:
        return {"episodes": 0}
    count = {o: sum(e.outcome == int(o) for e in episodes) for o in Outcome}
    captured_steps = sorted(e.steps for e in episodes if e.captured)
    first = next((e.index for e in episodes if e.captured), None)
    total_steps = sum(e.steps for e in episodes)
    out: dict[str, float | int | None] = {
        "episodes": n,
        "capture_rate": count[Outcome.CAPTURED] / n,
        "escape_rate": count[Outcome.ESCAPED] / n,
        "collision_rate": count[Outcome.COLLISION] / n,
        "timeout_rate": count[Outcome.TIMEOUT] / n,
        "mean_steps": total_steps / n,
        "mean_steps_to_capture": (sum(captured_steps) / len(captured_steps)
                                  if captured_steps else None),
        "median_steps_to_capture": (float(captured_steps[len(captured_steps) // 2])
                                    if captured_steps else None),
        "first_capture_episode": first,
    }
    if all(e.shielded_steps is not None for e in episodes):
        out["shielded_step_share"] = sum(e.shielded_steps for e in episodes) / max(total_steps, 1)
    for g in GROUPS:
        rewards = [getattr(e, f"{g}_reward") for e in episodes]
        out[f"{g}_mean_reward"] = sum(rewards) / n
        out[f"{g}_reward_per_step"] = sum(rewards) / max(total_steps, 1)
    return out


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a rate (for capture rates over test episodes)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))

