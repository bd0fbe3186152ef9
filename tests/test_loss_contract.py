"""The contract every LossModule of the package (and the example plugin's) keeps, as
torchrl's own loss tests check it: each ``loss_*`` term moves only its own network, the
input tensordict is left as it was, ``set_keys`` renames the keys it reads and refuses
unknown ones, and a state_dict carries everything that decides the outputs."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from rcmac.modules import (
    CompetitorModel,
    CompetitorPrior,
    ConditionalActor,
    TwinQCritic,
    opponent_mask,
)
from rcmac.modules.baselines import DeterministicActor
from rcmac.objectives import RCMACLoss
from rcmac.objectives.policy_inference import PolicyInferenceLoss

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples" / "iddpg_plugin"))
from rcmac_iddpg import IDDPGLoss, LocalCritic  # noqa: E402

N, OBS, ACT, OTHER, STATE, B = 2, 5, 3, 6, 7, 8
SIZES = {"hunters": 2, "evader": 1}
NET = dict(share_params=False, num_cells=(16, 16))


def _rcmac(seed):
    torch.manual_seed(seed)
    return RCMACLoss(ConditionalActor(OBS, ACT, OTHER, N, **NET),
                     CompetitorModel(OBS, OTHER, N, **NET), CompetitorPrior(OBS, OTHER, N, **NET),
                     TwinQCritic(STATE, ACT, OTHER, N, **NET), group="hunters",
                     opponent_mask=opponent_mask(SIZES, "hunters", ACT))


def _inference(seed):
    torch.manual_seed(seed)
    return PolicyInferenceLoss(CompetitorModel(OBS, OTHER, N, **NET), group="hunters",
                               opponent_mask=opponent_mask(SIZES, "hunters", ACT))


def _iddpg(seed):
    torch.manual_seed(seed)
    return IDDPGLoss(DeterministicActor(OBS, ACT, N, **NET), LocalCritic(OBS, ACT, N, **NET),
                     group="hunters")


#: name -> (factory, each loss term's own network, a key to rename with set_keys)
LOSSES = {
    "rcmac": (_rcmac, {"loss_qvalue": "qvalue_network", "loss_actor": "actor_network",
                       "loss_competitor": "competitor_network", "loss_prior": "prior_network",
                       "loss_alpha": "log_alpha"}, "observation"),
    "policy_inference": (_inference, {"loss_approx_policy": "approx_policy_network"},
                         "other_action"),
    "iddpg": (_iddpg, {"loss_qvalue": "qvalue_network", "loss_actor": "actor_network"},
              "observation"),
}


@pytest.fixture(autouse=True)
def _quiet_target_warning():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="No target network updater")
        yield


def batch(seed=1):
    g = torch.Generator().manual_seed(seed)

    def u(*s):
        return torch.rand(*s, generator=g) * 1.8 - 0.9

    def r(*s):
        return torch.randn(*s, generator=g)

    return TensorDict({
        "hunters": {"observation": r(B, N, OBS), "action": u(B, N, ACT),
                    "other_action": u(B, N, OTHER)},
        "state": r(B, STATE),
        "next": {"hunters": {"observation": r(B, N, OBS), "reward": r(B, N, 1),
                             "terminated": torch.rand(B, N, 1, generator=g) < 0.3},
                 "state": r(B, STATE)},
    }, batch_size=[B])


def _touched(loss):
    out = {}
    for name, p in loss.named_parameters():
        net = name.split(".")[0].removesuffix("_params")
        out[net] = out.get(net, False) or (p.grad is not None and bool(p.grad.abs().sum() > 0))
    return out


@pytest.mark.parametrize("name", sorted(LOSSES))
def test_each_term_moves_only_its_own_network(name):
    make, own, _ = LOSSES[name]
    loss = make(0)
    td = batch()
    out = loss(td)
    assert {k for k in out.keys() if k.startswith("loss_")} == set(own)
    for key, net in own.items():
        loss.zero_grad(set_to_none=True)
        loss(td)[key].backward()
        touched = _touched(loss)
        assert touched[net], f"{key} does not reach {net}"
        assert not [n for n, t in touched.items() if t and n != net], f"{key} reaches others"
        for pname, p in loss.named_parameters():
            if pname.startswith("target_"):
                assert p.grad is None


@pytest.mark.parametrize("name", sorted(LOSSES))
def test_the_input_is_left_as_it_was(name):
    loss = LOSSES[name][0](0)
    td = batch()
    before = td.clone()
    loss(td)
    assert set(td.keys(True, True)) == set(before.keys(True, True))
    for key in before.keys(True, True):
        torch.testing.assert_close(td[key], before[key])


@pytest.mark.parametrize("name", sorted(LOSSES))
def test_set_keys_renames_and_refuses_unknown_names(name):
    make, _, key = LOSSES[name]
    loss = make(0)
    torch.manual_seed(3)
    reference = loss(batch())
    loss.set_keys(**{key: ("hunters", "renamed")})
    td = batch()
    for root in ((), ("next",)):
        value = td.get((*root, "hunters", key), None)
        if value is not None:
            td.set((*root, "hunters", "renamed"), td.pop((*root, "hunters", key)))
    torch.manual_seed(3)
    renamed = loss(td)
    for k in reference.keys():
        torch.testing.assert_close(renamed[k], reference[k], msg=k)
    with pytest.raises(ValueError, match="not an accepted tensordict key"):
        loss.set_keys(no_such_key="x")


@pytest.mark.parametrize("name", sorted(LOSSES))
def test_state_dict_carries_the_outputs(name):
    make = LOSSES[name][0]
    trained, fresh = make(0), make(7)
    with torch.no_grad():  # the online networks move away from their targets
        for pname, p in trained.named_parameters():
            if not pname.startswith("target_"):
                p.add_(0.1 * torch.randn_like(p))
    fresh.load_state_dict(trained.state_dict())
    td = batch()
    torch.manual_seed(5)
    a = trained(td)
    torch.manual_seed(5)
    b = fresh(td)
    for k in a.keys():
        torch.testing.assert_close(a[k], b[k], msg=k)
