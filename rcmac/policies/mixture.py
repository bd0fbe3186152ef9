"""One group's policy drawn per game from several members (current learner, frozen
snapshots, scripted players), inside one batched env and one collector batch.

Every member with games acts in one call (a loop over members, never over games): on its
own games in large batches, on the whole batch in small ones; each game keeps the action of
its own member; games that start (``step_count == 0``) draw a
member anew from ``weights``. Member 0 is the group's own learner when it has one: keys
it writes beside the action (RCMAC's predicted ``â_-i``) are kept for every game. Each
step's root holds ``"<group>_member"`` (``[B]``, long): the member that played each game,
so that finished games can be told apart by who played them (the training games' results
per opponent, docs/training.md#opponents).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn


class MixturePolicy(TensorDictModuleBase):
    """``members[k]`` plays the games whose ``assignment`` is ``k``.

    Args:
        group: the group whose ``(group, "action")`` the members write.
        members: ``TensorDictModuleBase`` policies of that group.
        weights: the share of games each member plays, drawn per game at its start; or
            None to keep ``assignment`` as set (e.g. an evaluation panel, member per block).
        num_envs: games in the batch.
        generator: the random generator of the draws (a checkpoint keeps its state).
        subset_from: from this many games on, a member acts on its own games only (a
            copy of their rows); below it, on the whole batch. A member with no game
            does not act at all, so the cost grows with the members in play, not the
            members held (a pool of 10 snapshots, cross-play's columns).
    """

    def __init__(self, group: str, members: Sequence[TensorDictModuleBase], *,
                 num_envs: int, weights: Sequence[float] | None = None,
                 generator: torch.Generator | None = None, device=None,
                 subset_from: int = 256):
        super().__init__()
        if not members:
            raise ValueError("MixturePolicy needs at least one member")
        self.group = group
        self.members = nn.ModuleList(members)
        self.action_key = (group, "action")
        self.member_key = member_key(group)
        self.in_keys = list(dict.fromkeys(
            ["step_count", *[k for m in members for k in m.in_keys]]))
        self.out_keys = list(dict.fromkeys([*(k for m in members for k in m.out_keys),
                                            self.member_key]))
        self.generator = generator
        self.subset_from = int(subset_from)
        self.weights = None
        self.set_weights(weights)
        self.register_buffer("assignment",
                             torch.zeros(num_envs, dtype=torch.long, device=device))

    def set_weights(self, weights: Sequence[float] | None) -> None:
        """Shares of the members for the games that start from now on (None: keep)."""
        if weights is None:
            self.weights = None
            return
        w = torch.as_tensor([float(x) for x in weights], dtype=torch.float64)
        if w.numel() != len(self.members) or not bool(torch.isfinite(w).all()) or (w < 0).any() \
                or w.sum() <= 0:
            raise ValueError(f"MixturePolicy({self.group}): weights {list(weights)} must be "
                             f"{len(self.members)} finite shares >= 0, not all 0")
        self.weights = (w / w.sum()).float()

    def draw(self, games: torch.Tensor) -> None:
        """Draw a member for each game where ``games`` (``[B]`` bool) is true."""
        if self.weights is None or not bool(games.any()):
            return
        w = self.weights.to(self.assignment.device)
        if self.generator is not None and self.generator.device != w.device:
            w = w.to(self.generator.device)
        drawn = torch.multinomial(w, games.numel(), replacement=True,
                                  generator=self.generator).to(self.assignment.device)
        self.assignment = torch.where(games.to(self.assignment.device), drawn, self.assignment)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        steps = tensordict.get("step_count", None)
        if steps is not None:
            self.draw(steps.reshape(-1) == 0)
        if len(self.members) == 1:
            out = self.members[0](tensordict)
            out.set(self.member_key, self.assignment.clone().view(out.batch_size))
            return out
        first = self.members[0](tensordict)  # every game: its keys beside the action are kept
        action = first.get(self.action_key).clone()
        games = self.assignment
        counts = torch.bincount(games, minlength=len(self.members)).tolist()
        for k, member in enumerate(self.members):
            if k == 0 or counts[k] == 0:  # a member with no game this step does not act
                continue
            mine = games == k
            if counts[k] < games.numel() and games.numel() >= self.subset_from:
                action[mine] = member(tensordict[mine]).get(self.action_key)  # its games only
            else:  # (small batches: one call on all games costs less than a subset's copy)
                out = member(tensordict.clone(False)).get(self.action_key)
                action = torch.where(mine.view(-1, *([1] * (action.dim() - 1))), out, action)
        first.set(self.action_key, action)
        first.set(self.member_key, self.assignment.clone().view(first.batch_size))
        return first


def member_key(group: str) -> str:
    """The root key where a :class:`MixturePolicy` of ``group`` writes each game's member."""
    return f"{group}_member"
