"""RCMACLoss: each term against its formula, gradient isolation, keys, state, target updates."""

from __future__ import annotations

import warnings

import pytest
import torch
from tensordict import TensorDict
from torch.distributions import Normal
from torchrl.objectives import SoftUpdate

from rcmac.modules import (
    CompetitorModel,
    CompetitorPrior,
    ConditionalActor,
    TwinQCritic,
    opponent_mask,
)
from rcmac.objectives import RCMACLoss

SIZES = {"hunters": 2, "evader": 1}
N, OBS, ACT, OTHER, STATE, B = 2, 5, 3, 6, 7, 6
GROUPS_OF_PARAMS = ("actor_network", "competitor_network", "prior_network", "qvalue_network")


@pytest.fixture(autouse=True)
def _quiet_target_warning():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="No target network updater")
        yield


def make_nets(share=False, seed=0):
    torch.manual_seed(seed)
    kw = dict(share_params=share, num_cells=(16, 16))
    return (ConditionalActor(OBS, ACT, OTHER, N, **kw), CompetitorModel(OBS, OTHER, N, **kw),
            CompetitorPrior(OBS, OTHER, N, **kw), TwinQCritic(STATE, ACT, OTHER, N, **kw))


def make_loss(share=False, seed=0, **kw):
    kw.setdefault("group", "hunters")
    kw.setdefault("opponent_mask", opponent_mask(SIZES, "hunters", ACT))
    nets = make_nets(share, seed)
    return RCMACLoss(*nets, **kw), nets


def make_batch(batch=(B,), group="hunters", seed=1, terminated=None):
    g = torch.Generator().manual_seed(seed)

    def u(*s):  # actions well inside (-1, 1)
        return (torch.rand(*s, generator=g) * 1.8 - 0.9)

    def r(*s):
        return torch.randn(*s, generator=g)

    if terminated is None:
        terminated = torch.rand(*batch, N, 1, generator=g) < 0.3
    return TensorDict({
        group: {"observation": r(*batch, N, OBS), "action": u(*batch, N, ACT),
                "other_action": u(*batch, N, OTHER)},
        "state": r(*batch, STATE),
        "next": {group: {"observation": r(*batch, N, OBS), "reward": r(*batch, N, 1),
                         "terminated": terminated},
                 "state": r(*batch, STATE)},
    }, batch_size=list(batch))


def fix_noise(loss, batch=(B,), seed=2):
    g = torch.Generator().manual_seed(seed)
    noise = {"competitor": torch.randn(*batch, N, OTHER, generator=g),
             "actor": torch.randn(*batch, N, ACT, generator=g),
             "next_competitor": torch.randn(*batch, N, OTHER, generator=g),
             "next_actor": torch.randn(*batch, N, ACT, generator=g)}
    loss._draw_noise = lambda *a, **k: noise
    return noise


def perturb_online_critic(loss):
    """Make online and target critics differ (the target is a copy at construction)."""
    with torch.no_grad():
        for p in loss.qvalue_network_params.values(True, True):
            p.add_(0.1 * torch.randn_like(p))


# ------------------------------------------------------------ plain-torch reference


def lp_tanh(u, loc, log_std, *, per_component=False):
    """log p(tanh(u)) with torch.distributions and the naive Jacobian (fine for moderate u);
    each component's factor alone with ``per_component``."""
    parts = Normal(loc, log_std.exp()).log_prob(u) - torch.log(1 - torch.tanh(u) ** 2)
    return parts if per_component else parts.sum(-1, keepdim=True)


def alpha_lp(loss, alpha, u, loc, log_std):
    """alpha log pi: one alpha for the sum, or sum_k alpha_k log pi_k (alpha_per_component)."""
    if loss.alpha_per_component:
        return (alpha * lp_tanh(u, loc, log_std, per_component=True)).sum(-1, keepdim=True)
    return alpha * lp_tanh(u, loc, log_std)


