"""Who plays each side of each training game: the current learner, a pool of its past
snapshots, or scripted players, drawn per game (docs/training.md#opponents).

A group with a ``train.play.<group>`` entry plays through a :class:`MixturePolicy` whose
members are its current policy, the scripted players named there, and ``pool_size`` slots
that hold frozen copies of its policy, filled by :meth:`OpponentPool.snapshot`. A slot's
share is the pool's share split over the filled slots. The learners' replays keep every
game (the critics see the actions actually played, so off-policy learning is sound).

Every finished training game is credited to the member that played it
(:meth:`OpponentPool.record`): each member's win rate over its last ``window`` games is
logged, and with ``prioritize`` > 0 the scripted share is re-split towards the scripted
players that win most against the learners (prioritized opponent sampling, as in
AlphaStar's prioritized fictitious self-play, Vinyals et al. 2019).
"""

from __future__ import annotations

import copy
from collections import deque
from collections.abc import Mapping, Sequence

import torch
from tensordict.nn import TensorDictModuleBase

from rcmac.evaluation.metrics import Episode
from rcmac.policies import (
    SCRIPTED_POLICIES,
    JumpStart,
    MixturePolicy,
    scripted_player,
)


class GroupPlay:
    """One group's mixture: member 0 the current policy, then scripted, then pool slots."""

    def __init__(self, group: str, policy: TensorDictModuleBase, play, env, *,
                 pool_size: int, generator: torch.Generator):
        table = SCRIPTED_POLICIES[group]
        unknown = sorted(set(play.scripted) - set(table))
        if unknown:
            raise ValueError(f"train.play.{group}.scripted: unknown {unknown}; scripted "
                             f"{group} are {', '.join(sorted(table))}")
        self.group, self.play = group, play
        self.scripted = [n for n, w in play.scripted.items() if w > 0]
        self.slots = [copy.deepcopy(policy).requires_grad_(False)
                      for _ in range(pool_size if play.pool > 0 else 0)]
        self.filled = 0  # snapshots taken (the newest pool_size are in the slots)
        members = [policy, *(table[n].from_env(env) for n in self.scripted), *self.slots]
        self.policy = MixturePolicy(group, members, num_envs=env.num_envs,
                                    generator=generator, device=env.device)
        self.current = policy
        # member k's name (the pool's slots share one) and its last results (1 = it won)
        self.names = ["current", *self.scripted, *("pool" for _ in self.slots)]
        self.results = [deque(maxlen=play.window) for _ in self.names]
        self._reweigh()

    def scripted_shares(self) -> list[float]:
        """The scripted players' shares now: as configured, or with ``prioritize`` the
        scripted share re-split by configured share x (win rate)^prioritize, the win rate
        over each player's last ``window`` games with one win and one loss added (1/2 before
        any game)."""
        base = [float(self.play.scripted[s]) for s in self.scripted]
        if not self.play.prioritize or not base:
            return base
        wins = [(sum(r) + 1) / (len(r) + 2) for r in self.results[1:1 + len(base)]]
        weight = [b * w ** self.play.prioritize for b, w in zip(base, wins, strict=True)]
        return [sum(base) * w / sum(weight) for w in weight]

    def _reweigh(self) -> None:
        n = min(self.filled, len(self.slots))
        pool = [self.play.pool / n if i < n else 0.0 for i in range(len(self.slots))]
        current = self.play.current + (self.play.pool if n == 0 else 0.0)  # empty pool
        self.policy.set_weights([current, *self.scripted_shares(), *pool])

    def record(self, episodes: Sequence[Episode]) -> None:
        """Credit each finished game to the member of this group that played it: the
        hunters' member wins a capture, the evader's every other end."""
        member = f"{self.group}_member"
        for e in episodes:
            k = getattr(e, member)
            if k is None:
                continue
            self.results[k].append(int(e.captured == (self.group == "hunters")))
        if self.play.prioritize and episodes:
            self._reweigh()

    def metrics(self) -> dict[str, float]:
        """Each named member's win rate over its recent games and its share now."""
        out: dict[str, float] = {}
        weights = self.policy.weights.tolist()
        for name in dict.fromkeys(self.names):
            ks = [k for k, n in enumerate(self.names) if n == name]
            games = [x for k in ks for x in self.results[k]]
            if games:
                out[f"play/{self.group}/{name}_won"] = sum(games) / len(games)
            out[f"play/{self.group}/{name}_share"] = sum(weights[k] for k in ks)
        return out

    def snapshot(self) -> None:
        if not self.slots:
            return
        self.slots[self.filled % len(self.slots)].load_state_dict(self.current.state_dict())
        self.filled += 1
        self._reweigh()

    def state_dict(self) -> dict:
        return {"filled": self.filled, "assignment": self.policy.assignment.clone(),
                "slots": [s.state_dict() for s in self.slots],
                "results": [list(r) for r in self.results]}

    def load_state_dict(self, state: Mapping) -> None:
        self.filled = int(state["filled"])
        self.policy.assignment = state["assignment"].to(self.policy.assignment.device).clone()
        for slot, sd in zip(self.slots, state["slots"], strict=True):
            slot.load_state_dict(sd)
        for r, saved in zip(self.results, state.get("results", []), strict=False):
            r.clear()
            r.extend(saved)  # (checkpoints before results were kept: start empty)
        self._reweigh()


def jump_start(group: str, policy: TensorDictModuleBase, cfg, env,
               generator: torch.Generator) -> JumpStart:
    """``policy`` with a scripted guide for the first steps of each game (``cfg``: a
    :class:`~rcmac.training.config.JumpStartConfig`)."""
    guide = scripted_player(group, cfg.policy, f"train.jump_start.{group}.policy", env)
    return JumpStart(group, policy, guide, num_envs=env.num_envs,
                     horizon_max=cfg.steps, generator=generator, device=env.device)


class OpponentPool:
    """The mixtures of every group with a ``train.play`` entry, one generator for all."""

    def __init__(self, policies: Mapping[str, TensorDictModuleBase], play: Mapping, env, *,
                 pool_size: int, seed: int):
        unknown = sorted(set(play) - set(policies))
        if unknown:
            raise ValueError(f"train.play: unknown group(s) {unknown}; the groups are "
                             f"{', '.join(policies)}")
        self.generator = torch.Generator(device=env.device)
        self.generator.manual_seed(int(seed) + 7919)
        self.groups = {g: GroupPlay(g, policies[g], play[g], env, pool_size=pool_size,
                                    generator=self.generator) for g in play}

    def policy(self, group: str, default: TensorDictModuleBase) -> TensorDictModuleBase:
        return self.groups[group].policy if group in self.groups else default

    def snapshot(self) -> None:
        for g in self.groups.values():
            g.snapshot()

    def record(self, episodes: Sequence[Episode]) -> None:
        """Credit finished training games to the members that played them."""
        for g in self.groups.values():
            g.record(episodes)

    def metrics(self) -> dict[str, float]:
        return {k: v for g in self.groups.values() for k, v in g.metrics().items()}

    def state_dict(self) -> dict:
        return {"generator": self.generator.get_state(),
                "groups": {g: p.state_dict() for g, p in self.groups.items()}}

    def load_state_dict(self, state: Mapping) -> None:
        self.generator.set_state(state["generator"])
        for g, p in self.groups.items():
            p.load_state_dict(state["groups"][g])

