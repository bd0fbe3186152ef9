"""What every agent sees (paper eq. 22-23, docs/game.md#observations), as pure tensor functions.

Layout of one agent's observation (fixed; documented in ``docs/game.md``):

* own eta, 8 features: ``x/X, y/Y, z/Z, sin psi, cos psi, u/v_max, w/w_max, r/(dpsi_max/dt)``;
* for every other agent j, 4 features ``sin phi_ij, cos phi_ij, d_p_ij/L, d_z_ij/Z`` with
  ``L = max(X, Y)``. A hunter's others are the other hunters in index order, then the
  evader; the evader's others are the hunters in index order;
* with ``observe_velocity``, for every other agent j in the same order, 3 more: its
  velocity relative to i, ``(v_j - v_i) / v_scale`` in world axes (``v_scale`` the fastest
  vehicle's v_max): what leading a moving target needs;
* with ``observe_turn_rate``, for every other agent j, 1 more: its turn rate
  ``r_j / (dpsi_max / dt)``, the heading change of its last step: where a turning vehicle
  will be a step later, which its velocity alone leaves open by the turn it can make;
* with ``near_field_radius`` R, for every other agent j, 1 more: ``min(d_ij, R) / R``, so
  that distances of a few metres (contact is 1 m) are not lost in ``d / 500 m``;
* with ``near_field_vector`` as well, 3 more: the vector i -> j as ``d_vec / max(|d|, R)``
  (metres / R within R, the unit direction beyond): where a near miss passes, above,
  below or beside, at the resolution contact needs;
* the evader only: the same 4 features towards the target T;
* with ``body_frame``, every bearing ``phi`` above is measured from the observer's heading
  (``phi - psi_i``) and the relative velocities are in its own horizontal axes (forward,
  left, up): the same information, turned so that steering towards j reads off one feature;
* last, the fraction of the episode's time already used, ``t / max_steps``.

The global ``"state"`` is every vehicle's scaled eta (8 features each, hunters in
index order, then the evader) followed by the time fraction; with ``state_relative``, then
each hunter's features of the evader as its own observation holds them (the per-other
block above, hunters in index order): the centralised critics resolve the last metres as
the actors do, where ``x / 500`` in the eta cannot tell a 1 m contact from a 3 m miss.
"""

from __future__ import annotations

import torch

from rcmac.envs.physics import PSI, R, U, W, world_velocity

OWN_DIM = 8
REL_DIM = 4


def per_other_dim(observe_velocity: bool = False, near_field: bool = False,
                  near_field_vector: bool = False, observe_turn_rate: bool = False) -> int:
    """Features per other agent: 4, plus 3 with the relative velocity, plus 1 with the turn
    rate, plus 1 near field, plus 3 with the near-field vector."""
    return (REL_DIM + 3 * bool(observe_velocity) + bool(observe_turn_rate) + bool(near_field)
            + 3 * bool(near_field_vector))


def hunter_obs_dim(n_hunters: int, per_other: int = REL_DIM) -> int:
    return OWN_DIM + per_other * n_hunters + 1


def evader_obs_dim(n_hunters: int, per_other: int = REL_DIM) -> int:
    return OWN_DIM + per_other * n_hunters + REL_DIM + 1


def state_dim(n_hunters: int, per_other: int = REL_DIM, relative: bool = False) -> int:
    return OWN_DIM * (n_hunters + 1) + 1 + (per_other * n_hunters if relative else 0)


def others_index(n_agents: int, device=None) -> torch.Tensor:
    """``[n, n-1]``: for agent i, the indices of every other agent in order."""
    idx = torch.arange(n_agents, device=device)
    full = idx.expand(n_agents, n_agents)
    keep = ~torch.eye(n_agents, dtype=torch.bool, device=device)
    return full[keep].view(n_agents, n_agents - 1)


