"""Self-imitation: a group's actor pulled towards its own play in the games it won
(``train.self_imitate``, docs/training.md#self-imitation).

Self-imitation learning (Oh et al. 2018, "Self-Imitation Learning") exploits the rare
good games of a hard task: the learner imitates its own past actions where they turned out
better than expected. Here "better" is the game's outcome: :class:`WonGames` keeps each
game's observations and played actions until the game ends, and keeps those of the games
the group won (the hunters a capture, the evader an escape to its target), optionally only
those against named members of the other group's ``train.play`` mixture. The trainer draws
a minibatch from it for every update, and :meth:`rcmac.algorithms.base.Algorithm.imitation_terms`
adds ``weight * mean sum_d (a_d - a_played_d)^2``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from rcmac.envs import Outcome
from rcmac.policies.mixture import member_key

#: the outcome that counts as a won game, per group
WINS = {"hunters": int(Outcome.CAPTURED), "evader": int(Outcome.ESCAPED)}


class WonGames:
    """The newest ``size`` steps (observation, played action) of the games ``group`` won.

    Args:
        group: the group whose play is kept.
        num_envs, max_steps: the batched env's games and their step limit (each game's
            steps are held until it ends).
        observation_shape, action_shape: per step, ``(n_agents, dim)``.
        size: steps kept, the newest first out when full.
        games: ``(other group, member indices)``: keep only the games in which the other
            group played one of these members of its mixture (the root ``<other>_member``
            of the collector's batch); None: every game.
        device: where the memory lives.
        min_games: :attr:`ready` once this many won games are kept.
    """

    def __init__(self, group: str, num_envs: int, max_steps: int,
                 observation_shape: tuple[int, ...], action_shape: tuple[int, ...],
                 size: int, games: tuple[str, torch.Tensor] | None = None,
                 device: torch.device | str = "cpu", min_games: int = 1):
        self.group, self.size, self.games = group, int(size), games
        self.min_games = int(min_games)
        self.win = WINS[group]
        dev = torch.device(device)
        horizon = int(max_steps) + 1
        self._game_obs = torch.zeros(num_envs, horizon, *observation_shape, device=dev)
        self._game_act = torch.zeros(num_envs, horizon, *action_shape, device=dev)
        self._game_len = torch.zeros(num_envs, dtype=torch.long, device=dev)
        self.observation = torch.zeros(self.size, *observation_shape, device=dev)
        self.action = torch.zeros(self.size, *action_shape, device=dev)
        self.filled, self.cursor, self.won_games = 0, 0, 0

    def __len__(self) -> int:
        return self.filled

    @property
    def ready(self) -> bool:
        """Enough won games kept (``min_games``) for the pull to begin."""
        return self.won_games >= self.min_games and self.filled > 0

    def record(self, batch: TensorDictBase) -> None:
        """Take a ``[num_envs, T]`` collector batch: hold each game's steps, keep the won
        games' when they end."""
        g = self.group
        obs, act = batch.get((g, "observation")), batch.get((g, "action"))
        n_env, steps = batch.batch_size[:2]
        done = batch.get(("next", "done")).reshape(n_env, steps)
        won = done & (batch.get(("next", "outcome")).reshape(n_env, steps) == self.win)
        if self.games is not None:
            other, idx = self.games
            member = batch.get(member_key(other)).reshape(n_env, steps)
            won &= torch.isin(member, idx.to(member.device))
        rows = torch.arange(n_env, device=obs.device)
        horizon = self._game_obs.shape[1]
        for t in range(steps):
            at = self._game_len.clamp_max(horizon - 1)
            self._game_obs[rows, at] = obs[:, t]
            self._game_act[rows, at] = act[:, t]
            self._game_len += 1
            if bool(done[:, t].any()):
                for e in won[:, t].nonzero().flatten().tolist():
                    n = min(int(self._game_len[e]), horizon)
                    self._keep(self._game_obs[e, :n], self._game_act[e, :n])
                self._game_len[done[:, t]] = 0

    def _keep(self, obs: torch.Tensor, act: torch.Tensor) -> None:
        self.won_games += 1
        n = obs.shape[0]
        if n >= self.size:  # a game longer than the memory: its last steps
            obs, act, n = obs[-self.size:], act[-self.size:], self.size
        idx = (self.cursor + torch.arange(n, device=obs.device)) % self.size
        self.observation[idx] = obs
        self.action[idx] = act
        self.cursor = (self.cursor + n) % self.size
        self.filled = min(self.size, self.filled + n)

    def sample(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """``n`` kept steps drawn uniformly: ``(observation, played action)``."""
        idx = torch.randint(self.filled, (n,), device=self.observation.device)
        return self.observation[idx], self.action[idx]

    def label(self, batch: TensorDictBase) -> None:
        """Put a draw of kept steps, as many as the minibatch's, into it as
        ``(group, "self_observation")`` and ``(group, "self_action")``."""
        obs, act = self.sample(batch.shape[0])
        batch.set((self.group, "self_observation"), obs)
        batch.set((self.group, "self_action"), act)

    def state_dict(self) -> dict:
        return {"game_obs": self._game_obs.clone(), "game_act": self._game_act.clone(),
                "game_len": self._game_len.clone(), "observation": self.observation[:self.filled].clone(),
                "action": self.action[:self.filled].clone(), "cursor": self.cursor,
                "won_games": self.won_games}

    def load_state_dict(self, state: dict) -> None:
        dev = self.observation.device
        self._game_obs.copy_(state["game_obs"].to(dev))
        self._game_act.copy_(state["game_act"].to(dev))
        self._game_len.copy_(state["game_len"].to(dev))
        self.filled = state["observation"].shape[0]
        self.observation[:self.filled] = state["observation"].to(dev)
        self.action[:self.filled] = state["action"].to(dev)
        self.cursor, self.won_games = int(state["cursor"]), int(state["won_games"])