def reference(loss, nets, td, noise, *, rho_action="fresh"):
    actor, rho, prior, critic = nets
    alpha, beta, gamma = loss.alpha, loss.beta, loss.gamma
    h, nx = td["hunters"], td["next"]
    obs, act, other, state = h["observation"], h["action"], h["other_action"], td["state"]
    with torch.no_grad():  # eq. 11-12
        loc_r, ls_r = rho(nx["hunters", "observation"])
        u = loc_r + ls_r.exp() * noise["next_competitor"]
        loc_p, ls_p = prior(nx["hunters", "observation"])
        log_ratio = lp_tanh(u, loc_r, ls_r) - lp_tanh(u, loc_p, ls_p)
        loc_a, ls_a = actor(nx["hunters", "observation"], torch.tanh(u))
        v = loc_a + ls_a.exp() * noise["next_actor"]
        target = {k: t.detach() for k, t in loss.target_qvalue_network_params.flatten_keys(".").items()}
        q_t = torch.func.functional_call(critic, target, (nx["state"], torch.tanh(v), torch.tanh(u)))
        V = q_t.min(0).values - alpha_lp(loss, alpha, v, loc_a, ls_a) - beta * log_ratio
        y = nx["hunters", "reward"] + gamma * (1 - nx["hunters", "terminated"].float()) * V
    q = critic(state, act, other)
    j_q = (0.5 * (q - y) ** 2).sum(0).mean()
    # eq. 15-16, one draw of â and a_i
    loc_r, ls_r = rho(obs)
    u = loc_r + ls_r.exp() * noise["competitor"]
    a_hat = torch.tanh(u)
    loc_p, ls_p = prior(obs)
    log_ratio = lp_tanh(u, loc_r, ls_r) - lp_tanh(u, loc_p, ls_p)
    loc_a, ls_a = actor(obs, a_hat.detach())
    v = loc_a + ls_a.exp() * noise["actor"]
    log_pi = lp_tanh(v, loc_a, ls_a)
    j_pi = (alpha_lp(loss, alpha, v, loc_a, ls_a)
            - critic(state, torch.tanh(v), a_hat.detach()).min(0).values).mean()
    loc_a2, ls_a2 = actor(obs, a_hat)
    if rho_action == "fresh":
        v2 = loc_a2 + ls_a2.exp() * noise["actor"]
    else:
        v2 = torch.atanh(act)
    a_i, alpha_log_pi2 = torch.tanh(v2), alpha_lp(loss, alpha, v2, loc_a2, ls_a2)
    j_rho = (beta * log_ratio - critic(state, a_i, a_hat).min(0).values + alpha_log_pi2).mean()
    # J_P
    loc_p, ls_p = prior(obs)
    j_p = -lp_tanh(torch.atanh(other), loc_p, ls_p).mean()
    if loss.alpha_per_component:  # each component's alpha towards target / ACT
        parts = lp_tanh(v, loc_a, ls_a, per_component=True).detach()
        j_alpha = -(loss.log_alpha * (parts + loss.target_entropy)).sum(-1).mean()
    else:
        j_alpha = -(loss.log_alpha * (log_pi.detach() + loss.target_entropy)).mean()
    return {"loss_qvalue": j_q, "loss_actor": j_pi, "loss_competitor": j_rho, "loss_prior": j_p,
            "loss_alpha": j_alpha, "entropy": -log_pi.detach().mean(),
            "competitor_mse": ((torch.tanh(loc_r) - other) ** 2).detach().mean(),
            "competitor_opponent_mse": ((torch.tanh(loc_r) - other)[..., -ACT:] ** 2).detach().mean(),
            "competitor_error": (torch.tanh(loc_r) - other).detach().mean()}


