"""From collected batches to each group's transitions and replay buffer (Algorithm 1, D^i).

For group G, a transition holds per agent ``o_i``, ``a_i``, the others' actual joint
action ``a_-i`` (``other_action``, laid out as in :mod:`rcmac.modules.joint`), any
extra keys the group's policy wrote (RCMAC's predicted ``â_-i``), the global state,
and under ``"next"`` the reward, ``done``, ``terminated``, ``o'_i`` and ``s'``.
:class:`NextOtherAction` adds the others' actual next joint action ``a'_-i`` for the
learners whose critic targets need it (MASAC); :class:`NStepReturn` makes the transitions
n-step ones for learners with ``n_step > 1``.
"""

from __future__ import annotations

from collections import OrderedDict

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler

from rcmac.envs.groups import GROUPS
from rcmac.modules import other_actions


def group_transitions(batch: TensorDictBase, group: str, extra_keys: tuple[str, ...] = (),
                      flatten: bool = True) -> TensorDict:
    """A ``[num_envs, T]`` collector batch as ``[num_envs * T]`` transitions of ``group``
    (``flatten=False``: kept ``[num_envs, T]``)."""
    actions = {g: batch.get((g, "action")) for g in GROUPS}
    per_agent = {
        "observation": batch.get((group, "observation")),
        "action": actions[group],
        "other_action": other_actions(actions, group, list(GROUPS)),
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
                    "done": nxt.get((group, "done")),
                }, [*bs, n]),
                "state": nxt.get("state"),
                "done": nxt.get("done"),
            }, bs),
        },
        bs,
    )
    return td.reshape(-1) if flatten else td


class _HeldSteps:
    """A transform over consecutive collector batches that holds the last steps of each batch
    back for the next call; the held steps are part of a checkpoint."""

    _held: TensorDict | None

    def state_dict(self) -> TensorDict | None:
        """The steps held back for the next call."""
        return None if self._held is None else self._held.clone()

    def load_state_dict(self, held: TensorDict | None) -> None:
        self._held = None if held is None else held.clone()


class NextOtherAction(_HeldSteps):
    """Adds ``("next", group, "other_action")``, the others' actual ``a'_-i``, to transitions.

    The collector's batches are ``[num_envs, T]`` runs of consecutive steps, each game's next
    batch continuing where the last ended; the next action of a batch's last step is the
    first action of the following batch. So each call holds back the last step and returns
    the previous batch's held step with the ``T - 1`` others: the replay gets every
    transition, one batch late for the last step. At the end of a game (``("next", "done")``)
    there is no next action in the same game; the last one is repeated, and never used:
    every game end, the timeout included, is terminal (the env sets ``terminated``; time is
    part of every observation, docs/game.md#outcomes), so the target does not bootstrap.
    """

    def __init__(self, group: str):
        self.group = group
        self._held: TensorDict | None = None

    def __call__(self, td: TensorDict, flatten: bool = True) -> TensorDict:
        """``td``: ``[num_envs, T]`` transitions from :func:`group_transitions` (``flatten=False``);
        returns them flattened (``flatten=False``: ``[num_envs, T]``) with the next actions,
        the last step held for the next call."""
        g = self.group
        other = td.get((g, "other_action"))
        if self._held is not None:
            td = torch.cat([self._held, td], dim=1)
            other = td.get((g, "other_action"))
        nxt = torch.cat([other[:, 1:], other[:, -1:]], dim=1)  # last column: a placeholder
        ended = td.get(("next", "done")).reshape(*td.batch_size, 1, 1)
        td.set(("next", g, "other_action"), torch.where(ended, other, nxt))
        self._held = td[:, -1:].exclude(("next", g, "other_action"))
        return td[:, :-1].reshape(-1) if flatten else td[:, :-1]


class NStepReturn(_HeldSteps):
    """Makes each transition an ``n``-step one (docs/training.md#n-step): the reward becomes
    ``sum_{k<n} gamma^k r_{t+k}`` and ``"next"`` (observation, state, done, terminated and,
    where present, the others' next action) that of step ``t+n-1``; a game that ends
    before ``n`` steps stops the sum at its last step and takes that step's ``"next"``.
    Every game end is terminal (docs/game.md#outcomes), so a transition that bootstraps has
    exactly ``n`` steps and its learner discounts the bootstrap by ``gamma^n``.

    As :class:`NextOtherAction`, each call holds back the batch's last ``n - 1`` steps, whose
    sums need the next batch's rewards, and returns them with the next call: the replay gets
    every transition, ``n - 1`` steps late. The intermediate steps' entropy (and RCMAC's
    log-ratio) terms are left out of the sum, as n-step SAC implementations do.
    """

    def __init__(self, group: str, n: int, gamma: float):
        if n < 1:
            raise ValueError(f"n_step={n}: must be >= 1")
        self.group, self.n, self.gamma = group, int(n), float(gamma)
        self._held: TensorDict | None = None

    def __call__(self, td: TensorDict) -> TensorDict:
        """``td``: ``[num_envs, T]`` consecutive transitions; returns ``[num_envs, M]`` n-step
        ones (``M = T`` once ``n - 1`` steps are held)."""
        if self._held is not None:
            td = torch.cat([self._held, td], dim=1)
        length, n = td.shape[1], self.n
        m = max(length - n + 1, 0)
        self._held = td[:, m:].clone() if n > 1 else None
        out = td[:, :m].clone()
        if n == 1 or m == 0:
            return out
        g = self.group
        reward = td.get(("next", g, "reward"))
        done = td.get(("next", "done"))  # [E, L, 1]: the game ended at this step
        nxt = td.get("next")
        total = torch.zeros_like(reward[:, :m])
        alive = torch.ones_like(done[:, :m])
        chosen = torch.zeros_like(done[:, :m])
        last = out.get("next")
        for k in range(n):
            r_k, d_k = reward[:, k:k + m], done[:, k:k + m]
            total = total + torch.where(_expand(alive, r_k), self.gamma ** k * r_k,
                                        torch.zeros_like(r_k))
            pick = ~chosen & (d_k | (k == n - 1))  # this step's "next" is the transition's
            last = last.apply(lambda a, b, p=pick: torch.where(_expand(p, a), b, a),
                              nxt[:, k:k + m])
            chosen = chosen | pick
            alive = alive & ~d_k
        last.set((g, "reward"), total)
        out.set("next", last)
        return out


