"""What every agent sees (paper eq. 22-23, SPEC 2.4), as pure tensor functions.

Layout of one agent's observation (fixed; documented in ``docs/game.md``):

* own eta, 8 features: ``x/X, y/Y, z/Z, sin psi, cos psi, u/v_max, w/w_max, r/(dpsi_max/dt)``;
* for every other agent j, 4 features ``sin phi_ij, cos phi_ij, d_p_ij/L, d_z_ij/Z`` with
  ``L = max(X, Y)``. A hunter's others are the other hunters in index order, then the
  evader; the evader's others are the hunters in index order;
* the evader only: the same 4 features towards the target T;
* last, the fraction of the episode's time already used, ``t / max_steps``.

The global ``"state"`` is every vehicle's scaled eta (8 features each, hunters in
index order, then the evader) followed by the time fraction.
"""

from __future__ import annotations

import torch

from rcmac.envs.physics import PSI, R, U, W, relative_coordinates

OWN_DIM = 8
REL_DIM = 4


def hunter_obs_dim(n_hunters: int) -> int:
    return OWN_DIM + REL_DIM * n_hunters + 1


def evader_obs_dim(n_hunters: int) -> int:
    return OWN_DIM + REL_DIM * n_hunters + REL_DIM + 1


def state_dim(n_hunters: int) -> int:
    return OWN_DIM * (n_hunters + 1) + 1


def others_index(n_agents: int, device=None) -> torch.Tensor:
    """``[n, n-1]``: for agent i, the indices of every other agent in order."""
    idx = torch.arange(n_agents, device=device)
    full = idx.expand(n_agents, n_agents)
    keep = ~torch.eye(n_agents, dtype=torch.bool, device=device)
    return full[keep].view(n_agents, n_agents - 1)


class Observer:
    """Precomputes the scales and indices once; ``__call__`` is loop-free."""

    def __init__(
        self,
        n_hunters: int,
        *,
        box: torch.Tensor,
        target: torch.Tensor,
        v_max: torch.Tensor,
        w_max: float,
        r_max: float,
        max_steps: int,
    ):
        self.n_hunters = n_hunters
        n = n_hunters + 1
        device = box.device
        self.others = others_index(n, device)  # [n, n-1]
        self.pos_scale = box
        self.len_scale = torch.maximum(box[0], box[1])
        self.z_scale = box[2]
        self.target = target
        self.inv_speed = torch.stack(
            (1.0 / v_max, torch.full_like(v_max, 1.0 / w_max), torch.full_like(v_max, 1.0 / r_max)),
            dim=-1,
        )  # [n, 3] scales for (u, w, r)
        self.max_steps = float(max_steps)

    def own_features(self, eta: torch.Tensor) -> torch.Tensor:
        """``[B, n, 7] -> [B, n, 8]`` scaled own eta (eq. 22)."""
        pos = eta[..., :3] / self.pos_scale
        psi = eta[..., PSI]
        speeds = torch.stack((eta[..., U], eta[..., W], eta[..., R]), dim=-1) * self.inv_speed
        return torch.cat((pos, torch.sin(psi).unsqueeze(-1), torch.cos(psi).unsqueeze(-1),
                          speeds), dim=-1)

    def relative_features(self, c: torch.Tensor) -> torch.Tensor:
        """``C = (phi, d_p, d_z) [..., 3] -> [..., 4]`` network features."""
        phi = c[..., 0]
        return torch.stack(
            (torch.sin(phi), torch.cos(phi), c[..., 1] / self.len_scale, c[..., 2] / self.z_scale),
            dim=-1,
        )

    def __call__(self, eta: torch.Tensor, steps: torch.Tensor):
        """Observations of both groups and the global state.

        Args:
            eta: ``[B, n_hunters + 1, 7]``, hunters first then the evader.
            steps: ``[B]`` steps already taken in each game.

        Returns:
            ``(hunter_obs [B, n_h, D_h], evader_obs [B, 1, D_e], state [B, D_s])``.
        """
        nh = self.n_hunters
        batch = eta.shape[:-2]
        pos = eta[..., :3]
        own = self.own_features(eta)  # [B, n, 8]
        c_all = relative_coordinates(pos.unsqueeze(-2), pos.unsqueeze(-3))  # [B, n, n, 3] eq. (23)
        rel = self.relative_features(c_all)  # [B, n, n, 4]
        rows = torch.arange(nh + 1, device=eta.device).unsqueeze(-1)
        rel_others = rel[..., rows, self.others, :]  # [B, n, n-1, 4]
        t_frac = (steps.to(eta.dtype) / self.max_steps).unsqueeze(-1)  # [B, 1]

        h_time = t_frac.unsqueeze(-2).expand(*batch, nh, 1)
        hunter_obs = torch.cat(
            (own[..., :nh, :], rel_others[..., :nh, :, :].flatten(-2), h_time), dim=-1
        )
        c_target = relative_coordinates(pos[..., nh, :], self.target)
        evader_obs = torch.cat(
            (own[..., nh, :], rel_others[..., nh, :, :].flatten(-2),
             self.relative_features(c_target), t_frac), dim=-1
        ).unsqueeze(-2)
        state = torch.cat((own.flatten(-2), t_frac), dim=-1)
        return hunter_obs, evader_obs, state