@pytest.mark.parametrize("share", [False, True])
@pytest.mark.parametrize("rho_action", ["fresh", "buffer"])
@pytest.mark.parametrize("per_component", [False, True])
def test_losses_match_formulas(share, rho_action, per_component):
    loss, nets = make_loss(share, rho_action=rho_action, gamma=0.9, beta=0.7, alpha_init=0.3,
                           alpha_per_component=per_component, target_entropy=-4.5)
    perturb_online_critic(loss)
    if per_component:  # a different weight on each component
        with torch.no_grad():
            loss.log_alpha.copy_(torch.tensor([0.1, 0.5, 2.0]).log())
    td = make_batch()
    assert td["next", "hunters", "terminated"].any() and not td["next", "hunters", "terminated"].all()
    noise = fix_noise(loss)
    out = loss(td)
    ref = reference(loss, nets, td, noise, rho_action=rho_action)
    for key, value in ref.items():
        torch.testing.assert_close(out[key], value.detach(), rtol=1e-4, atol=1e-5, msg=key)
    # and the gradients of J_rho (through Q, pi and P) match the plain-torch version
    _, rho, _, _ = nets
    g_loss = torch.autograd.grad(out["loss_competitor"], list(rho.parameters()))
    g_ref = torch.autograd.grad(ref["loss_competitor"], list(rho.parameters()))
    for a, b in zip(g_loss, g_ref, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)


def _grads_by_group(loss):
    groups = {}
    for name, p in loss.named_parameters():
        group = name.split(".")[0].removesuffix("_params")
        touched = p.grad is not None and bool(p.grad.abs().sum() > 0)
        groups[group] = groups.get(group, False) or touched
    return groups


@pytest.mark.parametrize("share", [False, True])
@pytest.mark.parametrize("mode", ["paper", "adversarial"])
@pytest.mark.parametrize("rho_action", ["fresh", "buffer"])
def test_gradient_isolation(share, mode, rho_action):
    loss, _ = make_loss(share, competitor_mode=mode, rho_action=rho_action)
    td = make_batch()
    own = {"loss_qvalue": "qvalue_network", "loss_actor": "actor_network",
           "loss_competitor": "competitor_network", "loss_prior": "prior_network",
           "loss_alpha": "log_alpha"}
    for key, group in own.items():
        loss.zero_grad(set_to_none=True)
        loss(td)[key].backward()
        touched = _grads_by_group(loss)
        assert touched[group], f"{key} does not reach {group}"
        others = [g for g, t in touched.items() if t and g != group]
        assert not others, f"{key} also reaches {others}"
        for p in loss.target_qvalue_network_params.values(True, True):
            assert p.grad is None and not p.requires_grad


def test_adversarial_flips_the_opponent_slice_only():
    # with beta = 0, J_rho is minus agent i's soft value: an all-opponent mask flips its gradient
    td = make_batch()
    grads = {}
    for mode, mask in (("paper", None), ("adversarial", torch.ones(OTHER, dtype=torch.bool))):
        loss, (_, rho, _, _) = make_loss(competitor_mode=mode, beta=0.0, opponent_mask=mask)
        fix_noise(loss)
        out = loss(td)
        grads[mode] = torch.autograd.grad(out["loss_competitor"], list(rho.parameters()))
        grads[mode + "_value"] = out["loss_competitor"].detach()
    torch.testing.assert_close(grads["paper_value"], grads["adversarial_value"])
    for a, b in zip(grads["paper"], grads["adversarial"], strict=True):
        torch.testing.assert_close(a, -b)


def test_adversarial_partial_mask_matches_surrogate():
    loss, (actor, rho, prior, critic) = make_loss(competitor_mode="adversarial", beta=0.5,
                                                  alpha_init=0.2)
    td = make_batch()
    noise = fix_noise(loss)
    g_loss = torch.autograd.grad(loss(td)["loss_competitor"], list(rho.parameters()))
    obs, state = td["hunters", "observation"], td["state"]
    m = opponent_mask(SIZES, "hunters", ACT)  # the evader's 3 components

    def soft_value(x):  # Q(s, a_i(x), x) - alpha log pi(a_i(x) | o, x)
        loc_a, ls_a = actor(obs, x)
        v = loc_a + ls_a.exp() * noise["actor"]
        return critic(state, torch.tanh(v), x).min(0).values - loss.alpha * lp_tanh(v, loc_a, ls_a)

    loc_r, ls_r = rho(obs)
    u = loc_r + ls_r.exp() * noise["competitor"]
    a_hat = torch.tanh(u)
    loc_p, ls_p = prior(obs)
    kl = lp_tanh(u, loc_r, ls_r) - lp_tanh(u, loc_p, ls_p)
    # cooperators' slice ascends the soft value, the opponents' slice descends it
    surrogate = (0.5 * kl - soft_value(torch.where(m, a_hat.detach(), a_hat))
                 + soft_value(torch.where(m, a_hat, a_hat.detach()))).mean()
    g_ref = torch.autograd.grad(surrogate, list(rho.parameters()))
    for a, b in zip(g_loss, g_ref, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)


