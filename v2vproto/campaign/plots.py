"""Figures of a campaign report (PNG, matplotlib's Agg backend, no display).

- ``<metric>_vs_density.png`` for PRR, latency p95 and deadline-miss rate:
  the metric against density, one line per impairment class, each point
  the mean at that (class, density) with its 95 % t interval as an error
  bar; the replicates are the seeds, each the mean of its runs over the
  other factors (paired, never pooled as independent runs: CMP-007);
- ``context_*_vs_density.png`` for the context-update task (CTX-012): the
  V2V gain over strategic propagation alone and the mean awareness delays,
  one line per context class (the ``scenario`` factor, context-C0..C3);
- ``faults.png``: rejections and bad accepts per run, per fault class, one
  bar per authentication setting, with 95 % t intervals.

A figure is made only when the table has the columns and at least one value
for it; :func:`make_plots` returns the files written.  Existing files are
never overwritten unless ``force``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .stats import Estimate, levels, summarize

_NONE = Estimate(0, None, None, None, None)

__all__ = ["DENSITY_PLOTS", "FAULT_METRICS", "PlotError", "density_series", "fault_bars", "make_plots", "planned_plots"]

#: (column, axis label, file name, the factor with one line each) of the
#: density plots.
DENSITY_PLOTS = (
    ("prr", "packet reception ratio", "prr_vs_density.png", "impairment"),
    ("latency_p95_ms", "latency p95 (ms)", "latency_p95_vs_density.png", "impairment"),
    ("deadline_miss_rate", "deadline-miss rate", "deadline_miss_vs_density.png", "impairment"),
    # the congestion task's paired differences, prioritisation on - off (spec/congestion.md)
    ("d_p95_coord_ms", "coordination latency p95, on - off (ms)", "congestion_p95_coord_vs_density.png", "impairment"),
    ("d_miss_coord", "coordination deadline misses, on - off", "congestion_miss_coord_vs_density.png", "impairment"),
    ("d_age_mean_ms", "beacon information age, on - off (ms)", "congestion_age_vs_density.png", "impairment"),
    ("d_prr", "PRR, on - off", "congestion_prr_vs_density.png", "impairment"),
    # the context-update task (spec/traces.md CTX-012), one line per context class
    ("v2v_gain_s", "V2V gain over strategic only (s)", "context_gain_vs_density.png", "scenario"),
    ("awareness_combined_s", "awareness delay, strategic and V2V (s)", "context_awareness_vs_density.png", "scenario"),
    ("awareness_strategic_s", "awareness delay, strategic only (s)", "context_awareness_strategic_vs_density.png", "scenario"),
)
#: (column, axis label) of the per-fault-class bars.
FAULT_METRICS = (("rejected", "rejections per run"), ("bad_accepts", "bad accepts per run"))
FAULT_FILE = "faults.png"


class PlotError(Exception):
    """The plots cannot be written (existing files, unwritable directory)."""


def _has(rows: Sequence[Mapping[str, Any]], column: str) -> bool:
    return any(r.get(column) is not None for r in rows)


def planned_plots(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The file names :func:`make_plots` would write for these rows."""
    ok = [r for r in rows if r.get("status") == "ok"]
    names = [name for col, _, name, _ in DENSITY_PLOTS if _has(ok, col)]
    if any(_has(ok, col) for col, _ in FAULT_METRICS):
        names.append(FAULT_FILE)
    return names


