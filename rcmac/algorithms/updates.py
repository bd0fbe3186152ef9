"""The update's machinery: per-network gradient clipping and the Polyak step, each fused.

Both do what torch and torchrl do (``clip_grad_norm_`` per network, ``SoftUpdate.step``),
in a handful of fused ``torch._foreach_*`` operations for all networks at once instead of
one small kernel per tensor (tested against them in ``tests/test_updates.py``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import torch
from tensordict import TensorDictBase
from torchrl.objectives import SoftUpdate


class GradClipper:
    """Clip each network's gradient to its own norm limit, as ``clip_grad_norm_`` per
    network would. ``param_groups``: network name -> its parameters; ``limits``: name ->
    max norm (networks not named are measured, not clipped).

    Calling it returns every network's gradient norm before clipping, ``[networks]`` (in the
    order of ``param_groups``); the gradient-to-network index is built once per layout of
    the gradients (which parameters have one), not at every update.
    """

    def __init__(self, param_groups: Mapping[str, Sequence[torch.Tensor]],
                 limits: Mapping[str, float]):
        self.param_groups = {k: list(v) for k, v in param_groups.items()}
        self.limits = dict(limits)
        first = next((p for ps in self.param_groups.values() for p in ps), None)
        self.device = first.device if first is not None else torch.device("cpu")
        self._layout = None

    def __call__(self) -> torch.Tensor:
        names = list(self.param_groups)
        grads, owner = [], []
        for i, k in enumerate(names):
            for p in self.param_groups[k]:
                if p.grad is not None:
                    grads.append(p.grad)
                    owner.append(i)
        if not grads:
            return torch.zeros(len(names), device=self.device)
        per_tensor = torch.stack(torch._foreach_norm(grads))
        layout = (tuple(owner), per_tensor.device, per_tensor.dtype)
        if self._layout is None or self._layout[0] != layout:
            limit = torch.tensor([self.limits.get(k, math.inf) for k in names],
                                 device=per_tensor.device, dtype=per_tensor.dtype)
            self._layout = (layout, torch.tensor(owner, device=per_tensor.device), limit)
        _, owner_t, limit = self._layout
        norms = torch.zeros(len(names), device=per_tensor.device, dtype=per_tensor.dtype)
        norms = norms.index_add_(0, owner_t, per_tensor.square()).sqrt()
        if self.limits:
            coef = (limit / (norms + 1e-6)).clamp(max=1.0)  # as clip_grad_norm_
            torch._foreach_mul_(grads, list(coef[owner_t].unbind()))
        return norms


def clip_grad_norms_(param_groups: Mapping[str, Sequence[torch.Tensor]],
                     limits: Mapping[str, float]) -> torch.Tensor:
    """One call of :class:`GradClipper` (keep a clipper to reuse its index across updates)."""
    return GradClipper(param_groups, limits)()


class FusedSoftUpdate(SoftUpdate):
    """torchrl's ``SoftUpdate`` with the Polyak step ``target <- eps target + (1 - eps)
    source`` over every target tensor of the loss in one ``_foreach_lerp_``.

    The pairs of (target, source) tensors are read from the loss's ``target_<net>_params``
    and ``<net>_params`` and cached; a probe notices when the loss's tensors were replaced
    (e.g. by ``loss.to(...)``) and rebuilds them. A loss with no distinct target tensors
    falls back to ``SoftUpdate.step``.
    """

    def __init__(self, loss_module, *, eps: float | None = None, tau: float | None = None):
        super().__init__(loss_module, eps=eps, tau=tau)
        self._pairs = None

    def step(self) -> None:
        if self._pairs is None or not _pairs_current(self._pairs, self.loss_module):
            self._pairs = _target_pairs(self.loss_module)
        targets, sources, _ = self._pairs
        if not targets:
            super().step()
            return
        torch._foreach_lerp_(targets, sources, 1.0 - self.eps)


def _target_pairs(loss) -> tuple[list[torch.Tensor], list[torch.Tensor], tuple | None]:
    """``(targets, sources, probe)``: the leaves of each ``target_<net>_params`` of a torchrl
    loss and of its ``<net>_params``, key by key, where the two are distinct tensors;
    ``probe`` names the first target leaf (to tell when the loss's tensors were replaced)."""
    targets: list[torch.Tensor] = []
    sources: list[torch.Tensor] = []
    probe = None
    modules = getattr(loss, "_modules", {})
    for name, tgt in modules.items():  # (torchrl keeps real target copies as submodules)
        if not (name.startswith("target_") and name.endswith("_params")):
            continue
        src = modules.get(name.removeprefix("target_"))
        if not (isinstance(tgt, TensorDictBase) and isinstance(src, TensorDictBase)):
            continue
        t_flat, s_flat = tgt.flatten_keys("."), src.flatten_keys(".")
        for key, t in t_flat.items():
            s = s_flat.get(key, None)
            if s is None or t.data_ptr() == s.data_ptr() or t.requires_grad:
                continue
            if probe is None:
                probe = (name, key, t.data_ptr(), s.data_ptr())
            targets.append(t.data)
            sources.append(s.data)
    return targets, sources, probe


def _pairs_current(pairs, loss) -> bool:
    """Are the cached pairs still the loss's own tensors (one leaf checked)?"""
    probe = pairs[2]
    if probe is None:
        return True
    name, key, t_ptr, s_ptr = probe
    tgt = loss._modules.get(name)
    src = loss._modules.get(name.removeprefix("target_"))
    if tgt is None or src is None:
        return False
    nested = tuple(key.split("."))
    t, s = tgt.get(nested, None), src.get(nested, None)
    return t is not None and s is not None and (t.data_ptr(), s.data_ptr()) == (t_ptr, s_ptr)