def test_input_tensordict_not_modified():
    loss, _ = make_loss()
    td = make_batch()
    td["hunters", "predicted_other_action"] = torch.zeros(B, N, OTHER)
    before = td.clone()
    out = loss(td)
    assert set(td.keys(True, True)) == set(before.keys(True, True))
    for key in before.keys(True, True):
        torch.testing.assert_close(td[key], before[key])
    assert "predicted_other_action_mse" in out.keys()


def test_set_keys_and_root_level_reward():
    loss, _ = make_loss(group=None)
    assert loss.tensor_keys.observation == "observation"
    loss.set_keys(observation=("evader", "obs"), action=("evader", "act"),
                  other_action=("evader", "a_others"), reward=("evader", "r"),
                  terminated="terminated", state="global_state")
    td = make_batch()
    h, nx = td["hunters"], td["next"]
    renamed = TensorDict({
        "evader": {"obs": h["observation"], "act": h["action"], "a_others": h["other_action"]},
        "global_state": td["state"],
        "next": {"evader": {"obs": nx["hunters", "observation"], "r": nx["hunters", "reward"]},
                 "terminated": torch.zeros(B, 1, dtype=torch.bool),  # root-level [B, 1]
                 "global_state": nx["state"]},
    }, batch_size=[B])
    out = loss(renamed)
    assert torch.isfinite(out["loss_qvalue"])
    assert ("next", "evader", "obs") in loss.in_keys
    with pytest.raises(ValueError, match="not an accepted tensordict key"):
        loss.set_keys(bogus="x")
    grouped, _ = make_loss(group="hunters")
    assert grouped.tensor_keys.other_action == ("hunters", "other_action")
    assert grouped.tensor_keys.state == "state"


def test_state_dict_round_trip():
    loss, _ = make_loss(seed=0)
    perturb_online_critic(loss)
    with torch.no_grad():
        loss.log_alpha.fill_(-0.7)
    other, (actor2, *_) = make_loss(seed=5)
    sd = loss.state_dict()
    assert any(k.startswith("target_qvalue_network_params") for k in sd)
    assert "log_alpha" in sd
    other.load_state_dict(sd)
    td = make_batch()
    noise = fix_noise(loss)
    other._draw_noise = lambda *a, **k: noise
    a, b = loss(td), other(td)
    for key in a.keys():
        torch.testing.assert_close(a[key], b[key], msg=key)
    # the stateful actor (used by the policy) follows the loaded parameters
    torch.testing.assert_close(actor2.net.layers[0].weight,
                               loss.actor_network_params["net", "layers", "0", "weight"])


def test_soft_update_moves_targets():
    loss, _ = make_loss()
    updater = SoftUpdate(loss, tau=0.5)
    before = loss.target_qvalue_network_params.clone()
    perturb_online_critic(loss)
    updater.step()
    for key, t in loss.target_qvalue_network_params.items(True, True):
        online = loss.qvalue_network_params[key]
        torch.testing.assert_close(t, 0.5 * before[key] + 0.5 * online.detach())


def test_fixed_alpha_options_and_reduction():
    loss, _ = make_loss(fixed_alpha=True, alpha_init=0.5, prior_in_forward=False)
    td = make_batch()
    out = loss(td)
    assert "loss_alpha" not in out.keys() and "loss_prior" not in out.keys()
    assert "log_alpha" not in dict(loss.named_parameters())
    assert float(out["alpha"]) == pytest.approx(0.5)
    loss.set_alpha(2.0)
    assert float(loss.alpha) == pytest.approx(2.0)
    assert torch.isfinite(loss.prior_loss(make_batch(batch=(3,), seed=9)))
    mean_loss, _ = make_loss()
    sum_loss, _ = make_loss(reduction="sum")
    noise = fix_noise(mean_loss)
    sum_loss._draw_noise = lambda *a, **k: noise
    torch.testing.assert_close(sum_loss(td)["loss_prior"], mean_loss(td)["loss_prior"] * B * N)


