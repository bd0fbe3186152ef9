"""``AUVHuntEnv``: the batched 3-D multi-AUV hunting game as a TorchRL ``EnvBase``.

One instance simulates ``num_envs`` independent games as tensors on one device.
Physics, rules, rewards and observations live in pure tensor modules
(:mod:`~rcmac.envs.physics`, :mod:`~rcmac.envs.rules`, :mod:`~rcmac.envs.rewards`,
:mod:`~rcmac.envs.observations`); this class only holds the state and speaks
TorchRL.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from rcmac.envs.groups import EVADER, GROUPS, HUNTERS
from rcmac.envs.observations import Observer, evader_obs_dim, hunter_obs_dim, state_dim
from rcmac.envs.params import GameParams, RewardParams
from rcmac.envs.physics import (
    ETA_DIM,
    PSI,
    U,
    W,
    distance,
    heading_towards,
    kinematics_step,
    world_velocity,
    wrap_angle,
)
from rcmac.envs.rewards import RewardFunction
from rcmac.envs.rules import (
    Outcome,
    capture_flags,
    decide_outcome,
    hunter_collisions,
    hunter_pairs,
    step_geometry,
)
from rcmac.envs.scenarios import Scenario, get_scenario
from rcmac.envs.shield import shield_actions
from rcmac.envs.steering import VehicleLimits

_GAME_FIELDS = {f.name for f in dataclasses.fields(GameParams)}
_SCENARIO_FIELDS = {f.name for f in dataclasses.fields(Scenario)} - {"name", "n_hunters"}
_REWARD_FIELDS = {f.name for f in dataclasses.fields(RewardParams)}


def _as_dataclass(cls, value, what: str):
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = set(value) - fields
        if unknown:
            raise ValueError(
                f"unknown {what} parameter(s) {sorted(unknown)}; allowed: {sorted(fields)}"
            )
        return cls(**value)
    raise TypeError(f"{what} must be a {cls.__name__} or a mapping, got {type(value).__name__}")


class AUVHuntEnv(EnvBase):
    """Hunters chase one evader in a 3-D box (the paper's game, docs/game.md).

    Args:
        scenario: ``"A"``, ``"B"``, ``"C"``, ``"random"`` or a :class:`Scenario`.
        num_envs: number of games simulated at once (the env's batch size).
        device: torch device of every tensor.
        n_hunters: number of hunters, only for ``scenario="random"``.
        game: :class:`GameParams` or a mapping of its fields.
        reward: :class:`RewardParams` or a mapping of its fields.
        seed: optional seed for the env's own generator (start jitter, random starts).
        compile_step: run the step's tensor maths through ``torch.compile`` (fused kernels;
            several times faster for large ``num_envs``, costs a compilation on first use).
        **overrides: any field of :class:`GameParams` (e.g. ``max_steps=200``,
            ``capture_rule="contact"``) or of :class:`Scenario` (e.g. ``start_jitter=5``).

    Keys (``G`` in ``"hunters"``, ``"evader"``):
        ``(G, "observation")``, ``(G, "eta")`` (physical state x, y, z, psi, u, w, r),
        ``(G, "action")`` in [-1, 1]^3, ``(G, "reward")``, ``(G, "done")``,
        ``(G, "terminated")``; root ``"state"``, ``"done"``, ``"terminated"``,
        ``"truncated"``, and the info keys ``"outcome"`` (:class:`Outcome` codes),
        ``"nearest_distance"``, ``"capture_centroid"``, ``"capture_ring"``,
        ``"capture_contact"``, ``"shielded"`` (the separation shield changed some hunter's
        action this step, ``game.shield_radius``), ``"step_count"``.
    """

    _supports_set_state = True
    batch_locked = True

    def __init__(
        self,
        scenario: str | Scenario = "A",
        num_envs: int = 1,
        device: str | torch.device = "cpu",
        *,
        n_hunters: int | None = None,
        game: GameParams | Mapping[str, Any] | None = None,
        reward: RewardParams | Mapping[str, Any] | None = None,
        seed: int | None = None,
        compile_step: bool = False,
        **overrides,
    ):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs={num_envs}: must be >= 1")
        game_over = {k: v for k, v in overrides.items() if k in _GAME_FIELDS}
        scen_over = {k: v for k, v in overrides.items() if k in _SCENARIO_FIELDS}
        unknown = set(overrides) - set(game_over) - set(scen_over)
        if unknown:
            raise TypeError(
                f"AUVHuntEnv got unknown parameter(s) {sorted(unknown)}; game parameters: "
                f"{sorted(_GAME_FIELDS)}; scenario parameters: {sorted(_SCENARIO_FIELDS)}"
            )
        game = _as_dataclass(GameParams, game, "game")
        if game_over:
            game = dataclasses.replace(game, **game_over)
        if isinstance(scenario, Scenario):
            scen = dataclasses.replace(scenario, **scen_over) if scen_over else scenario
            if n_hunters is not None and n_hunters != scen.n_hunters:
                raise ValueError(f"n_hunters={n_hunters} contradicts the scenario's {scen.n_hunters}")
        else:
            scen = get_scenario(scenario, n_hunters=n_hunters, **scen_over)
        self.game = game
        self.scenario = scen
        self.reward_params = _as_dataclass(RewardParams, reward, "reward")
        self.reward_fn = RewardFunction(self.reward_params)
        self.num_envs = int(num_envs)
        self.n_hunters = scen.n_hunters
        super().__init__(device=device, batch_size=torch.Size([self.num_envs]))

        dev = self.device
        f = torch.get_default_dtype()
        nh = self.n_hunters
        self._box = tuple(float(b) for b in game.box)
        self._target = torch.tensor(game.target, device=dev, dtype=f).view(3, 1, 1)
        self._action_scale = (float(game.du_max), float(game.dw_max), float(game.dpsi_max))
        self._v_max = torch.tensor([scen.hunter_v_max] * nh + [scen.evader_v_max],
                                   device=dev, dtype=f)
        self._v_max_col = self._v_max.unsqueeze(-1)  # [n, 1]: broadcasts over games
        self._evader_start = torch.tensor(scen.evader_start, device=dev, dtype=f)
        self._hunter_starts = (
            torch.tensor(scen.hunter_starts, device=dev, dtype=f)
            if scen.hunter_starts is not None else None
        )
        box_t = torch.tensor(self._box, device=dev, dtype=f)
        starts = [("evader_start", self._evader_start)]
        if self._hunter_starts is not None:
            starts.append(("hunter_starts", self._hunter_starts))
        for name, p in starts:
            if ((p < 0) | (p > box_t)).any():
                raise ValueError(f"scenario {scen.name}: {name} {p.tolist()} lies outside the box "
                                 f"{list(game.box)}")
        self._pairs = hunter_pairs(nh, dev)
        self._hunter_limits = VehicleLimits.from_game(game, scen.hunter_v_max)
        self._observer = Observer(
            nh, box=self._box, target=tuple(game.target), v_max=self._v_max,
            w_max=game.w_max, r_max=game.dpsi_max / game.dt, max_steps=game.max_steps,
            observe_velocity=game.observe_velocity, near_field_radius=game.near_field_radius,
            body_frame=game.body_frame, near_field_vector=game.near_field_vector,
            state_relative=game.state_relative, observe_turn_rate=game.observe_turn_rate,
        )
        self._generator = torch.Generator(device=dev)
        self._generator.seed()
        # physics layout: component first, games last (see rcmac.envs.physics)
        self._eta = torch.zeros(ETA_DIM, nh + 1, self.num_envs, device=dev, dtype=f)
        self._steps = torch.zeros(self.num_envs, dtype=torch.long, device=dev)
        self._make_specs()
        self.compile_step = bool(compile_step)
        self._advance = (torch.compile(self._advance_eager, dynamic=False, fullgraph=True)
                         if compile_step else self._advance_eager)
        if seed is not None:
            self.set_seed(seed)

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        B, nh, dev = self.num_envs, self.n_hunters, self.device
        sizes = self.group_sizes
        per = self._observer.per_other
        obs_dims = {HUNTERS: hunter_obs_dim(nh, per), EVADER: evader_obs_dim(nh, per)}
        obs, act, rew, done = {}, {}, {}, {}
        for g, n in sizes.items():
            shape = (B, n)
            obs[g] = Composite(
                observation=Unbounded((B, n, obs_dims[g]), device=dev),
                eta=Unbounded((B, n, ETA_DIM), device=dev),
                shape=shape, device=dev,
            )
            act[g] = Composite(
                action=Bounded(-1.0, 1.0, (B, n, 3), device=dev), shape=shape, device=dev
            )
            rew[g] = Composite(reward=Unbounded((B, n, 1), device=dev), shape=shape, device=dev)
            done[g] = Composite(
                done=Categorical(2, (B, n, 1), dtype=torch.bool, device=dev),
                terminated=Categorical(2, (B, n, 1), dtype=torch.bool, device=dev),
                shape=shape, device=dev,
            )
        flag = lambda: Categorical(2, (B, 1), dtype=torch.bool, device=dev)  # noqa: E731
        self.observation_spec = Composite(
            **obs,
            state=Unbounded((B, state_dim(nh, per, self.game.state_relative)), device=dev),
            outcome=Categorical(len(Outcome), (B, 1), dtype=torch.long, device=dev),
            nearest_distance=Unbounded((B, 1), device=dev),
            capture_centroid=flag(), capture_ring=flag(), capture_contact=flag(), shielded=flag(),
            step_count=Bounded(0, self.game.max_steps, (B, 1), dtype=torch.long, device=dev),
            shape=(B,), device=dev,
        )
        self.action_spec = Composite(**act, shape=(B,), device=dev)
        self.reward_spec = Composite(**rew, shape=(B,), device=dev)
        self.done_spec = Composite(
            **done, done=flag(), terminated=flag(), truncated=flag(), shape=(B,), device=dev
        )

    # ---------------------------------------------------------------- seeding
    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            self._generator.seed()
        else:
            self._generator.manual_seed(int(seed))

    # ------------------------------------------------------------------ reset
    def _initial_eta(self, n: int) -> torch.Tensor:
        """``[7, nh+1, n]`` fresh starting states of the scenario (docs/game.md#scenarios)."""
        dev, f, nh, g = self.device, self._eta.dtype, self.n_hunters, self._generator
        scen = self.scenario
        box = torch.tensor(self._box, device=dev, dtype=f)
        evader = self._evader_start.expand(n, 3).clone()
        if self._hunter_starts is not None:
            hunters = self._hunter_starts.expand(n, nh, 3).clone()
        else:
            lo = scen.random_margin
            hi = box - scen.random_margin
            hunters = lo + (hi - lo) * torch.rand(n, nh, 3, generator=g, device=dev, dtype=f)
            for _ in range(8):  # resample the few that start next to the evader
                near = (hunters - evader.unsqueeze(1)).norm(dim=-1) < scen.random_margin
                fresh = lo + (hi - lo) * torch.rand(n, nh, 3, generator=g, device=dev, dtype=f)
                hunters = torch.where(near.unsqueeze(-1), fresh, hunters)
        if scen.start_scale != 1.0:
            hunters = evader.unsqueeze(1) + scen.start_scale * (hunters - evader.unsqueeze(1))
        if scen.start_jitter > 0:
            j = scen.start_jitter
            hunters = hunters + (2 * torch.rand(hunters.shape, generator=g, device=dev, dtype=f)
                                 - 1) * j
            evader = evader + (2 * torch.rand(evader.shape, generator=g, device=dev, dtype=f)
                               - 1) * j
            hunters = torch.minimum(hunters.clamp_min(0.0), box)
            evader = torch.minimum(evader.clamp_min(0.0), box)
        pos = torch.cat((hunters, evader.unsqueeze(1)), dim=1).permute(2, 1, 0)  # [3, n, B]
        psi = torch.cat(
            (heading_towards(pos[:, :nh], pos[:, nh:]),  # hunters face the evader
             heading_towards(pos[:, nh:], self._target)),  # the evader faces T
            dim=0,
        )
        zeros = torch.zeros_like(psi)
        return torch.cat((pos, torch.stack((psi, zeros, zeros, zeros))), dim=0)

    def _reset_mask(self, tensordict: TensorDictBase | None) -> torch.Tensor | None:
        if tensordict is None:
            return None
        mask = tensordict.get("_reset", None)
        if mask is None:
            masks = [tensordict.get((g, "_reset"), None) for g in GROUPS]
            masks = [m.reshape(self.num_envs, -1).any(-1) for m in masks if m is not None]
            if not masks:
                return None
            mask = masks[0]
            for m in masks[1:]:
                mask = mask | m
        return mask.reshape(self.num_envs)

    def _given_eta(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The state to start from with ``set_state=True``, validated (docs/game.md#scenarios)."""
        parts = []
        for g, n in self.group_sizes.items():
            eta = tensordict.get((g, "eta"), None)
            if eta is None:
                raise ValueError(
                    f"reset(set_state=True) needs ({g!r}, 'eta') of shape "
                    f"[{self.num_envs}, {n}, 7] in the tensordict"
                )
            if tuple(eta.shape) != (self.num_envs, n, ETA_DIM):
                raise ValueError(f"reset(set_state=True): ({g!r}, 'eta') has shape "
                                 f"{tuple(eta.shape)}, expected ({self.num_envs}, {n}, 7)")
            parts.append(eta.to(device=self.device, dtype=self._eta.dtype))
        eta = torch.cat(parts, dim=1)
        self._validate_eta(eta)
        eta = eta.permute(2, 1, 0).clone()  # [7, n, B] physics layout
        eta[PSI] = wrap_angle(eta[PSI])
        return eta

    def _validate_eta(self, eta: torch.Tensor) -> None:
        """Raise a ValueError naming the first env, agent and value out of bounds."""
        tol = 1e-6
        names = "x y z psi u w r".split()
        box = torch.tensor(self._box, device=eta.device, dtype=eta.dtype)
        v_max = self._v_max.unsqueeze(-1)
        u, w = eta[..., U:U + 1], eta[..., W:W + 1]
        speed = torch.sqrt(u * u + w * w)
        no = torch.zeros_like(eta[..., :1], dtype=torch.bool)
        problems = (
            (~torch.isfinite(eta), "is not finite"),
            (torch.cat(((eta[..., :3] < -tol) | (eta[..., :3] > box + tol),
                        no.expand(*no.shape[:-1], 4)), -1), "lies outside the box"),
            (torch.cat((no.expand(*no.shape[:-1], U), (u < -tol) | (u > v_max + tol),
                        no, no), -1), "is outside [0, v_max]"),
            (torch.cat((no.expand(*no.shape[:-1], W), w.abs() > self.game.w_max + tol, no), -1),
             "is outside [-w_max, w_max]"),
            (torch.cat((no.expand(*no.shape[:-1], U), speed > v_max + tol, no, no), -1),
             "gives a total speed sqrt(u^2 + w^2) above v_max"),
        )
        for bad, what in problems:
            if bad.any():
                env, agent, comp = (int(i) for i in bad.nonzero()[0])
                group, k = (HUNTERS, agent) if agent < self.n_hunters else (EVADER, 0)
                raise ValueError(
                    f"reset(set_state=True): env {env}, {group} agent {k}: {names[comp]}="
                    f"{float(eta[env, agent, comp]):.6g} {what} (box {list(self.game.box)}, "
                    f"v_max {float(self._v_max[agent])}, w_max {self.game.w_max})"
                )

    def _reset(self, tensordict: TensorDictBase | None = None, *, set_state: bool = False,
               **kwargs) -> TensorDictBase:
        mask = self._reset_mask(tensordict)
        if set_state:
            if tensordict is None:
                raise ValueError("reset(set_state=True) needs a tensordict holding "
                                 "('hunters', 'eta') and ('evader', 'eta')")
            new = self._given_eta(tensordict)
        else:
            new = self._initial_eta(self.num_envs)
        if mask is None:
            self._eta = new
            self._steps = torch.zeros_like(self._steps)
        else:
            self._eta = torch.where(mask, new, self._eta)
            self._steps = torch.where(mask, 0, self._steps)
        B = self.num_envs
        zeros = torch.zeros(B, dtype=torch.bool, device=self.device)
        nh = self.n_hunters
        nearest = distance(self._eta[:3, :nh], self._eta[:3, nh:]).amin(0)
        return self._make_output(
            outcome=torch.zeros(B, dtype=torch.long, device=self.device),
            flags=(zeros, zeros, zeros), nearest=nearest, rewards=None, shielded=zeros,
        )

    # ------------------------------------------------------------------- step
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = [tensordict.get((g, "action")) for g in GROUPS]
        eta, steps, outcome, flags, nearest, rewards, obs, finite, shielded = self._advance(
            self._eta, self._steps, actions[0], actions[1]
        )
        if not finite:  # one check for both groups; the state is left untouched
            self._raise_non_finite(actions)
        self._eta, self._steps = eta, steps
        return self._make_output(outcome=outcome, flags=flags, nearest=nearest, rewards=rewards,
                                 obs=obs, shielded=shielded)

    @staticmethod
    def _raise_non_finite(actions) -> None:
        for g, a in zip(GROUPS, actions, strict=True):
            bad = ~torch.isfinite(a)
            if bad.any():
                env, agent, comp = bad.nonzero()[0].tolist()
                raise ValueError(
                    f"non-finite action for group {g!r} (first at env {env}, agent {agent}, "
                    f"component {comp}: {float(a[env, agent, comp])}); the policy produced NaN/inf"
                )

    def _advance_eager(self, eta_prev, steps, hunter_action, evader_action):
        """One step of every game as pure tensor ops (compiled when ``compile_step=True``)."""
        game, nh = self.game, self.n_hunters
        right_of_way = None
        if game.shield_right_of_way and game.shield_radius > 0:
            # the hunter nearest the evader keeps its action, the others give way to it
            dist = torch.linalg.vector_norm(eta_prev[:3, :nh] - eta_prev[:3, nh:], dim=0)
            right_of_way = torch.nn.functional.one_hot(dist.argmin(0), nh).bool()  # [B, nh]
        hunter_action, shielded = shield_actions(
            eta_prev[:, :nh].permute(2, 1, 0), hunter_action.to(eta_prev.dtype),
            self._hunter_limits, radius=game.shield_radius, push_radius=game.shield_push_radius,
            lookahead=game.shield_lookahead, gain=game.shield_gain, right_of_way=right_of_way,
        )
        action = torch.cat((hunter_action, evader_action), dim=1).to(eta_prev.dtype)
        action = action.permute(2, 1, 0)  # [3, n, B] physics layout
        eta = kinematics_step(
            eta_prev, action, v_max=self._v_max_col, w_max=game.w_max,
            action_scale=self._action_scale, dt=game.dt, box=self._box,
        )
        steps = steps + 1
        p0, p1 = eta_prev[:3], eta[:3]
        v0, v1 = world_velocity(eta_prev), world_velocity(eta)
        geo = step_geometry(p0[:, :nh], p1[:, :nh], p0[:, nh:], p1[:, nh:], self._target,
                            v0[:, :nh], v1[:, :nh], v0[:, nh:], v1[:, nh:])
        centroid_ok, ring_ok, contact_ok = capture_flags(
            geo, centroid_radius=game.capture_centroid_radius,
            ring_radius=game.capture_ring_radius, contact_radius=game.capture_contact_radius,
        )
        if game.capture_rule == "contact" or nh == 1:
            captured = contact_ok  # with one hunter only contact applies (docs/game.md#outcomes)
        else:
            captured = centroid_ok & ring_ok & contact_ok
        collided = hunter_collisions(p0[:, :nh], p1[:, :nh], game.collision_radius, self._pairs)
        escaped = geo.target_dist <= game.escape_radius
        timed_out = steps >= game.max_steps
        outcome = decide_outcome(captured, collided, escaped, timed_out)
        rewards = self.reward_fn(geo, outcome)
        obs = self._observer(eta, steps)
        finite = torch.isfinite(action).all()
        return eta, steps, outcome, (centroid_ok, ring_ok, contact_ok), geo.dist.amin(0), \
            rewards, obs, finite, shielded.any(-1)

    def _make_output(self, *, outcome, flags, nearest, rewards, shielded,
                     obs=None) -> TensorDict:
        B, nh, dev = self.num_envs, self.n_hunters, self.device
        obs_h, obs_e, state = self._observer(self._eta, self._steps) if obs is None else obs
        eta = self._eta.permute(2, 1, 0)  # [B, n, 7]
        terminated = (outcome != int(Outcome.RUNNING)).unsqueeze(-1)
        done_h = terminated.unsqueeze(-1).expand(B, nh, 1)
        done_e = terminated.unsqueeze(-1)
        hunters = {"observation": obs_h.permute(2, 1, 0), "eta": eta[:, :nh],
                   "done": done_h, "terminated": done_h}
        evader = {"observation": obs_e.permute(2, 1, 0), "eta": eta[:, nh:],
                  "done": done_e, "terminated": done_e}
        if rewards is not None:
            hunters["reward"] = rewards[0].t().unsqueeze(-1)
            evader["reward"] = rewards[1].view(B, 1, 1)
        return TensorDict(
            {
                HUNTERS: TensorDict(hunters, batch_size=(B, nh), device=dev),
                EVADER: TensorDict(evader, batch_size=(B, 1), device=dev),
                "state": state.t(),
                "outcome": outcome.unsqueeze(-1),
                "nearest_distance": nearest.unsqueeze(-1),
                "capture_centroid": flags[0].unsqueeze(-1),
                "capture_ring": flags[1].unsqueeze(-1),
                "capture_contact": flags[2].unsqueeze(-1),
                "shielded": shielded.unsqueeze(-1),
                "step_count": self._steps.unsqueeze(-1),
                "done": terminated,
                "terminated": terminated,
                "truncated": torch.zeros_like(terminated),
            },
            batch_size=(B,), device=dev,
        )

    # ------------------------------------------------------------ utilities
    @property
    def group_sizes(self) -> dict[str, int]:
        """Agents per group, in the order of the joint action (:data:`GROUPS`)."""
        return {HUNTERS: self.n_hunters, EVADER: 1}

    @property
    def group_map(self) -> dict[str, list[str]]:
        """TorchRL-style group map: agent names per group."""
        return {HUNTERS: [f"hunter_{i}" for i in range(self.n_hunters)], EVADER: ["evader"]}

    #: what :meth:`set_stage` may change during training (a curriculum): game parameters,
    #: scenario fields, and the evader's top speed
    STAGE_KEYS = ("capture_contact_radius", "capture_centroid_radius", "capture_ring_radius",
                  "start_jitter", "start_scale", "evader_v_max")

    def set_stage(self, **values: float) -> None:
        """Change the rules between batches (docs/training.md#curriculum): any of
        :attr:`STAGE_KEYS`. Games in progress continue under the new values; starts drawn
        from now on use them. Observation scales stay those of the configured game, so a
        feature means the same thing at every stage."""
        unknown = set(values) - set(self.STAGE_KEYS)
        if unknown:
            raise ValueError(f"set_stage: unknown key(s) {sorted(unknown)}; "
                             f"a curriculum can move {', '.join(self.STAGE_KEYS)}")
        if self.compile_step and values:
            raise ValueError("a curriculum changes the rules between batches, which a compiled "
                             "step would recompile each time; set env.compile_step=false")
        game = {k: float(v) for k, v in values.items() if k in _GAME_FIELDS}
        scen = {k: float(v) for k, v in values.items() if k in _SCENARIO_FIELDS}
        # (both validated again by their dataclasses)
        if game:
            self.game = dataclasses.replace(self.game, **game)
        if scen:
            self.scenario = dataclasses.replace(self.scenario, **scen)
            self._v_max[-1] = self.scenario.evader_v_max  # (_v_max_col is a view of it)

    def stage(self) -> dict[str, float]:
        """The current values of :attr:`STAGE_KEYS`."""
        return {k: float(getattr(self.game if k in _GAME_FIELDS else self.scenario, k))
                for k in self.STAGE_KEYS}

    def game_state(self) -> dict[str, torch.Tensor]:
        """Everything that decides the games from here on: every vehicle's state, the step
        counters and the env's own random generator (start jitter, random starts)."""
        return {"eta": self._eta.clone(), "steps": self._steps.clone(),
                "generator": self._generator.get_state()}

    def load_game_state(self, state: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`game_state` (an exact resume continues the same games)."""
        eta = state["eta"].to(device=self.device, dtype=self._eta.dtype)
        if eta.shape != self._eta.shape:
            raise ValueError(f"game state of shape {tuple(eta.shape)} does not fit this env "
                             f"({tuple(self._eta.shape)}: [7, hunters + 1, num_envs])")
        self._eta = eta.clone()
        self._steps = state["steps"].to(self.device).clone()
        self._generator.set_state(state["generator"])

    @property
    def eta(self) -> torch.Tensor:
        """``[num_envs, n_hunters + 1, 7]`` current physical states (a copy)."""
        return self._eta.permute(2, 1, 0).clone()

    @property
    def target(self) -> torch.Tensor:
        """The escape target T, ``[3]`` (m)."""
        return self._target.flatten().clone()
