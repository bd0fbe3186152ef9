"""RCMAC's networks: tanh-Gaussian numerics, per-agent ensembles, joint-action helpers, policy."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torch.distributions import Normal, TanhTransform, TransformedDistribution
from torchrl.envs.utils import ExplorationType, set_exploration_type

from rcmac.modules import (
    AgentMLP,
    CompetitorModel,
    CompetitorPrior,
    ConditionalActor,
    EnsembleLinear,
    RCMACPolicy,
    TwinQCritic,
    add_other_actions,
    normal_log_prob,
    opponent_mask,
    other_actions,
    other_agent_index,
    safe_atanh,
    tanh_normal_log_prob,
    tanh_normal_log_prob_pre_tanh,
    tanh_normal_sample,
)

# ----------------------------------------------------------------- tanh-Gaussian


def test_tanh_normal_log_prob_matches_torch_distributions():
    torch.manual_seed(0)
    loc, log_std = torch.randn(5, 3) * 0.5, torch.randn(5, 3) * 0.3 - 0.5
    s = tanh_normal_sample(loc, log_std)
    ref = TransformedDistribution(Normal(loc, log_std.exp()), [TanhTransform()])
    expected = ref.log_prob(s.action).sum(-1, keepdim=True)
    torch.testing.assert_close(s.log_prob, expected, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(s.action, torch.tanh(s.pre_tanh))
    # a buffer action scored with the clamped atanh gives the same value
    torch.testing.assert_close(tanh_normal_log_prob(s.action, loc, log_std), s.log_prob,
                               rtol=1e-4, atol=1e-4)
    assert s.log_prob.shape == (5, 1)


def test_saturated_samples_and_actions_are_finite():
    loc, log_std = torch.full((2, 3), 15.0), torch.zeros(2, 3)
    s = tanh_normal_sample(loc, log_std, torch.zeros(2, 3))
    assert (s.action == 1.0).all()  # saturated in float32
    assert torch.isfinite(s.log_prob).all()  # scored from the pre-tanh value: exact
    expected = normal_log_prob(s.pre_tanh, loc, log_std) - (
        2 * (math.log(2) - s.pre_tanh - nn.functional.softplus(-2 * s.pre_tanh))).sum(-1, True)
    torch.testing.assert_close(s.log_prob, expected)
    # an action of exactly +-1 from data: clamped atanh, finite log-prob and gradient
    action = torch.tensor([[1.0, -1.0, 0.3]])
    assert torch.isfinite(safe_atanh(action)).all()
    assert safe_atanh(action)[0, 0] == pytest.approx(math.atanh(1 - 1e-6), rel=1e-3)
    loc2 = torch.zeros(1, 3, requires_grad=True)
    lp = tanh_normal_log_prob(action, loc2, torch.zeros(1, 3))
    lp.sum().backward()
    assert torch.isfinite(lp).all() and torch.isfinite(loc2.grad).all()


def test_sample_is_reparameterised_and_deterministic_mode():
    loc = torch.zeros(4, 2, requires_grad=True)
    log_std = torch.zeros(4, 2, requires_grad=True)
    s = tanh_normal_sample(loc, log_std, torch.ones(4, 2))
    s.action.sum().backward()
    assert loc.grad.abs().sum() > 0 and log_std.grad.abs().sum() > 0
    d = tanh_normal_sample(loc.detach() + 0.2, log_std.detach(), deterministic=True)
    torch.testing.assert_close(d.action, torch.tanh(torch.full((4, 2), 0.2)))
    torch.testing.assert_close(
        d.log_prob, tanh_normal_log_prob_pre_tanh(d.pre_tanh, d.loc, d.log_std))


# --------------------------------------------------------------- ensembles


def _manual_member(mlp: AgentMLP, member: int, x: torch.Tensor) -> torch.Tensor:
    h = x
    for i, layer in enumerate(mlp.layers):
        h = h @ layer.weight[member] + layer.bias[member, 0]
        if i < len(mlp.activations):
            h = mlp.activations[i](h)
    return h


def test_separate_params_equal_a_per_agent_loop():
    torch.manual_seed(0)
    n, B = 3, 7
    mlp = AgentMLP(4, 2, n, share_params=False, num_cells=(8, 8), activation="tanh")
    x = torch.randn(B, n, 4)
    out = mlp(x)
    assert out.shape == (B, n, 2)
    for i in range(n):
        torch.testing.assert_close(out[:, i], _manual_member(mlp, i, x[:, i]))
    # members are initialised independently
    assert not torch.equal(mlp.layers[0].weight[0], mlp.layers[0].weight[1])


def test_shared_params_append_agent_id():
    torch.manual_seed(0)
    n, B = 3, 5
    mlp = AgentMLP(4, 2, n, share_params=True, num_cells=(8,))
    assert mlp.agent_id and mlp.layers[0].in_features == 4 + n and mlp.layers[0].members == 1
    x = torch.randn(B, n, 4)
    out = mlp(x)
    eye = torch.eye(n).expand(B, n, n)
    expected = _manual_member(mlp, 0, torch.cat((x, eye), -1))
    torch.testing.assert_close(out, expected)
    # identical inputs, different agents -> different outputs (the id matters)
    same = mlp(torch.ones(1, n, 4))
    assert not torch.allclose(same[0, 0], same[0, 1])


@pytest.mark.parametrize("share", [True, False])
def test_ensemble_shape_and_row_independence(share):
    torch.manual_seed(0)
    n = 4
    mlp = AgentMLP(5, 1, n, share_params=share, ensemble_size=2, num_cells=(16,))
    x = torch.randn(2, 3, n, 5)  # two batch dims
    out = mlp(x)
    assert out.shape == (2, 2, 3, n, 1)
    assert not torch.allclose(out[0], out[1])  # two different critics
    x2 = x.clone()
    x2[..., 1:, :] = torch.randn_like(x2[..., 1:, :])  # change every agent but agent 0
    out2 = mlp(x2)
    torch.testing.assert_close(out2[..., 0, :], out[..., 0, :])
    assert not torch.allclose(out2[..., 1, :], out[..., 1, :])


def test_agent_mlp_options_and_errors():
    lin = AgentMLP(3, 2, 2, num_cells=())
    assert len(lin.layers) == 1 and len(lin.activations) == 0
    mlp = AgentMLP(3, 2, 2, num_cells=(4, 5, 6), activation=nn.ELU)
    assert [layer.out_features for layer in mlp.layers] == [4, 5, 6, 2]
    assert all(isinstance(a, nn.ELU) for a in mlp.activations)
    with pytest.raises(ValueError, match="unknown activation"):
        AgentMLP(3, 2, 2, activation="nope")
    with pytest.raises(ValueError, match="expects input"):
        mlp(torch.randn(4, 3, 3))
    assert isinstance(mlp.layers[0], EnsembleLinear)


def test_networks_shapes_and_state_broadcast():
    torch.manual_seed(0)
    n, B, obs, act, other, sd = 3, 4, 6, 3, 9, 5
    actor = ConditionalActor(obs, act, other, n, num_cells=(8,), log_std_bounds=(-3.0, 1.0))
    rho = CompetitorModel(obs, other, n, num_cells=(8,), share_params=True)
    prior = CompetitorPrior(obs, other, n, num_cells=(8,))
    q = TwinQCritic(sd, act, other, n, num_cells=(8,))
    o = torch.randn(B, n, obs)
    loc, log_std = actor(o, torch.zeros(B, n, other))
    assert loc.shape == log_std.shape == (B, n, act)
    assert log_std.min() >= -3.0 and log_std.max() <= 1.0
    s = rho.sample(o)
    assert s.action.shape == (B, n, other) and s.log_prob.shape == (B, n, 1)
    assert prior.log_prob(s.action, o).shape == (B, n, 1)
    state = torch.randn(B, sd)
    a, oa = torch.rand(B, n, act), torch.rand(B, n, other)
    out = q(state, a, oa)
    assert out.shape == (2, B, n, 1)
    torch.testing.assert_close(out, q(state.unsqueeze(1).expand(B, n, sd), a, oa))


# ---------------------------------------------------------- joint actions


def test_other_actions_and_opponent_mask():
    sizes = {"hunters": 3, "evader": 1}
    B = 2
    hunters = torch.arange(B * 3 * 2, dtype=torch.float32).reshape(B, 3, 2)
    evader = -torch.arange(1, B * 2 + 1, dtype=torch.float32).reshape(B, 1, 2)
    acts = {"hunters": hunters, "evader": evader}
    oh = other_actions(acts, "hunters")
    assert oh.shape == (B, 3, 3 * 2)
    # hunter 1 sees hunters 0 and 2, then the evader
    torch.testing.assert_close(oh[:, 1], torch.cat((hunters[:, 0], hunters[:, 2], evader[:, 0]), -1))
    oe = other_actions(acts, "evader")
    torch.testing.assert_close(oe[:, 0], hunters.flatten(-2))
    assert other_agent_index(sizes, "hunters").tolist() == [[1, 2, 3], [0, 2, 3], [0, 1, 3]]
    mh = opponent_mask(sizes, "hunters", action_dim=2)
    assert mh.shape == (3, 6) and mh.dtype == torch.bool
    assert mh.tolist() == [[False] * 4 + [True] * 2] * 3
    assert opponent_mask(sizes, "evader", action_dim=2).all()
    assert not opponent_mask({"agents": 2}, "agents", action_dim=1).any()
    with pytest.raises(KeyError):
        opponent_mask(sizes, "nobody")
    # on a collector-shaped joint tensordict, for every group at once
    td = TensorDict({"hunters": TensorDict({"action": hunters}, [B, 3]),
                     "evader": TensorDict({"action": evader}, [B, 1])}, [B])
    add_other_actions(td, ("hunters", "evader"))
    torch.testing.assert_close(td["hunters", "other_action"], oh)
    torch.testing.assert_close(td["evader", "other_action"], oe)


# ------------------------------------------------------------------ policy


def _policy(share: bool, n: int = 3, obs: int = 5, act: int = 3, other: int = 9):
    actor = ConditionalActor(obs, act, other, n, share_params=share, num_cells=(16,))
    rho = CompetitorModel(obs, other, n, share_params=share, num_cells=(16,))
    return RCMACPolicy(actor, rho, group="hunters"), actor, rho


@pytest.mark.parametrize("share", [True, False])
def test_policy_is_decentralised(share):
    torch.manual_seed(0)
    policy, _, _ = _policy(share)
    B, n = 4, 3
    td = TensorDict({"hunters": {"observation": torch.randn(B, n, 5)}, "state": torch.randn(B, 8)},
                    batch_size=[B])
    torch.manual_seed(1)
    out = policy(td.clone())
    assert out["hunters", "action"].shape == (B, n, 3)
    assert out["hunters", "predicted_other_action"].shape == (B, n, 9)
    assert policy.in_keys == [("hunters", "observation")]
    # change the other agents' observations and the state: agent 0 acts the same
    td2 = td.clone()
    td2["hunters", "observation"][:, 1:] = torch.randn(B, n - 1, 5)
    td2["state"] = torch.randn(B, 8)
    torch.manual_seed(1)
    out2 = policy(td2)
    torch.testing.assert_close(out2["hunters", "action"][:, 0], out["hunters", "action"][:, 0])
    torch.testing.assert_close(out2["hunters", "predicted_other_action"][:, 0],
                               out["hunters", "predicted_other_action"][:, 0])
    assert not torch.allclose(out2["hunters", "action"][:, 1:], out["hunters", "action"][:, 1:])
    # only the observation is needed
    policy(TensorDict({"hunters": {"observation": torch.randn(B, n, 5)}}, batch_size=[B]))


def test_policy_deterministic_mode_uses_means():
    torch.manual_seed(0)
    policy, actor, rho = _policy(False)
    obs = torch.randn(2, 3, 5)
    td = TensorDict({"hunters": {"observation": obs}}, batch_size=[2])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a1 = policy(td.clone())["hunters", "action"]
        a2 = policy(td.clone())["hunters", "action"]
    torch.testing.assert_close(a1, a2)
    with torch.no_grad():
        pred = torch.tanh(rho(obs)[0])
        expected = torch.tanh(actor(obs, pred)[0])
    torch.testing.assert_close(a1, expected)
    with set_exploration_type(ExplorationType.RANDOM):
        r1 = policy(td.clone())["hunters", "action"]
        r2 = policy(td.clone())["hunters", "action"]
    assert not torch.allclose(r1, r2)
    det = RCMACPolicy(actor, rho, group="hunters",
                      default_interaction_type=ExplorationType.DETERMINISTIC)
    torch.testing.assert_close(det(td.clone())["hunters", "action"], a1)


def _concat_reference(mlp, x, shared=None):
    """The MLP as one concatenated input per agent, layer by layer (no split first layer)."""
    n = mlp.n_agents
    if shared is not None:
        x = torch.cat((shared.unsqueeze(-2).expand(*x.shape[:-1], shared.shape[-1]), x), -1)
    if mlp.agent_id:
        x = torch.cat((x, torch.eye(n).expand(*x.shape[:-2], n, n)), -1)
    outs = []
    for e in range(mlp._ens):
        h = x
        for i, layer in enumerate(mlp.layers):
            member = e if mlp.share_params else None
            if member is None:  # one network per agent: member e * n + agent
                w = layer.weight[e * n:(e + 1) * n]  # [n, in, out]
                b = layer.bias[e * n:(e + 1) * n]  # [n, 1, out]
                h = torch.einsum("...ni,nio->...no", h, w) + b.squeeze(1)
            else:
                h = h @ layer.weight[member] + layer.bias[member, 0]
            if i < len(mlp.activations):
                h = torch.relu(h)
        outs.append(h)
    out = torch.stack(outs)
    return out if mlp.ensemble_size is not None else out.squeeze(0)


@pytest.mark.parametrize("share", [True, False])
@pytest.mark.parametrize("with_shared", [True, False])
@pytest.mark.parametrize("ensemble", [None, 2])
def test_split_first_layer_is_the_concatenated_mlp(share, with_shared, ensemble):
    # the shared input's product once per row, the agent id as weight rows: the same
    # function (and gradients) as concatenating everything per agent
    torch.manual_seed(0)
    n, d_s, d_x = 3, 4, 5
    mlp = AgentMLP(d_x + (d_s if with_shared else 0), 2, n, share_params=share,
                   ensemble_size=ensemble, num_cells=(8, 6))
    x = torch.randn(2, 7, n, d_x, requires_grad=True)
    shared = torch.randn(2, 7, d_s, requires_grad=True) if with_shared else None
    out = mlp(x, shared=shared)
    ref = _concat_reference(mlp, x, shared)
    torch.testing.assert_close(out, ref, rtol=1e-5, atol=1e-5)
    leaves = [x, *mlp.parameters()] + ([shared] if with_shared else [])
    g_out = torch.autograd.grad(out.square().sum(), leaves)
    g_ref = torch.autograd.grad(ref.square().sum(), leaves)
    for a, b in zip(g_out, g_ref, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)


def test_empty_batch_keeps_its_shape():
    mlp = AgentMLP(3, 2, 3, share_params=True, num_cells=(5,))
    assert mlp(torch.randn(0, 3, 3)).shape == (0, 3, 2)
    critic = AgentMLP(3 + 4, 1, 3, share_params=True, ensemble_size=2, num_cells=(5,))
    assert critic(torch.randn(0, 3, 3), shared=torch.randn(0, 4)).shape == (2, 0, 3, 1)
