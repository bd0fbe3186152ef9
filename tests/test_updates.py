"""The update's fused machinery (rcmac.algorithms.updates) against torch and torchrl:
per-network clipping as ``clip_grad_norm_``, the Polyak step as ``SoftUpdate.step``."""

import pytest
import torch
from torchrl.objectives import SoftUpdate

from rcmac.algorithms import FusedSoftUpdate, GroupSpec, build_algorithm, clip_grad_norms_

GROUP = GroupSpec("hunters", 2, 5, 3, 7, {"hunters": 2, "evader": 1})


def _algo(name, **cfg):
    torch.manual_seed(0)
    algo = build_algorithm({"name": name, "num_cells": [8, 8], **cfg}, GROUP, "cpu")
    g = torch.Generator().manual_seed(1)
    for params in algo._param_groups.values():
        for p in params:
            p.grad = torch.randn(p.shape, generator=g)
    return algo


@pytest.mark.parametrize("name", ["rcmac", "masac", "maddpg"])
def test_fused_clipping_matches_clip_grad_norm_per_network(name):
    cfg = {"grad_clip": 0.05, "grad_clip_per_network": {"qvalue": 1e6}}
    algo, twin = _algo(name, **cfg), _algo(name, **cfg)
    norms = algo.clipper()
    limits = twin.grad_clip_limits()
    assert set(limits) == set(twin._param_groups) and limits["qvalue"] == 1e6
    for i, (k, params) in enumerate(twin._param_groups.items()):
        ref = torch.nn.utils.clip_grad_norm_(params, limits[k])
        torch.testing.assert_close(norms[i], ref)
        for a, b in zip(algo._param_groups[k], params, strict=True):
            torch.testing.assert_close(a.grad, b.grad)


def test_clip_grad_norms_leaves_networks_without_a_limit_alone():
    a, b = torch.nn.Linear(3, 3), torch.nn.Linear(3, 3)
    for m in (a, b):
        for p in m.parameters():
            p.grad = torch.full_like(p, 10.0)
    before = [p.grad.clone() for p in b.parameters()]
    norms = clip_grad_norms_({"a": list(a.parameters()), "b": list(b.parameters())}, {"a": 1.0})
    assert norms[0] > 1 and norms[1] > 1  # the norms before clipping
    total = torch.sqrt(sum(p.grad.square().sum() for p in a.parameters()))
    torch.testing.assert_close(total, torch.tensor(1.0), atol=1e-5, rtol=0)
    assert all(torch.equal(p.grad, q) for p, q in zip(b.parameters(), before, strict=True))


@pytest.mark.parametrize("name", ["rcmac", "masac", "maddpg"])
def test_fused_soft_update_matches_torchrl_soft_update(name):
    algo, twin = _algo(name), _algo(name)
    assert isinstance(algo.target_updater, FusedSoftUpdate)
    reference = SoftUpdate(twin.loss, tau=algo.cfg.tau)  # torchrl's own, tensor by tensor
    for a in (algo, twin):  # the targets now differ from the online networks
        with torch.no_grad():
            for p in a.parameters():
                p.add_(1.0)
    algo.target_updater.step()
    reference.step()
    assert algo.target_updater._pairs[0], "no target tensors found"
    sa, sb = algo.state_dict(), twin.state_dict()
    assert list(sa) == list(sb)
    moved = 0
    for k in sa:
        torch.testing.assert_close(sa[k], sb[k], msg=k)
        moved += "target" in k
    assert moved > 0


def test_target_update_follows_a_loss_moved_after_the_first_update():
    spec = GroupSpec("hunters", 1, 5, 3, 7, {"hunters": 1, "evader": 1})
    algo = build_algorithm({"name": "rcmac", "num_cells": [8]}, spec, "cpu")
    algo.target_updater.step()  # caches the target tensors
    algo.loss.to(torch.float64)  # replaces them
    with torch.no_grad():
        for p in algo.loss.qvalue_network_params.values(True, True):
            p.add_(1.0)
    before = [t.clone() for t in algo.loss.target_qvalue_network_params.values(True, True)]
    algo.target_updater.step()
    after = list(algo.loss.target_qvalue_network_params.values(True, True))
    assert all(not torch.equal(a, b) for a, b in zip(after, before, strict=True))