def test_batch_shapes_nan_safety_and_saturated_actions():
    loss, _ = make_loss()
    out = loss(make_batch(batch=(3, 4)))  # two batch dimensions
    assert all(v.shape == () for v in out.values())
    td = make_batch()
    term = td["next", "hunters", "terminated"]
    term[0] = True  # game 0 over: its next observation may be garbage
    td["next", "hunters", "observation"][0] = float("nan")
    td["hunters", "action"][1] = 1.0  # saturated buffer actions
    td["hunters", "other_action"][1] = -1.0
    buffer_loss, _ = make_loss(rho_action="buffer")
    for mod in (loss, buffer_loss):
        out = mod(td)
        for key in ("loss_qvalue", "loss_actor", "loss_competitor", "loss_prior"):
            assert torch.isfinite(out[key]), key


def test_one_step_batches_skip_the_bootstrap():
    loss, _ = make_loss()
    td = make_batch(terminated=torch.ones(B, N, 1, dtype=torch.bool))
    td["next", "hunters", "observation"] = torch.full((B, N, OBS), float("nan"))
    fix_noise(loss)
    out = loss(td)
    q = loss.qvalue_network(td["state"], td["hunters", "action"], td["hunters", "other_action"])
    expected = (0.5 * (q - td["next", "hunters", "reward"]) ** 2).sum(0).mean()
    torch.testing.assert_close(out["loss_qvalue"], expected)


def test_constructor_errors():
    nets = make_nets()
    with pytest.raises(ValueError, match="adversarial"):
        RCMACLoss(*nets, competitor_mode="adversarial")
    with pytest.raises(ValueError, match="competitor_mode"):
        RCMACLoss(*nets, competitor_mode="optimistic")
    with pytest.raises(ValueError, match="rho_action"):
        RCMACLoss(*nets, rho_action="mean")
    with pytest.raises(ValueError, match="opponent_mask"):
        RCMACLoss(*nets, opponent_mask=torch.ones(5, dtype=torch.bool))
    actor, rho, prior, _ = nets
    with pytest.raises(ValueError, match="n_agents"):
        RCMACLoss(actor, rho, prior, TwinQCritic(STATE, ACT, OTHER, N + 1, num_cells=(4,)))
    with pytest.raises(TypeError):
        RCMACLoss(actor, rho, prior, torch.nn.Linear(2, 2))
    # a per-other-agent mask ([N-1] entries) is expanded to the action components
    loss = RCMACLoss(*nets, opponent_mask=[False, True])
    assert loss.opponent_mask.tolist() == [[False] * 3 + [True] * 3] * N
    with pytest.raises(NotImplementedError):
        loss.make_value_estimator()


@pytest.mark.parametrize("share", [False, True])
@pytest.mark.parametrize("mode", ["paper", "adversarial"])
def test_fused_pass_gives_the_same_values_and_summed_gradients(share, mode):
    # training's one-pass J_pi + J_rho: every reported value and every parameter's gradient
    # of the summed losses as with the separate terms
    loss, _ = make_loss(share, competitor_mode=mode, beta=0.7, alpha_init=0.3)
    td = make_batch()
    fix_noise(loss)
    results = {}
    for fused in (False, True):
        loss.zero_grad(set_to_none=True)
        out = loss(td, fused=fused)
        sum(out[k] for k in out.keys() if k.startswith("loss_")).backward()
        grads = {n: p.grad.clone() for n, p in loss.named_parameters() if p.grad is not None}
        results[fused] = (out, grads)
    (sep, g_sep), (fus, g_fus) = results[False], results[True]
    assert set(sep.keys()) == set(fus.keys())
    for key in sep.keys():
        torch.testing.assert_close(fus[key], sep[key], rtol=1e-5, atol=1e-6, msg=key)
    assert set(g_sep) == set(g_fus) and len(g_sep) > 0
    for name in g_sep:
        torch.testing.assert_close(g_fus[name], g_sep[name], rtol=1e-4, atol=1e-6, msg=name)


