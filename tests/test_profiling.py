"""The FLOP count the benchmarks use, against the MLP formula written out by hand."""

import pytest
import torch

from rcmac.modules import AgentMLP
from rcmac.profiling import MatmulFlops, matmul_rate, mlp_flops


@pytest.mark.parametrize("share", [True, False])
def test_counted_flops_of_an_agent_mlp_match_the_formula(share):
    n, rows, d_in = 3, 10, 7
    net = AgentMLP(d_in, 2, n, share_params=share, num_cells=(16, 8), agent_id=False)
    x = torch.randn(rows, n, d_in)
    dims = [d_in, 16, 8, 2]
    with MatmulFlops() as f:
        y = net(x)
    assert f.flops == mlp_flops(dims, rows * n)  # 2 * 30 * (7*16 + 16*8 + 8*2)
    with MatmulFlops() as f:
        net(x).sum().backward()
    assert f.flops == mlp_flops(dims, rows * n, backward=True)
    x.requires_grad_(True)
    with MatmulFlops() as f:
        net(x).sum().backward()
    assert f.flops == mlp_flops(dims, rows * n, backward=True, input_grad=True)
    assert y.shape == (rows, n, 2)


def test_twin_critics_count_twice():
    net = AgentMLP(5, 1, 2, share_params=True, ensemble_size=2, num_cells=(4,), agent_id=False)
    with MatmulFlops() as f:
        net(torch.randn(6, 2, 5))
    assert f.flops == 2 * mlp_flops([5, 4, 1], 12)


def test_matmul_rate_is_a_plausible_flop_rate():
    rate = matmul_rate(128, seconds=0.1)
    assert 1e8 < rate < 1e14