class Observer:
    """Precomputes the scales and indices once; ``__call__`` is loop-free.

    Works in the physics layout (component first, games last) and returns
    feature-first tensors; the env transposes them to ``[B, n, D]`` at the edge.
    """

    def __init__(
        self,
        n_hunters: int,
        *,
        box: tuple[float, float, float],
        target: tuple[float, float, float],
        v_max: torch.Tensor,
        w_max: float,
        r_max: float,
        max_steps: int,
        observe_velocity: bool = False,
        near_field_radius: float | None = None,
        body_frame: bool = False,
        near_field_vector: bool = False,
        state_relative: bool = False,
        observe_turn_rate: bool = False,
    ):
        self.n_hunters = n_hunters
        self.state_relative = bool(state_relative)
        self.body_frame = bool(body_frame)
        self.near_field_vector = bool(near_field_vector) and near_field_radius is not None
        self.observe_velocity = bool(observe_velocity)
        self.observe_turn_rate = bool(observe_turn_rate)
        self.near_field_radius = None if near_field_radius is None else float(near_field_radius)
        self.per_other = per_other_dim(self.observe_velocity, self.near_field_radius is not None,
                                       self.near_field_vector, self.observe_turn_rate)
        self.inv_v_scale = 1.0 / float(v_max.max())
        n = n_hunters + 1
        device = v_max.device
        self.others = others_index(n, device).flatten()  # [n * (n-1)]
        self.box = tuple(float(b) for b in box)
        self.len_scale = max(self.box[0], self.box[1])
        self.target = tuple(float(t) for t in target)
        self.inv_v = (1.0 / v_max).unsqueeze(-1)  # [n, 1]
        self.inv_w = 1.0 / w_max
        self.inv_r = 1.0 / r_max
        self.max_steps = float(max_steps)

    def own_features(self, eta: torch.Tensor) -> torch.Tensor:
        """``[7, n, B] -> [8, n, B]`` scaled own eta (eq. 22)."""
        X, Y, Z = self.box
        psi = eta[PSI]
        return torch.stack((
            eta[0] / X, eta[1] / Y, eta[2] / Z, torch.sin(psi), torch.cos(psi),
            eta[U] * self.inv_v, eta[W] * self.inv_w, eta[R] * self.inv_r,
        ))

    def relative_features(self, dx, dy, dz) -> torch.Tensor:
        """The vector i -> j as ``(sin phi, cos phi, d_p / L, d_z / Z)`` (eq. 23).

        ``phi = atan2(dy, dx)``, so ``sin phi = dy / d_p`` and ``cos phi = dx / d_p``
        (``phi = 0`` when ``d_p = 0``, as atan2 gives).
        """
        d_p = torch.sqrt(dx * dx + dy * dy)
        safe = d_p > 0
        inv = 1.0 / torch.where(safe, d_p, 1.0)
        sin_phi = torch.where(safe, dy * inv, 0.0)
        cos_phi = torch.where(safe, dx * inv, 1.0)
        return torch.stack((sin_phi, cos_phi, d_p / self.len_scale, dz / self.box[2]))

    @staticmethod
    def to_body(x, y, cos_psi, sin_psi):
        """The horizontal world vector ``(x, y)`` in axes turned by heading psi (forward, left)."""
        return x * cos_psi + y * sin_psi, y * cos_psi - x * sin_psi

    def __call__(self, eta: torch.Tensor, steps: torch.Tensor):
        """Observations of both groups and the global state.

        Args:
            eta: ``[7, n_hunters + 1, B]``, hunters first then the evader.
            steps: ``[B]`` steps already taken in each game.

        Returns:
            ``(hunter_obs [D_h, n_h, B], evader_obs [D_e, 1, B], state [D_s, B])``.
        """
        nh = self.n_hunters
        n = nh + 1
        B = eta.shape[-1]
        own = self.own_features(eta)  # [8, n, B]
        pos = eta[:3]  # [3, n, B]
        others = pos.index_select(1, self.others).view(3, n, n - 1, B)
        d = others - pos.unsqueeze(2)  # [3, n, n-1, B]: vector i -> j
        cos_psi, sin_psi = torch.cos(eta[PSI]), torch.sin(eta[PSI])  # [n, B]
        if self.body_frame:
            dx, dy = self.to_body(d[0], d[1], cos_psi.unsqueeze(1), sin_psi.unsqueeze(1))
            rel = self.relative_features(dx, dy, d[2])  # [4, n, n-1, B]
        else:
            rel = self.relative_features(d[0], d[1], d[2])  # [4, n, n-1, B]
        extra = []
        if self.observe_velocity:
            vel = world_velocity(eta)  # [3, n, B]
            v_other = vel.index_select(1, self.others).view(3, n, n - 1, B)
            dv = v_other - vel.unsqueeze(2)  # [3, n, n-1, B]
            if self.body_frame:
                vx, vy = self.to_body(dv[0], dv[1], cos_psi.unsqueeze(1), sin_psi.unsqueeze(1))
                dv = torch.stack((vx, vy, dv[2]))
            extra.append(dv * self.inv_v_scale)
        if self.observe_turn_rate:  # (a rate about the vertical: the same in every frame)
            r_other = eta[R].index_select(0, self.others).view(1, n, n - 1, B)
            extra.append(r_other * self.inv_r)
        if self.near_field_radius is not None:
            dist = torch.linalg.vector_norm(d, dim=0, keepdim=True)
            extra.append(dist.clamp(max=self.near_field_radius) / self.near_field_radius)
            if self.near_field_vector:
                vec = torch.stack((dx, dy, d[2])) if self.body_frame else d
                extra.append(vec / dist.clamp(min=self.near_field_radius))
        if extra:
            rel = torch.cat((rel, *extra), dim=0)
        per = rel.shape[0]
        rel = rel.permute(2, 0, 1, 3).reshape(per * (n - 1), n, B)  # (j, feature) major
        t_frac = (steps.to(eta.dtype) / self.max_steps).unsqueeze(0)  # [1, B]

        hunter_obs = torch.cat(
            (own[:, :nh], rel[:, :nh], t_frac.unsqueeze(1).expand(1, nh, B)), dim=0
        )
        tx, ty, tz = self.target
        e = eta[:3, nh:]  # [3, 1, B]
        tdx, tdy = tx - e[0], ty - e[1]
        if self.body_frame:
            tdx, tdy = self.to_body(tdx, tdy, cos_psi[nh:], sin_psi[nh:])
        to_target = self.relative_features(tdx, tdy, tz - e[2])  # [4, 1, B]
        evader_obs = torch.cat((own[:, nh:], rel[:, nh:], to_target, t_frac.unsqueeze(1)), dim=0)
        state = [own.transpose(0, 1).reshape(OWN_DIM * n, B), t_frac]
        if self.state_relative:  # each hunter's block of the evader (its last other)
            state.append(rel[per * (n - 2):, :nh].transpose(0, 1).reshape(per * nh, B))
        return hunter_obs, evader_obs, torch.cat(state, dim=0)