def test_fused_pass_falls_back_for_buffer_actions():
    loss, _ = make_loss(rho_action="buffer")
    td = make_batch()
    fix_noise(loss)
    torch.testing.assert_close(loss(td, fused=True)["loss_competitor"],
                               loss(td)["loss_competitor"])


def test_target_on_the_buffers_next_other_action():
    """``target_other_action="buffer"``: y = r + gamma (1 - term) (min_k Qbar(s', a', a'_-i)
    - alpha log pi(a' | o', a'_-i)), a' ~ pi(. | o', a'_-i) with the *actual* next a'_-i."""
    loss, (actor, _, _, critic) = make_loss(target_other_action="buffer", gamma=0.9)
    td = make_batch()
    g = torch.Generator().manual_seed(5)
    nxt_other = torch.rand(B, N, OTHER, generator=g) * 1.8 - 0.9
    td.set(("next", "hunters", "other_action"), nxt_other)
    noise = fix_noise(loss)
    with torch.no_grad():
        loc, log_std = actor(td["next", "hunters", "observation"], nxt_other)
        u = loc + log_std.exp() * noise["next_actor"]
        a = torch.tanh(u)
        logp = (Normal(loc, log_std.exp()).log_prob(u) - torch.log1p(-a.pow(2))).sum(-1, True)
        q = critic(td["next", "state"], a, nxt_other).min(0).values
        v = q - loss.alpha * logp
        term = td["next", "hunters", "terminated"]
        y = td["next", "hunters", "reward"] + 0.9 * torch.where(term, 0.0, v)
        data = loss._read(td)
        got = loss._soft_target(data, noise, loss.alpha, term)
    torch.testing.assert_close(got, y, atol=1e-4, rtol=1e-4)
    with torch.no_grad():  # rho and P play no part in it
        for p in loss.competitor_network_params.values(True, True):
            p.add_(1.0)
        torch.testing.assert_close(loss._soft_target(data, noise, loss.alpha, term), got)
    with pytest.raises(ValueError, match="target_other_action"):
        make_loss(target_other_action="nope")


def test_actor_scored_at_the_others_actual_action():
    """``actor_other_action="buffer"``: J_pi = alpha log pi(a|o, â) - min_k Q(s, a, a_-i) with
    a ~ pi(.|o, â), â rho's draw (the actor is still conditioned on it) and a_-i the replay's
    actual joint action; J_rho, J_Q and the fused path are as before."""
    loss, (actor, competitor, _, critic) = make_loss(actor_other_action="buffer")
    paper, _ = make_loss(actor_other_action="rho")
    td = make_batch()
    noise = fix_noise(loss)
    fix_noise(paper)
    obs, other = td["hunters", "observation"], td["hunters", "other_action"]
    with torch.no_grad():
        loc_r, log_std_r = competitor(obs)
        a_hat = torch.tanh(loc_r + log_std_r.exp() * noise["competitor"])
        loc, log_std = actor(obs, a_hat)
        u = loc + log_std.exp() * noise["actor"]
        a = torch.tanh(u)
        logp = (Normal(loc, log_std.exp()).log_prob(u) - torch.log1p(-a.pow(2))).sum(-1, True)
        expected = (loss.alpha * logp - critic(td["state"], a, other).min(0).values).mean()
    for fused in (False, True):  # training calls it fused: the option takes the unfused path
        out = loss(td, fused=fused)
        torch.testing.assert_close(out["loss_actor"], expected, atol=1e-5, rtol=1e-5)
        ref = paper(td, fused=fused)
        for key in ("loss_qvalue", "loss_competitor"):
            torch.testing.assert_close(out[key], ref[key])
    assert not torch.allclose(out["loss_actor"], ref["loss_actor"])  # the option changes J_pi
    loss.zero_grad()
    out["loss_actor"].backward()  # it still steps the actor only
    assert all(p.grad is None or not p.grad.any()
               for p in loss.competitor_network_params.values(True, True))
    with pytest.raises(ValueError, match="actor_other_action"):
        make_loss(actor_other_action="nope")


