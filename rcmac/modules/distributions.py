"""Numerically safe tanh-Gaussian helpers (reparameterised sampling and log-probabilities).

A tanh-Gaussian action is ``a = tanh(u)`` with ``u ~ N(loc, exp(log_std)^2)`` (diagonal).
Its density is

.. math::

    \\log p(a) = \\log \\mathcal{N}(u; \\mu, \\sigma) - \\sum_k \\log(1 - \\tanh^2 u_k),

and ``log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u))`` is exact and finite for every
``u``. Two ways to score an action:

* a *sample* is scored from its pre-tanh value ``u`` (:func:`tanh_normal_sample`,
  :func:`tanh_normal_log_prob_pre_tanh`): no ``atanh`` is ever taken, so a saturated sample
  (``tanh(u) == 1.0`` in floating point) still has a finite, exact log-probability;
* an *action from data* (the replay buffer, e.g. the others' actual actions for the prior's
  maximum likelihood) has no pre-tanh value, so :func:`tanh_normal_log_prob` inverts it with
  :func:`safe_atanh`, which clamps the action to ``[-(1 - eps), 1 - eps]`` (``eps = 1e-6``,
  i.e. ``|u| <= 7.25``) before ``atanh``. A buffer action of exactly +-1 (the env clips
  actions to [-1, 1]) is therefore scored as if it were ``+-(1 - 1e-6)``: finite, with a
  Jacobian term of about ``-13`` per saturated component, and no gradient with respect to
  the (data) action.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = [
    "ATANH_EPS",
    "TanhNormalSample",
    "normal_log_prob",
    "safe_atanh",
    "tanh_log_abs_det_jacobian",
    "tanh_normal_log_prob",
    "tanh_normal_log_prob_components",
    "tanh_normal_log_prob_pre_tanh",
    "tanh_normal_sample",
]

#: Actions from data are clamped to +-(1 - ATANH_EPS) before atanh.
ATANH_EPS = 1e-6
_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)
_LOG2 = math.log(2.0)


class TanhNormalSample(NamedTuple):
    """A reparameterised tanh-Gaussian draw.

    ``action = tanh(pre_tanh)``; ``log_prob`` is ``log p(action)`` summed over the last
    dimension, with a kept trailing singleton (shape ``[..., 1]``); ``loc`` and ``log_std``
    are the Gaussian's parameters (pre-tanh).
    """

    action: Tensor
    pre_tanh: Tensor
    log_prob: Tensor
    loc: Tensor
    log_std: Tensor


def _normal_log_prob_components(u: Tensor, loc: Tensor, log_std: Tensor) -> Tensor:
    z = (u - loc) * torch.exp(-log_std)
    return -0.5 * z.pow(2) - log_std - _LOG_SQRT_2PI


def _tanh_log_abs_det_jacobian_components(u: Tensor) -> Tensor:
    return 2.0 * (_LOG2 - u - F.softplus(-2.0 * u))


def normal_log_prob(u: Tensor, loc: Tensor, log_std: Tensor) -> Tensor:
    """Diagonal Gaussian log-density of ``u``, summed over the last dim (keepdim)."""
    return _normal_log_prob_components(u, loc, log_std).sum(-1, keepdim=True)


def tanh_log_abs_det_jacobian(u: Tensor) -> Tensor:
    """``sum_k log(1 - tanh(u_k)^2)`` computed stably from the pre-tanh value (keepdim)."""
    return _tanh_log_abs_det_jacobian_components(u).sum(-1, keepdim=True)


def tanh_normal_log_prob_components(u: Tensor, loc: Tensor, log_std: Tensor) -> Tensor:
    """``log p(tanh(u_k))`` of each action component alone (the diagonal tanh-Gaussian's
    factors, not summed: shape of ``u``), from the pre-tanh value ``u``; their sum over the
    last dimension is :func:`tanh_normal_log_prob_pre_tanh`."""
    return _normal_log_prob_components(u, loc, log_std) - _tanh_log_abs_det_jacobian_components(u)


def tanh_normal_log_prob_pre_tanh(u: Tensor, loc: Tensor, log_std: Tensor) -> Tensor:
    """``log p(tanh(u))`` for a tanh-Gaussian, from the pre-tanh value ``u`` (no atanh)."""
    return normal_log_prob(u, loc, log_std) - tanh_log_abs_det_jacobian(u)


def safe_atanh(action: Tensor, eps: float = ATANH_EPS) -> Tensor:
    """``atanh`` of an action clamped to ``[-(1 - eps), 1 - eps]`` (finite for +-1)."""
    bound = 1.0 - eps
    return torch.atanh(action.clamp(-bound, bound))


def tanh_normal_log_prob(
    action: Tensor, loc: Tensor, log_std: Tensor, eps: float = ATANH_EPS
) -> Tensor:
    """``log p(action)`` for an action given as data (clamped atanh, see module docstring)."""
    return tanh_normal_log_prob_pre_tanh(safe_atanh(action, eps), loc, log_std)


def tanh_normal_sample(
    loc: Tensor,
    log_std: Tensor,
    noise: Tensor | None = None,
    *,
    deterministic: bool = False,
) -> TanhNormalSample:
    """Reparameterised draw ``a = tanh(loc + exp(log_std) * noise)``, ``noise ~ N(0, I)``.

    Args:
        loc, log_std: Gaussian parameters (pre-tanh), same shape.
        noise: standard-normal noise of that shape; drawn with ``torch.randn`` if ``None``.
        deterministic: use ``noise = 0`` (the action ``tanh(loc)``, the distribution's mode
            in pre-tanh space); its ``log_prob`` is still the density at that point.
    """
    if deterministic:
        u = loc
    else:
        if noise is None:
            noise = torch.randn_like(loc)
        u = loc + torch.exp(log_std) * noise
    return TanhNormalSample(
        action=torch.tanh(u),
        pre_tanh=u,
        log_prob=tanh_normal_log_prob_pre_tanh(u, loc, log_std),
        loc=loc,
        log_std=log_std,
    )