def make_plots(rows: Sequence[Mapping[str, Any]], out_dir: str | Path, *, force: bool = False, confidence: float = 0.95) -> list[Path]:
    """Write the report's figures into ``out_dir`` (created if missing)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("status") == "ok"]
    out = Path(out_dir)
    names = planned_plots(ok)
    if out.exists() and not out.is_dir():
        raise PlotError(f"{out}: exists and is not a directory")
    clash = [n for n in names if (out / n).exists()]
    if clash and not force:
        raise PlotError(f"{out}: already holds {', '.join(clash)} (use --force to overwrite)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlotError(f"{out}: cannot create ({exc.strerror})") from None

    written: list[Path] = []
    for col, label, name, by in DENSITY_PLOTS:
        if name not in names:
            continue
        fig, ax = plt.subplots(figsize=(7.2, 4.2), dpi=110)
        for imp, points in density_series(ok, col, confidence, by=by).items():
            xs = [d for d, _ in points]
            ys = [e.mean for _, e in points]
            lo = [e.mean - (e.ci_low if e.ci_low is not None else e.mean) for _, e in points]
            hi = [(e.ci_high if e.ci_high is not None else e.mean) - e.mean for _, e in points]
            if xs:
                ax.errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=3, label=str(imp))
        ax.set_xlabel("density (vehicles/km²)")
        ax.set_ylabel(label)
        ax.set_title(f"{label} against density ({confidence:.0%} t intervals over seeds)")
        if col in ("prr", "deadline_miss_rate"):
            ax.set_ylim(-0.02, 1.02)
        ax.grid(True, alpha=0.3)
        ax.legend(title=by, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        written.append(_save(fig, out / name, plt))

    if FAULT_FILE in names:
        written.append(_fault_plot(ok, out / FAULT_FILE, plt, confidence))
    return written


def density_series(
    rows: Sequence[Mapping[str, Any]], column: str, confidence: float = 0.95, *, by: str = "impairment"
) -> dict[Any, list[tuple[float, Estimate]]]:
    """The points of a density plot: per level of ``by`` (the impairment
    class, or the context class for the context task), (density, estimate)
    pairs in density order, from :func:`.stats.summarize` over (by, density),
    the same path as the report's tables: the runs of one seed across the
    other factors are one replicate [CMP-007]."""
    out: dict[Any, list[tuple[float, Estimate]]] = {}
    for cell in summarize(rows, [column], by=(by, "density"), confidence=confidence):
        e = cell["metrics"][column]
        if e.mean is not None:
            out.setdefault(cell[by], []).append((cell["density"], e))
    return out


def fault_bars(rows: Sequence[Mapping[str, Any]], column: str, confidence: float = 0.95) -> dict[tuple[Any, Any], Estimate]:
    """The bars of the fault figure: (fault, auth) -> estimate, through the
    same path (:func:`.stats.summarize` over fault and authentication)."""
    return {
        (cell["fault"], cell["auth"]): cell["metrics"][column]
        for cell in summarize(rows, [column], by=("fault", "auth"), confidence=confidence)
    }


def _fault_plot(ok: Sequence[Mapping[str, Any]], path: Path, plt: Any, confidence: float) -> Path:
    faults = levels(ok, "fault")
    auths = levels(ok, "auth")
    metrics = [(c, label) for c, label in FAULT_METRICS if _has(ok, c)]
    fig, axes = plt.subplots(1, len(metrics), figsize=(5.2 * len(metrics), 4.2), dpi=110, squeeze=False)
    width = 0.8 / max(len(auths), 1)
    for ax, (col, label) in zip(axes[0], metrics):
        bars = fault_bars(ok, col, confidence)
        for j, auth in enumerate(auths):
            est = [bars.get((f, auth), _NONE) for f in faults]
            xs = [i + (j - (len(auths) - 1) / 2) * width for i in range(len(faults))]
            ys = [e.mean or 0.0 for e in est]
            err = [[(e.mean - e.ci_low) if e.ci_low is not None and e.mean is not None else 0.0 for e in est],
                   [(e.ci_high - e.mean) if e.ci_high is not None and e.mean is not None else 0.0 for e in est]]
            ax.bar(xs, ys, width=width, yerr=err, capsize=3, label="auth on" if auth else "auth off")
        ax.set_xticks(range(len(faults)))
        ax.set_xticklabels([str(f) for f in faults], rotation=30, ha="right")
        ax.set_ylabel(label)
        ax.set_title(f"{label} by fault class")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend()
    return _save(fig, path, plt)


def _save(fig: Any, path: Path, plt: Any) -> Path:
    """Write the figure whole or not at all: a temporary file beside it, renamed."""
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        fig.savefig(tmp, format="png")
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise PlotError(f"{path}: cannot write ({exc.strerror})") from None
    finally:
        plt.close(fig)
    return path