def test_an_unconditioned_actor_ignores_what_it_is_told_of_the_others():
    """``actor_conditioned=False`` (an ablation): pi's output is the same whatever â_-i."""
    torch.manual_seed(0)
    actor = ConditionalActor(OBS, ACT, OTHER, N, conditioned=False, num_cells=(16,))
    obs = torch.randn(B, N, OBS)
    a, b = actor(obs, torch.rand(B, N, OTHER)), actor(obs, -torch.rand(B, N, OTHER))
    for x, y in zip(a, b, strict=True):
        torch.testing.assert_close(x, y)
    actor.conditioned = True
    assert not torch.allclose(actor(obs, torch.ones(B, N, OTHER))[0],
                              actor(obs, -torch.ones(B, N, OTHER))[0])


def test_alpha_per_component_holds_each_component_at_its_share_of_the_target():
    # one weight per action component: a component with less entropy than its share of the
    # target (a saturated heading) gets its weight raised while one with more (a wide speed
    # action) gets its weight lowered, where one weight for the sum would move both alike
    loss, _ = make_loss(alpha_per_component=True, target_entropy=-4.5, alpha_init=0.2)
    assert loss.log_alpha.shape == (ACT,)
    torch.testing.assert_close(loss.target_entropy, torch.full((ACT,), -1.5))
    td = make_batch()
    fix_noise(loss)
    with torch.no_grad():  # the actor's last layer: component 0 saturated and narrow, 1 wide
        last = loss.actor_network_params["net", "layers", "2"]
        last["weight"].zero_()
        last["bias"].copy_(torch.tensor([6.0, 0.0, 0.0, -3.0, 1.0, -2.0]))  # loc, then log_std
    out = loss(td)
    entropy = torch.stack([out[f"entropy_{k}"] for k in range(ACT)])
    assert entropy[0] < -1.5 < entropy[1]
    torch.testing.assert_close(entropy.sum(), out["entropy"], rtol=1e-5, atol=1e-5)
    (grad,) = torch.autograd.grad(out["loss_alpha"], [loss.log_alpha])
    assert grad[0] < 0 < grad[1]  # gradient descent raises alpha_0 and lowers alpha_1
    assert set(loss.out_keys) >= {"alpha_0", "entropy_2"}
    with torch.no_grad():
        loss.log_alpha.copy_(torch.tensor([0.1, 0.5, 2.0]).log())
    torch.testing.assert_close(out["alpha"], torch.tensor(0.2))  # the mean of the weights
    torch.testing.assert_close(loss(td)["alpha_2"], torch.tensor(2.0))
    # the fused pass of training: the same values
    sep, fus = loss(td), loss(td, fused=True)
    for key in sep.keys():
        torch.testing.assert_close(fus[key], sep[key], rtol=1e-5, atol=1e-6, msg=key)


def test_equal_per_component_alphas_are_one_alpha():
    one, _ = make_loss(alpha_init=0.3, target_entropy=-4.5)
    each, _ = make_loss(alpha_init=0.3, target_entropy=-4.5, alpha_per_component=True)
    td = make_batch()
    noise = fix_noise(one)
    each._draw_noise = lambda *a, **k: noise
    a, b = one(td), each(td)
    for key in ("loss_qvalue", "loss_actor", "loss_competitor", "entropy", "alpha"):
        torch.testing.assert_close(b[key], a[key], msg=key)
    # the summed alpha loss's gradient is the sum of the per-component ones
    (g_one,) = torch.autograd.grad(a["loss_alpha"], [one.log_alpha])
    (g_each,) = torch.autograd.grad(b["loss_alpha"], [each.log_alpha])
    torch.testing.assert_close(g_each.sum(), g_one)
