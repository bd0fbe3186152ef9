"""Markdown tables of the benchmark results (``bench/results/*.json``) for docs/performance.md.

Usage: ``python bench/tables.py [update|train|ensemble|plot|compare BEFORE.json AFTER.json]``
(``plot`` draws docs/images/performance/*.png).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def _load(name: str) -> dict:
    return json.loads((RESULTS / f"{name}.json").read_text())


def update_table(data: dict | None = None) -> str:
    d = data or _load("update")
    widths = sorted({r["width"] for r in d["results"]})
    lines = [f"fp32 matmul rate: {d['matmul_gflop_per_s']['before']:.1f} / "
             f"{d['matmul_gflop_per_s']['after']:.1f} GFLOP/s (before / after the cells), "
             f"{d['threads']} threads, minibatch {d['batch_size']}", "",
             "| cell, group (agents) | algorithm | " + " | ".join(
                 f"width {w}: updates/s (share of matmul rate)" for w in widths) + " |",
             "|---|---|" + "---|" * len(widths)]
    shared = [r for r in d["results"] if r["share_params"]]
    keys = []
    for r in shared:
        k = (r["cell"], r["group"], r["n_agents"], r["algorithm"])
        if k not in keys:
            keys.append(k)
    for cell, group, n, algo in keys:
        cells = []
        for w in widths:
            m = [r for r in shared if (r["cell"], r["group"], r["algorithm"], r["width"])
                 == (cell, group, algo, w)]
            cells.append(f"{m[0]['updates_per_s']:.1f} ({m[0]['share_of_matmul_rate']:.0%})"
                         if m else "")
        lines.append(f"| {cell}, {group} ({n}) | {algo} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def growth_table(data: dict | None = None) -> str:
    d = data or _load("update")
    lines = ["| algorithm | parameters | " + " | ".join(
        f"{n} agents" for n in d["growth_with_agents"][0]["seconds_per_update"]) +
        " | exponent |", "|---|---|" + "---|" * (len(d["growth_with_agents"][0]
                                                   ["seconds_per_update"]) + 1)]
    for g in d["growth_with_agents"]:
        lines.append(f"| {g['algorithm']} | {'shared' if g['share_params'] else 'per agent'} | "
                     + " | ".join(f"{1e3 * t:.0f} ms" for t in g["seconds_per_update"].values())
                     + f" | {g['exponent']:.2f} |")
    return "\n".join(lines)


def train_table() -> str:
    d = _load("train")
    lines = ["| cell | frames/s | updates/s per group | BenchMARL | collection | updates | "
             "other |", "|---|---|---|---|---|---|---|"]
    for r in d["results"]:
        ref = r.get("benchmarl_steps_per_s")
        lines.append(f"| {r['cell']} | {r['frames_per_s']:.0f} | {r['updates_per_s']:.1f} | "
                     f"{ref if ref else ''} | {r['collect_s'] / r['wall_time_s']:.1%} | "
                     f"{r['update_s'] / r['wall_time_s']:.1%} | {r['other_share']:.1%} |")
    return "\n".join(lines)


def ensemble_table() -> str:
    d = _load("ensemble")
    impls = list(dict.fromkeys(r["implementation"] for r in d["results"]))
    lines = ["| agents | parameters | " + " | ".join(impls) + " |",
             "|---|---|" + "---|" * len(impls)]
    keys = list(dict.fromkeys((r["agents"], r["share_params"]) for r in d["results"]))
    for n, share in keys:
        ms = {r["implementation"]: r["ms_per_forward_backward"] for r in d["results"]
              if (r["agents"], r["share_params"]) == (n, share)}
        lines.append(f"| {n} | {'shared' if share else 'per agent'} | " + " | ".join(
            f"{ms[i]:.2f} ms" if i in ms else "" for i in impls) + " |")
    return "\n".join(lines)


def compare_table(before: str, after: str, width: int = 256) -> str:
    b, a = json.loads(Path(before).read_text()), json.loads(Path(after).read_text())
    lines = ["| cell, group | algorithm | before: updates/s (share) | after | change |",
             "|---|---|---|---|---|"]
    for r in a["results"]:
        if r["width"] != width or not r["share_params"]:
            continue
        m = [x for x in b["results"] if x["share_params"] and x["width"] == width and
             (x["cell"], x["group"], x["algorithm"]) == (r["cell"], r["group"], r["algorithm"])]
        if not m:
            continue
        m = m[0]
        lines.append(f"| {r['cell']}, {r['group']} ({r['n_agents']}) | {r['algorithm']} | "
                     f"{m['updates_per_s']:.1f} ({m['share_of_matmul_rate']:.0%}) | "
                     f"{r['updates_per_s']:.1f} ({r['share_of_matmul_rate']:.0%}) | "
                     f"{r['updates_per_s'] / m['updates_per_s'] - 1:+.0%} |")
    return "\n".join(lines)


def plot(out_dir: Path = RESULTS.parent.parent / "docs" / "images" / "performance") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    d = _load("update")
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    colors = {"rcmac": "C0", "masac": "C1", "maddpg": "C2"}
    for g in d["growth_with_agents"]:
        n = [int(k) for k in g["seconds_per_update"]]
        t = [1e3 * v for v in g["seconds_per_update"].values()]
        style = "-" if g["share_params"] else "--"
        label = f"{g['algorithm']}, {'shared' if g['share_params'] else 'per agent'}"
        ax[0].plot(n, t, style, marker="o", color=colors.get(g["algorithm"]), label=label)
        ax[1].plot(n, [ti / ni for ti, ni in zip(t, n, strict=True)], style, marker="o",
                   color=colors.get(g["algorithm"]))
    ax[0].set(xscale="log", yscale="log", xlabel="hunters in the group",
              ylabel="ms per update", title="one update of the hunters (width 256)")
    ax[1].set(xscale="log", xlabel="hunters in the group", ylabel="ms per update per agent",
              title="per agent")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "update_growth.png", dpi=110)
    plt.close(fig)
    t = _load("train")["results"]
    fig, ax = plt.subplots(figsize=(9, 0.45 * len(t) + 1))
    labels = [r["cell"] for r in t]
    left = [0.0] * len(t)
    for key, color, name in (("collect_s", "C0", "collection"), ("update_s", "C1", "updates"),
                             ("other_s", "C3", "other")):
        share = [r[key] / r["wall_time_s"] for r in t]
        ax.barh(labels, share, left=left, color=color, label=name)
        left = [a + b for a, b in zip(left, share, strict=True)]
    ax.invert_yaxis()
    ax.set(xlabel="share of the training loop's wall time", xlim=(0, 1))
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "wall_time_split.png", dpi=110)
    plt.close(fig)
    print(f"wrote {out_dir}/update_growth.png, wall_time_split.png")


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "update"
    if what == "compare":
        print(compare_table(*sys.argv[2:4]))
    elif what == "plot":
        plot()
    elif what == "update":
        print(update_table() + "\n\n" + growth_table())
    else:
        print({"train": train_table, "ensemble": ensemble_table}[what]())
