"""An rcmac plugin: independent DDPG (IDDPG), each agent with its own *decentralised* critic.

IDDPG is the baseline every centralised-critic method is measured against: agent i's critic
sees only its own observation and action, Q_i(o_i, a_i), so the other agents are part of
its environment. Everything rcmac needs is here: a TorchRL ``LossModule`` (the two DDPG
losses, written out), a config dataclass (its fields are the ``algo.<group>.*`` keys) and
an ``Algorithm`` that builds the policy, the loss and the optimisers.

Installed (``pip install -e examples/iddpg_plugin``), it is found through the
``rcmac.algorithms`` entry point in this folder's ``pyproject.toml``:

    rcmac-train algo=iddpg scenario=b
    rcmac-train agent@algo.evader=iddpg          # IDDPG evader against RCMAC hunters

Without installing, name the class with Hydra's ``_target_`` (``conf/algo/iddpg_target.yaml``):

    PYTHONPATH=examples/iddpg_plugin rcmac-train \\
        'hydra.searchpath=[file://examples/iddpg_plugin/conf]' algo=iddpg_target
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.utils import NestedKey
from torch import nn
from torchrl.objectives.common import LossModule

from rcmac.algorithms import (
    Algorithm,
    FusedSoftUpdate,
    GroupSpec,
    LearnerConfig,
    register_algorithm,
)
from rcmac.modules import AgentMLP
from rcmac.modules.baselines import DeterministicActor, NoisyPolicy


class LocalCritic(nn.Module):
    """``Q_i(o_i, a_i)``: a critic that sees one agent's observation and action only."""

    def __init__(self, observation_dim: int, action_dim: int, n_agents: int, **net):
        super().__init__()
        self.net = AgentMLP(observation_dim + action_dim, 1, n_agents, **net)

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat((observation, action), dim=-1))


class IDDPGLoss(LossModule):
    """``J_Q = 1/2 (Q(o, a) - y)^2`` with ``y = r + gamma (1 - terminated) Q'(o', mu'(o'))``,
    and ``J_mu = -Q(o, mu(o))``, for a whole group at once (keys nested under ``group``)."""

    @dataclass
    class _AcceptedKeys:
        observation: NestedKey = "observation"
        action: NestedKey = "action"
        reward: NestedKey = "reward"
        terminated: NestedKey = "terminated"

    default_keys = _AcceptedKeys
    actor_network: DeterministicActor
    qvalue_network: LocalCritic
    actor_network_params: TensorDictParams
    qvalue_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    target_qvalue_network_params: TensorDictParams

    def __init__(self, actor: DeterministicActor, critic: LocalCritic, *, group: str,
                 gamma: float = 0.97):
        super().__init__()
        self.gamma = float(gamma)
        self.convert_to_functional(actor, "actor_network", create_target_params=True)
        self.convert_to_functional(critic, "qvalue_network", create_target_params=True)
        self.set_keys(**{k: (group, k) for k in ("observation", "action", "reward",
                                                 "terminated")})

    def _forward_value_estimator_keys(self, **kwargs) -> None:  # the TD target is inline
        pass

    def _call(self, name: str, *args, target: bool = False, detach: bool = False):
        params = getattr(self, ("target_" if target else "") + name + "_params")
        flat = {k: (v.detach() if detach else v) for k, v in params.flatten_keys(".").items()}
        return torch.func.functional_call(getattr(self, name), flat, args)

    def forward(self, td: TensorDictBase) -> TensorDict:
        k = self.tensor_keys
        obs, act = td.get(k.observation), td.get(k.action)
        nxt = td.get("next")
        with torch.no_grad():
            next_obs = nxt.get(k.observation)
            next_q = self._call("qvalue_network", next_obs,
                                self._call("actor_network", next_obs, target=True), target=True)
            y = nxt.get(k.reward) + self.gamma * (~nxt.get(k.terminated)).float() * next_q
        q = self._call("qvalue_network", obs, act)
        loss_qvalue = 0.5 * (q - y).pow(2).mean()
        # the actor's loss reaches the actor only: the critic's parameters are detached
        loss_actor = -self._call("qvalue_network", obs, self._call("actor_network", obs),
                                 detach=True).mean()
        return TensorDict({"loss_qvalue": loss_qvalue, "loss_actor": loss_actor,
                           "qvalue": q.mean().detach()}, [])


@dataclass
class IDDPGConfig(LearnerConfig):
    """The ``algo.<group>`` keys of IDDPG (validated by rcmac before anything runs): the
    shared learner fields (lr, gamma, tau, num_cells, grad_clip, frozen, ...) and its own."""

    name: str = "iddpg"
    exploration_sigma: float = 0.1

    def __post_init__(self):
        super().__post_init__()  # the shared range checks: lr, gamma, tau, num_cells, grad_clip
        if not self.exploration_sigma >= 0:
            raise ValueError(f"exploration_sigma={self.exploration_sigma}: must be >= 0")


@register_algorithm
class IDDPG(Algorithm):
    """Independent DDPG for one group: ``policy``, ``loss``, one optimiser per network."""

    name = "iddpg"
    config_class = IDDPGConfig

    def __init__(self, spec: GroupSpec, cfg: IDDPGConfig, device):
        super().__init__(spec, cfg, device)
        net = dict(share_params=cfg.share_params, num_cells=tuple(cfg.num_cells))
        g, o, a, n = spec.group, spec.observation_dim, spec.action_dim, spec.n_agents
        actor = DeterministicActor(o, a, n, **net).to(device)
        self.loss = IDDPGLoss(actor, LocalCritic(o, a, n, **net).to(device), group=g,
                              gamma=cfg.gamma)
        self.target_updater = FusedSoftUpdate(self.loss, tau=cfg.tau)
        self.policy = NoisyPolicy(actor, observation_key=(g, "observation"),
                                  action_key=(g, "action"), sigma=cfg.exploration_sigma)
        self.learns = not cfg.frozen
        self.setup_optimizers({"actor": self.loss.actor_network_params,
                               "qvalue": self.loss.qvalue_network_params}, lr=cfg.lr)

    def update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        return self.gradient_step(dict(self.loss(batch).items()))
