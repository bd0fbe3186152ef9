"""From collected batches to each group's transitions and replay buffer (Algorithm 1, D^i).

For group G, a transition holds per agent ``o_i``, ``a_i``, the others' actual joint
action ``a_-i`` (``other_action``, laid out as in :mod:`rcmac.modules.joint`), any
extra keys the group's policy wrote (RCMAC's predicted ``â_-i``), the global state,
and under ``"next"`` the reward, ``terminated``, ``o'_i`` and ``s'``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler

from rcmac.modules import other_actions

GROUP_ORDER = ("hunters", "evader")


def group_transitions(batch: TensorDictBase, group: str,
                      extra_keys: tuple[str, ...] = ()) -> TensorDict:
    """Flatten a ``[num_envs, T]`` collector batch into ``[num_envs * T]`` transitions of ``group``."""
    actions = {g: batch.get((g, "action")) for g in GROUP_ORDER}
    per_agent = {
        "observation": batch.get((group, "observation")),
        "action": actions[group],
        "other_action": other_actions(actions, group, list(GROUP_ORDER)),
    }
    for k in extra_keys:
        v = batch.get((group, k), None)
        if v is not None:
            per_agent[k] = v
    nxt = batch.get("next")
    n = per_agent["action"].shape[-2]
    bs = batch.batch_size
    td = TensorDict(
        {
            group: TensorDict(per_agent, [*bs, n]),
            "state": batch.get("state"),
            "next": TensorDict({
                group: TensorDict({
                    "observation": nxt.get((group, "observation")),
                    "reward": nxt.get((group, "reward")),
                    "terminated": nxt.get((group, "terminated")),
                }, [*bs, n]),
                "state": nxt.get("state"),
            }, bs),
        },
        bs,
    )
    return td.reshape(-1)


def make_buffer(capacity: int, batch_size: int, device: torch.device | str = "cpu",
                generator: torch.Generator | None = None) -> TensorDictReplayBuffer:
    """A uniform replay buffer whose storage is allocated once, at the first write."""
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(int(capacity), device=device),
        sampler=RandomSampler(),
        batch_size=int(batch_size),
        generator=generator,
    )
