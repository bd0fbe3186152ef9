"""The others' joint action ``a_-i``: its layout, how to build it, which slots are opponents.

Convention (used by every RCMAC module and loss in this package): the game's agents are
ordered group by group in the order of ``group_sizes`` (e.g. ``{"hunters": 4, "evader": 1}``
gives hunters 0..3, then the evader), and ``a_-i`` is the concatenation of the actions of
all agents except ``i`` in that order. For hunter 1 of 4 this is
``[a_hunter0, a_hunter2, a_hunter3, a_evader]``; for the evader it is the four hunters.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from tensordict import TensorDictBase
from torch import Tensor

__all__ = ["add_other_actions", "opponent_mask", "other_actions", "other_agent_index"]


def _offsets(group_sizes: Mapping[str, int], group: str) -> tuple[int, int, int]:
    if group not in group_sizes:
        raise KeyError(f"group {group!r} not in {list(group_sizes)}")
    start = 0
    for g, n in group_sizes.items():
        if g == group:
            return start, int(n), sum(int(v) for v in group_sizes.values())
        start += int(n)
    raise AssertionError  # pragma: no cover


def other_agent_index(group_sizes: Mapping[str, int], group: str) -> Tensor:
    """``[n_group, N - 1]`` global indices of the others, for each agent of ``group``."""
    start, n, total = _offsets(group_sizes, group)
    agent = torch.arange(start, start + n).unsqueeze(-1)  # [n, 1] global index of agent i
    slot = torch.arange(total - 1).unsqueeze(0)  # [1, N - 1]
    return slot + (slot >= agent).long()  # every index but i's, in order (no loop over agents)


def other_actions(
    actions: Mapping[str, Tensor], group: str, group_order: list[str] | None = None
) -> Tensor:
    """``a_-i`` for every agent of ``group``: ``[*B, n_group, (N - 1) * action_dim]``.

    Args:
        actions: each group's actions ``[*B, n_g, action_dim]`` (same ``*B`` and action_dim).
        group: the group whose agents' ``a_-i`` is wanted.
        group_order: the agents' group order; defaults to the order of ``actions``.
    """
    order = list(actions) if group_order is None else list(group_order)
    sizes = {g: actions[g].shape[-2] for g in order}
    joint = torch.cat([actions[g] for g in order], dim=-2)  # [*B, N, d]
    idx = other_agent_index(sizes, group).to(joint.device)  # [n, N-1]
    picked = joint[..., idx, :]  # [*B, n, N-1, d]
    return picked.flatten(-2)


def opponent_mask(group_sizes: Mapping[str, int], group: str, action_dim: int = 3) -> Tensor:
    """Boolean ``[n_group, (N - 1) * action_dim]``: ``True`` where ``a_-i`` holds an opponent.

    An opponent is an agent of another group. Pass it to
    :class:`~rcmac.objectives.RCMACLoss` as ``opponent_mask``.
    """
    _offsets(group_sizes, group)  # validates the group name
    owner = []
    for g, k in group_sizes.items():
        owner.extend([g] * int(k))
    owner_t = torch.tensor([o != group for o in owner])
    idx = other_agent_index(group_sizes, group)
    return owner_t[idx].repeat_interleave(int(action_dim), dim=-1)


def add_other_actions(
    tensordict: TensorDictBase,
    groups: list[str] | tuple[str, ...],
    *,
    action_key: str = "action",
    out_key: str = "other_action",
) -> TensorDictBase:
    """Write ``(G, out_key)`` = ``a_-i`` for every group ``G`` of a joint tensordict, in place.

    ``groups`` gives the agents' order (e.g. ``("hunters", "evader")``). Works on any batch
    shape, e.g. a collector's ``[num_envs, T]`` batch, before it goes to the replay buffer.
    """
    actions = {g: tensordict.get((g, action_key)) for g in groups}
    for g in groups:
        tensordict.set((g, out_key), other_actions(actions, g, list(groups)))
    return tensordict
