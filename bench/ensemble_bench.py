"""Per-agent networks three ways: a Python loop, torchrl's MultiAgentMLP (vmap), AgentMLP.

One forward and backward of an MLP per agent (input 64, two hidden layers of ``--width``,
output 8) on a minibatch of 256 rows per agent, for 1 to 32 agents, with one network per
agent and with one shared network: milliseconds per call. The loop runs ``n`` separate
``nn.Sequential`` networks; torchrl's ``MultiAgentMLP`` stacks their parameters and vmaps;
:class:`rcmac.modules.AgentMLP` (what rcmac uses) runs each layer as one batched matmul.
Writes ``bench/results/ensemble.json``.

Usage: ``python bench/ensemble_bench.py [--width 256] [--agents 1 4 7 16 32]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from torch import nn
from torchrl.modules import MultiAgentMLP

from rcmac.modules import AgentMLP

OUT = Path(__file__).resolve().parent / "results" / "ensemble.json"
IN, OUT_DIM, ROWS = 64, 8, 256


def ms_per_call(net_call, params, x, seconds: float) -> float:
    def step():
        for p in params:
            p.grad = None
        net_call(x).square().mean().backward()

    for _ in range(3):
        step()
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or n < 3:
        step()
        n += 1
    return 1e3 * (time.perf_counter() - start) / n


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--width", type=int, default=256)
    p.add_argument("--agents", type=int, nargs="+", default=[1, 4, 7, 16, 32])
    p.add_argument("--seconds", type=float, default=1.5)
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args()
    w, rows = args.width, []
    for n in args.agents:
        x = torch.randn(ROWS, n, IN)
        for share in (False, True):
            cells = {}
            if not share:
                loop = nn.ModuleList(nn.Sequential(nn.Linear(IN, w), nn.ReLU(), nn.Linear(w, w),
                                                   nn.ReLU(), nn.Linear(w, OUT_DIM))
                                     for _ in range(n))
                cells["python_loop"] = (
                    lambda x, m=loop: torch.stack([f(x[:, i]) for i, f in enumerate(m)], -2),
                    list(loop.parameters()))
            vm = MultiAgentMLP(IN, OUT_DIM, n, centralized=False, share_params=share, depth=2,
                               num_cells=w, activation_class=nn.ReLU)
            cells["torchrl_multiagent_mlp"] = (vm, list(vm.parameters()))
            am = AgentMLP(IN, OUT_DIM, n, share_params=share, num_cells=(w, w), agent_id=False)
            cells["rcmac_agent_mlp"] = (am, list(am.parameters()))
            for name, (call, params) in cells.items():
                ms = ms_per_call(call, params, x, args.seconds)
                rows.append({"agents": n, "share_params": share, "implementation": name,
                             "width": w, "ms_per_forward_backward": ms})
                print(f"n={n:2d} {'shared' if share else 'separate':8s} {name:24s} {ms:7.2f} ms",
                      flush=True)
    out = {"benchmark": "ensemble", "rows_per_agent": ROWS, "in": IN, "out": OUT_DIM,
           "threads": torch.get_num_threads(), "results": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
