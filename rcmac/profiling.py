"""Counting the arithmetic of an update, and the machine's own matrix-multiply rate.

:class:`MatmulFlops` counts the floating-point operations of every matrix product that runs
inside it (``mm``, ``addmm``, ``bmm``, ``baddbmm``: ``2 m n k`` each, from the operands'
shapes, forward and backward alike): for an MLP update that is its arithmetic, the
elementwise operations being a fraction of a percent at the widths used.
:func:`mlp_flops` is the same count written out for one pass of an MLP, and
:func:`matmul_rate` measures what a plain fp32 matrix product reaches on this machine and
thread count, the yardstick the benchmarks divide by.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import torch
from torch.utils._python_dispatch import TorchDispatchMode

__all__ = ["MatmulFlops", "matmul_rate", "mlp_flops"]

_aten = torch.ops.aten
_PRODUCTS = {_aten.mm: 0, _aten.bmm: 0, _aten.addmm: 1, _aten.baddbmm: 1}


class MatmulFlops(TorchDispatchMode):
    """``with MatmulFlops() as f: ...`` then ``f.flops``: the matrix-product FLOPs that ran.

    Each ``[.., m, k] @ [.., k, n]`` product counts ``2 m n k`` per batch member (one
    multiply and one add per term). Works on any device; counts what autograd runs too.
    """

    def __init__(self):
        super().__init__()
        self.flops = 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        out = func(*args, **(kwargs or {}))
        first = _PRODUCTS.get(func._overloadpacket)
        if first is not None:
            a, b = args[first], args[first + 1]
            self.flops += 2 * a.numel() * b.shape[-1]  # (batch x m x k) x n
        return out


def mlp_flops(dims: Sequence[int], rows: int, *, backward: bool = False,
              input_grad: bool = False) -> int:
    """Matrix-product FLOPs of one pass of an MLP with layer sizes ``dims`` on ``rows`` rows.

    Forward: ``2 rows sum_l d_l d_(l+1)``. ``backward=True`` adds the weight gradients (the
    same again) and the gradients of every layer's input except the first's (unless
    ``input_grad``, when the input itself needs a gradient).
    """
    layers = list(zip(dims[:-1], dims[1:], strict=True))
    fwd = sum(2 * rows * i * o for i, o in layers)
    if not backward:
        return fwd
    grad_in = sum(2 * rows * i * o for i, o in (layers if input_grad else layers[1:]))
    return 2 * fwd + grad_in


def matmul_rate(n: int = 1024, seconds: float = 1.0, device: str | torch.device = "cpu",
                dtype: torch.dtype = torch.float32) -> float:
    """FLOP/s of an ``n x n`` by ``n x n`` matrix product here (the best of a few rounds)."""
    a = torch.randn(n, n, device=device, dtype=dtype)
    b = torch.randn(n, n, device=device, dtype=dtype)
    sync = torch.cuda.synchronize if torch.device(device).type == "cuda" else (lambda: None)
    for _ in range(3):
        a @ b
    sync()
    best = 0.0
    for _ in range(3):
        count, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds / 3:
            a @ b
            count += 1
        sync()
        best = max(best, 2 * n ** 3 * count / (time.perf_counter() - start))
    return best
