"""Per-agent MLPs evaluated in one batched matmul (no Python loop over agents or critics).

:class:`AgentMLP` maps ``[*B, n_agents, in_dim]`` to ``[*B, n_agents, out_dim]``, or to
``[ensemble_size, *B, n_agents, out_dim]`` for an ensemble (e.g. twin critics). Two ways to
hold the parameters:

* ``share_params=True``: one network for the whole group; a one-hot agent id is appended
  to every agent's input (``agent_id=True`` by default when sharing, so agents may still
  behave differently). The agents are folded into the batch.
* ``share_params=False``: one network per agent, stored stacked (``weight`` has shape
  ``[members, in, out]``) and run with one :func:`torch.baddbmm` per layer.

Ensemble members (``ensemble_size``) are stacked the same way, so twin critics of a group
are a single module and a single call. In every case agent ``i``'s output depends only on
agent ``i``'s input row.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import torch
from torch import Tensor, nn

__all__ = ["AgentMLP", "EnsembleLinear", "make_activation"]

_ACTIVATIONS: dict[str, type[nn.Module]] = {
    "relu": nn.ReLU,
    "tanh": nn.Tanh,
    "elu": nn.ELU,
    "silu": nn.SiLU,
    "gelu": nn.GELU,
    "leaky_relu": nn.LeakyReLU,
    "mish": nn.Mish,
}


def make_activation(activation: str | type[nn.Module] | Callable[[], nn.Module]) -> nn.Module:
    """An activation module from a name (``"relu"``, ``"tanh"``, ...) or a class/factory."""
    if isinstance(activation, str):
        try:
            return _ACTIVATIONS[activation.lower()]()
        except KeyError:
            raise ValueError(
                f"unknown activation {activation!r}; known: {sorted(_ACTIVATIONS)}"
            ) from None
    return activation()


class EnsembleLinear(nn.Module):
    """``members`` independent linear maps applied to ``[members, M, in_features]``.

    Each member is initialised like :class:`torch.nn.Linear` (uniform in
    ``+-1/sqrt(in_features)``), independently.
    """

    def __init__(self, members: int, in_features: int, out_features: int):
        super().__init__()
        self.members = int(members)
        self.in_features = int(in_features)
        self.out_features = int(out_features)
        self.weight = nn.Parameter(torch.empty(self.members, self.in_features, self.out_features))
        self.bias = nn.Parameter(torch.empty(self.members, 1, self.out_features))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        bound = 1.0 / math.sqrt(self.in_features) if self.in_features > 0 else 0.0
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: Tensor) -> Tensor:
        return torch.baddbmm(self.bias, x, self.weight)

    def extra_repr(self) -> str:
        return f"members={self.members}, in_features={self.in_features}, out_features={self.out_features}"


class AgentMLP(nn.Module):
    """An MLP per agent (or shared with a one-hot agent id), optionally an ensemble of them.

    Args:
        in_dim: input features per agent (before the optional agent id).
        out_dim: output features per agent.
        n_agents: number of agents (size of the agent dimension, the second-to-last of the input).
        share_params: one network for all agents (``True``) or one per agent (``False``).
        ensemble_size: if given, that many independent networks (per agent when not shared);
            the output then gets a leading ensemble dimension.
        num_cells: hidden widths, e.g. ``(256, 256)``; ``()`` gives a linear map.
        activation: name or class of the hidden activation.
        agent_id: append a one-hot agent id to the input; defaults to ``share_params and
            n_agents > 1``.

    Shapes: ``[*B, n_agents, in_dim] -> [*B, n_agents, out_dim]`` or
    ``[ensemble_size, *B, n_agents, out_dim]``.
    """

    def __init__(
        self,
        in_dim: int,
        out_dim: int,
        n_agents: int,
        *,
        share_params: bool = False,
        ensemble_size: int | None = None,
        num_cells: Sequence[int] = (256, 256),
        activation: str | type[nn.Module] = "relu",
        agent_id: bool | None = None,
    ):
        super().__init__()
        if n_agents < 1:
            raise ValueError(f"n_agents={n_agents}: must be >= 1")
        if ensemble_size is not None and ensemble_size < 1:
            raise ValueError(f"ensemble_size={ensemble_size}: must be >= 1 or None")
        self.in_dim = int(in_dim)
        self.out_dim = int(out_dim)
        self.n_agents = int(n_agents)
        self.share_params = bool(share_params)
        self.ensemble_size = ensemble_size
        self.agent_id = (self.share_params and self.n_agents > 1) if agent_id is None else bool(agent_id)
        self.num_cells = tuple(int(c) for c in num_cells)
        self._ens = 1 if ensemble_size is None else int(ensemble_size)
        members = self._ens * (1 if self.share_params else self.n_agents)
        dims = [self.in_dim + (self.n_agents if self.agent_id else 0), *self.num_cells, self.out_dim]
        self.layers = nn.ModuleList(
            EnsembleLinear(members, d_in, d_out) for d_in, d_out in zip(dims[:-1], dims[1:], strict=True)
        )
        self.activations = nn.ModuleList(make_activation(activation) for _ in self.num_cells)

    def forward(self, x: Tensor, weights: Sequence[tuple[Tensor, Tensor]] | None = None,
                shared: Tensor | None = None) -> Tensor:
        """Run the MLP on ``x`` ``[*B, n_agents, d]``.

        ``weights``: optional ``(weight, bias)`` per layer, shaped as this module's own, to
        run instead of them (a loss's detached or target copies, without reparametrising
        the module). ``shared``: an input common to every agent of a row, ``[*B, d_s]``
        (e.g. the global state), taken as the *first* ``d_s`` input features of every
        agent (``d_s + d == in_dim``); with shared parameters its first-layer product is
        computed once per row instead of once per agent.
        """
        d_s = 0 if shared is None else shared.shape[-1]
        if x.ndim < 2 or x.shape[-2] != self.n_agents or x.shape[-1] + d_s != self.in_dim:
            got = tuple(x.shape) if shared is None else f"{tuple(x.shape)} + shared {d_s}"
            raise ValueError(
                f"AgentMLP expects input [..., n_agents={self.n_agents}, in_dim={self.in_dim}], "
                f"got {got}"
            )
        layers = weights if weights is not None else [(m.weight, m.bias) for m in self.layers]
        if self.share_params:
            out = self._forward_shared(x, layers, shared)
        else:
            if shared is not None:
                shared = shared.unsqueeze(-2).expand(*x.shape[:-1], d_s)
                x = torch.cat((shared, x), dim=-1)
            out = self._forward_separate(x, layers)
        return out if self.ensemble_size is not None else out.squeeze(0)

    def _hidden(self, h: Tensor, layers, first: int) -> Tensor:
        for i in range(first, len(layers)):
            if i > 0:
                h = self.activations[i - 1](h)
            h = torch.baddbmm(layers[i][1], h, layers[i][0])
        return h

    def _forward_shared(self, x: Tensor, layers, shared: Tensor | None) -> Tensor:
        """One network over all ``B * n`` agent rows. The first layer's product is split by
        input: the agent's own features on every agent row, the one-hot id as a row of the
        weight added per agent (no concatenated identity), the shared input once per row."""
        batch, n, E = x.shape[:-2], self.n_agents, self._ens
        rows, d_x = math.prod(batch), x.shape[-1]  # (not numel(): keeps a traced batch symbolic)
        w0, b0 = layers[0]
        d_s = 0 if shared is None else shared.shape[-1]
        h = torch.baddbmm(b0, x.reshape(1, rows * n, d_x).expand(E, -1, -1),
                          w0[:, d_s:d_s + d_x])  # [E, B*n, h]
        if shared is not None or self.agent_id:
            h = h.view(E, rows, n, w0.shape[-1])
            if self.agent_id:
                h = h + w0[:, d_s + d_x:].unsqueeze(1)  # id rows of W: [E, 1, n, h]
            if shared is not None:
                shared = shared.expand(*batch, d_s)  # (a broadcastable batch)
                hs = torch.bmm(shared.reshape(1, rows, d_s).expand(E, -1, -1), w0[:, :d_s])
                h = h + hs.unsqueeze(2)  # [E, B, 1, h], once per row
            h = h.reshape(E, rows * n, w0.shape[-1])
        return self._hidden(h, layers, 1).reshape(E, *batch, n, self.out_dim)

    def _forward_separate(self, x: Tensor, layers) -> Tensor:
        batch, n, E = x.shape[:-2], self.n_agents, self._ens
        if self.agent_id:
            eye = torch.eye(n, dtype=x.dtype, device=x.device).expand(*batch, n, n)
            x = torch.cat((x, eye), dim=-1)
        d = x.shape[-1]
        h = x.reshape(-1, n, d).transpose(0, 1)  # [n, B, d]
        h = h.unsqueeze(0).expand(E, n, -1, d).reshape(E * n, -1, d)  # [E*n, B, d]
        h = self._hidden(h, layers, 0)
        return h.reshape(E, n, -1, self.out_dim).transpose(1, 2).reshape(E, *batch, n, self.out_dim)
