"""DIR/figures/ of a sweep: success rate and formation error vs each axis, error CDF, rounds.

Against one axis the other axes are lines (one per scenario and combination of the others)
while that stays readable, else pooled per scenario. Success rates carry their 95 % Wilson
interval; formation error is the median with a whisker to the p95.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from swarm.sweep_results import axis_value, wilson
from swarm.sweep_row import RunRow, Scalar

MAX_LINES = 8


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_")


def _label(key: tuple[Scalar, ...], names: list[str]) -> str:
    return ", ".join(f"{n}={v}" if n else str(v) for n, v in zip(names, key, strict=True))


def _lines(rows: list[RunRow], axis: str) -> dict[str, dict[Scalar, list[RunRow]]]:
    """label -> axis value -> rows."""
    others = ["", *(p for p, _ in rows[0].point.overrides if p != axis)]

    def key(row: RunRow, pooled: bool) -> str:
        vals = dict(row.point.overrides)
        stem = Path(row.point.scenario).stem
        full = (stem, *(axis_value(vals[p]) for p in others[1:]))
        return stem if pooled else _label(full, others)

    pooled = len({key(r, False) for r in rows}) > MAX_LINES
    out: dict[str, dict[Scalar, list[RunRow]]] = {}
    for row in rows:
        x = axis_value(dict(row.point.overrides)[axis])
        out.setdefault(key(row, pooled), {}).setdefault(x, []).append(row)
    return out


def _axis_figure(rows: list[RunRow], axis: str, path: Path) -> None:
    import matplotlib.pyplot as plt

    values = list(dict.fromkeys(axis_value(dict(r.point.overrides)[axis]) for r in rows))
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    where = {v: (float(v) if numeric else float(i)) for i, v in enumerate(values)}  # type: ignore[arg-type]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6.5), dpi=90, sharex=True)
    lines = _lines(rows, axis)
    span = (max(where.values()) - min(where.values())) or 1.0
    for k, (label, by_x) in enumerate(lines.items()):
        dodge = (k - (len(lines) - 1) / 2) * 0.012 * span  # lines that coincide stay visible
        xs = [where[v] + dodge for v in by_x]
        rates, los, his, meds, p95s = [], [], [], [], []
        for members in by_x.values():
            ok = sum(r.outcome is not None and r.outcome.success for r in members)
            lo, hi = wilson(ok, len(members))
            rate = ok / len(members)
            rates.append(rate)
            los.append(max(0.0, rate - lo))  # rounding may put the bound a hair past the rate
            his.append(max(0.0, hi - rate))
            errs = [e for r in members if r.outcome and (e := r.outcome.formation_error_m) is not None]
            meds.append(float(np.median(errs)) if errs else np.nan)
            p95s.append(float(np.percentile(errs, 95)) if errs else np.nan)
        top.errorbar(xs, rates, yerr=[los, his], marker="o", capsize=3, label=label)
        med = np.array(meds)
        bottom.errorbar(xs, med, yerr=[np.zeros_like(med), np.array(p95s) - med], marker="o", capsize=3)
    top.set_ylabel("success rate (95 % Wilson)")
    top.set_ylim(-0.05, 1.05)
    top.legend(fontsize=7)
    bottom.set_ylabel("formation error m (median, p95)")
    bottom.set_xlabel(axis)
    if not numeric:
        bottom.set_xticks(list(where.values()), [str(v)[:24] for v in values], fontsize=7, rotation=15)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _cdf(rows: list[RunRow], path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=90)
    for scenario in dict.fromkeys(r.point.scenario for r in rows):
        errs = np.sort(
            [
                r.outcome.formation_error_m
                for r in rows
                if r.point.scenario == scenario and r.outcome and r.outcome.formation_error_m is not None
            ]
        )
        if len(errs):
            ax.step(errs, np.arange(1, len(errs) + 1) / len(errs), where="post", label=scenario)
    ax.set_xlabel("formation error m (largest formation_error_max_m of the judged commands)")
    ax.set_ylabel("share of runs")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _rounds(rows: list[RunRow], path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=90)
    by_scenario = {
        s: [
            n
            for r in rows
            if r.point.scenario == s and r.outcome and (n := r.outcome.comm_rounds) is not None
        ]
        for s in dict.fromkeys(r.point.scenario for r in rows)
    }
    top = max((max(v) for v in by_scenario.values() if v), default=1)
    bins = [k + 0.5 for k in range(top + 1)]
    ax.hist([v for v in by_scenario.values()], bins=bins, label=list(by_scenario))
    ax.set_xlabel("communication rounds (most of the judged commands)")
    ax.set_ylabel("runs")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_figures(rows: list[RunRow], axes: list[str], folder: Path) -> list[Path]:
    """Every figure of the sweep; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    folder.mkdir(parents=True, exist_ok=True)
    if not rows:
        return []
    written = []
    for axis in axes:
        path = folder / f"success_vs_{_slug(axis)}.png"
        _axis_figure(rows, axis, path)
        written.append(path)
    for name, draw in (("formation_error_cdf.png", _cdf), ("rounds_hist.png", _rounds)):
        draw(rows, folder / name)
        written.append(folder / name)
    return written