def _expand(mask: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    """``mask`` ``[E, M, 1]`` broadcast to ``like`` ``[E, M, ...]``."""
    mask = mask.reshape(*mask.shape[:2], *([1] * (like.dim() - 2)))
    return mask.expand_as(like)


def sample_newest(buffer: TensorDictReplayBuffer, window: int, n: int) -> TensorDictBase:
    """``n`` uniform draws from the newest ``window`` transitions of ``buffer`` (all of them
    while it holds fewer), oldest overwritten first as the buffer wraps. The trainer hands
    this, bound to a group's buffer, to learners that set ``needs_newest`` (RCMAC's prior,
    docs/algorithm.md)."""
    size = len(buffer)
    k = min(size, window)
    capacity = len(buffer.storage) if size < buffer.storage.max_size else buffer.storage.max_size
    back = torch.randint(k, (n,), device=buffer.storage.device)
    newest = (buffer.write_count - 1 - back) % capacity
    return buffer.storage[newest]


def make_buffer(capacity: int, batch_size: int, device: torch.device | str = "cpu",
                generator: torch.Generator | None = None) -> TensorDictReplayBuffer:
    """A uniform replay buffer whose storage is allocated once, at the first write."""
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(int(capacity), device=device),
        sampler=RandomSampler(),
        batch_size=int(batch_size),
        generator=generator,
    )


def _resized(rows: dict, size: int, copy, device=None) -> OrderedDict:
    """A storage's flat state_dict with every tensor's first dimension made ``size`` by
    ``copy(tensor)``; the TensorDict metadata (batch sizes, device) that torchrl keeps on
    the OrderedDict follows, or the storage would come back without its batch size."""
    out = OrderedDict((k, copy(v) if torch.is_tensor(v) else v) for k, v in rows.items())
    meta = getattr(rows, "_metadata", None)
    if meta is not None:
        out._metadata = OrderedDict(
            (k, {**m, "batch_size": torch.Size([size, *m["batch_size"][1:]]),
                 **({"device": torch.device(device)} if device is not None
                    and m.get("device") is not None else {})})
            if isinstance(m, dict) and len(m.get("batch_size", ())) else (k, m)
            for k, m in meta.items())
    return out


def buffer_state(buffer: TensorDictReplayBuffer) -> dict:
    """``buffer``'s state_dict holding only the stored transitions, not the whole capacity.

    The storage keeps its first ``len(buffer)`` rows (cloned, so that the saved file holds
    no more than those); the write position (the writer's cursor and write count) and the
    sampler are kept as they are, so :func:`load_buffer_state` puts back a buffer that
    samples and writes exactly as this one. A full buffer is saved whole."""
    state = buffer.state_dict()
    storage = state.get("_storage", {})
    rows = storage.get("_storage")
    size = int(storage.get("_len", 0))
    if isinstance(rows, dict) and rows and size < buffer.storage.max_size:
        kept = _resized(rows, size, lambda v: v[:size].clone())
        state = {**state, "_storage": {**storage, "_storage": kept}}
    return state


def load_buffer_state(buffer: TensorDictReplayBuffer, state: dict,
                      device: torch.device | str = "cpu") -> None:
    """Puts back a state from :func:`buffer_state` (or a full ``state_dict()``, as older
    checkpoints hold): the stored rows are copied into a storage of the buffer's full
    capacity on ``device``, so that writing continues in place."""
    storage = state.get("_storage", {})
    rows = storage.get("_storage")
    if isinstance(rows, dict) and rows:
        capacity = buffer.storage.max_size

        def full(v: torch.Tensor) -> torch.Tensor:
            if v.shape[0] > capacity:
                raise ValueError(f"the replay holds {v.shape[0]} rows, more than this run's "
                                 f"train.buffer_size={capacity}")
            if v.shape[0] == capacity:
                return v.to(device)
            t = torch.zeros((capacity, *v.shape[1:]), dtype=v.dtype, device=device)
            t[:v.shape[0]] = v
            return t

        state = {**state, "_storage": {**storage, "_storage": _resized(rows, capacity, full,
                                                                        device)}}
    buffer.load_state_dict(state)
