"""``lcsim plot SWEEP.csv``: charts of a finished sweep's summary CSV (never runs SUMO).

The swept keys are the columns between ``seed`` and ``status`` (runner.batch.sweep's format). With
two or
more keys: heatmaps over the first two (mean over seeds and any further keys per cell) of the share
of completed runs, the minimum TTC and gap, and the peak accelerations, and a chart of the runs by
status. With one key: the metrics against it, median with the inter-quartile and min-max bands over
seeds, and the same status chart. A key with more than ``MAX_LEVELS`` distinct values (random
samples) is binned into ``MAX_LEVELS`` equal-count bins.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from runner.config import ConfigError, check_input_file
from runner.results import STATUSES, add_command, counted, out_path
from runner.views import catalogue, charts
from runner.views.charts import STATUS_COLOURS, new_figure, save, style

DEFAULT_OUT = Path("results/plots")
MAX_LEVELS = 8
#: (column, title, unit) of the heatmaps
HEATMAPS = (
    ("completed", "share of runs completed", ""),
    ("min_ttc_s", "minimum TTC (mean over seeds)", "s"),
    ("min_gap_m", "minimum gap (mean over seeds)", "m"),
    ("max_fa", "peak $f_a$ (mean over seeds)", "m/s²"),
    ("min_lon_acc", "strongest braking x'' (mean over seeds)", "m/s²"),
    ("max_lat_acc", "peak |y''| (mean over seeds)", "m/s²"),
)
LINE_METRICS = (
    ("completed", "share of runs completed", ""),
    ("min_ttc_s", "minimum TTC", "s"),
    ("min_gap_m", "minimum gap", "m"),
    ("max_fa", "peak $f_a$", "m/s²"),
    ("min_lon_acc", "strongest braking x''", "m/s²"),
    ("max_lat_acc", "peak |y''|", "m/s²"),
)


def read_sweep(path: Path):
    """The sweep CSV as a DataFrame and its swept keys; ConfigError for a bad file."""
    import pandas as pd

    check_input_file(path, "sweep CSV file", "SWEEP.csv")
    try:
        df = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ConfigError(f"{path}: not a readable CSV ({first})", key="SWEEP.csv") from None
    cols = list(df.columns)
    missing = [c for c in ("run_id", "seed", "status") if c not in cols]
    if missing:
        raise ConfigError(
            f"{path}: not a sweep summary CSV (no column {', '.join(missing)}; expected "
            "run_id, seed, <swept keys>, status, ...)",
            key="SWEEP.csv",
        )
    keys = cols[cols.index("seed") + 1 : cols.index("status")]
    if not keys:
        raise ConfigError(
            f"{path}: no swept keys (no columns between 'seed' and 'status'): nothing to plot "
            "against; this looks like a single run's summary",
            key="SWEEP.csv",
        )
    if df.empty:
        raise ConfigError(f"{path}: the CSV has no runs", key="SWEEP.csv")
    df["completed"] = (df["status"] == "completed").astype(float)
    return df, keys


def _levels(df, key: str):
    """The column to group ``key`` by: its values, or equal-count bins of them (labels)."""
    import pandas as pd

    values = df[key]
    if values.nunique(dropna=True) <= MAX_LEVELS:
        return values
    numeric = pd.to_numeric(values, errors="coerce")
    bins = pd.qcut(numeric, MAX_LEVELS, duplicates="drop")
    return bins.map(lambda iv: f"{iv.mid:.3g}").astype(str)


def _span(values: np.ndarray, pad: float = 0.0) -> tuple[float, float]:
    """Limits covering ``values``, at least 0.1 (or 5 % of their size) wide, so that a metric that
    does not change is drawn as constant rather than as noise blown up to the full scale."""
    if values.size == 0:
        return 0.0, 1.0
    lo, hi = float(values.min()), float(values.max())
    least = max(0.1, 0.05 * max(abs(lo), abs(hi)))
    if hi - lo < least:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - least / 2, mid + least / 2
    extra = pad * (hi - lo)
    return lo - extra, hi + extra


def colour_scale(col: str) -> tuple[float, float, float, str]:
    """(red end, yellow, green end, what yellow is) of a heatmap's colours: the metric's
    threshold is yellow, a value as bad as the red end or worse is red, one as good as the green
    end or better is green, whatever the data's range (a 30-s TTC is green, a peak |y''| under
    its limit is not red). Thresholds: the critical TTC of ``lcsim search``, the planner's
    default D_s, a_max (f_a), a_min and a_emergency, and the lateral-acceleration limit."""
    from lcplanner.params import PlannerParams
    from runner.batch.critical import CRITICAL_TTC

    p = PlannerParams()
    lim = p.limits
    lat = lim.lat_acc_max if lim.lat_acc_max is not None else 1.0  # UN R79's, where switched off
    scales = {
        "completed": (0.0, 0.5, 1.0, "half"),
        "min_ttc_s": (0.0, CRITICAL_TTC, 3.0 * CRITICAL_TTC, f"critical TTC {CRITICAL_TTC:g} s"),
        "min_gap_m": (0.0, p.safety_distance, 4.0 * p.safety_distance,
                      f"D_s = {p.safety_distance:g} m"),
        "max_fa": (2.0 * lim.a_max, lim.a_max, 0.0, f"a_max = {lim.a_max:g} m/s²"),
        "min_lon_acc": (p.a_emergency, lim.a_min, 0.0, f"a_min = {lim.a_min:g} m/s²"),
        "max_lat_acc": (2.0 * lat, lat, 0.0, f"limit {lat:g} m/s²"),
    }  # fmt: skip
    return scales[col]


def _cell_text(v: float, col: str) -> str:
    """A heatmap cell's value: a share in per cent, whole numbers from 10 on (no "1.1e+02")."""
    if not np.isfinite(v):
        return "–"
    if col == "completed":
        return f"{v:.0%}"
    return f"{v:.0f}" if abs(v) >= 10.0 else f"{v:.2g}"


def _fmt(v: Any) -> str:
    if isinstance(v, float | np.floating):
        return f"{v:.4g}"
    return str(v)


def heatmaps(df, keys: list[str], title: str):
    """The 2 x 3 heatmaps over the first two swept keys."""
    kx, ky = keys[0], keys[1]
    g = df.assign(_x=_levels(df, kx), _y=_levels(df, ky))
    from matplotlib.colors import TwoSlopeNorm

    fig = new_figure(11.0, 6.6)
    axes = fig.subplots(2, 3).ravel()
    for ax, (col, name, unit) in zip(axes, HEATMAPS, strict=True):
        table = g.pivot_table(index="_y", columns="_x", values=col, aggfunc="mean")
        table = table.sort_index().sort_index(axis=1)
        data = table.to_numpy(dtype=float)
        red, yellow, green, what = colour_scale(col)
        # RdYlGn runs from red (low) to green (high): reversed where a higher value is worse
        cmap = "RdYlGn" if green > red else "RdYlGn_r"
        norm = TwoSlopeNorm(yellow, vmin=min(red, green), vmax=max(red, green))
        im = ax.imshow(
            np.ma.masked_invalid(data), origin="lower", aspect="auto", cmap=cmap, norm=norm
        )
        wide = data.shape[1] > 5
        ax.set_xticks(range(data.shape[1]), [_fmt(v) for v in table.columns],
                      rotation=45 if wide else 0, ha="right" if wide else "center")  # fmt: skip
        ax.set_yticks(range(data.shape[0]), [_fmt(v) for v in table.index])
        ax.grid(False)
        small = 6 if wide else 7
        for (i, j), v in np.ndenumerate(data):
            ax.text(j, i, _cell_text(v, col), ha="center", va="center", fontsize=small)
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
        ax.set_title(name, fontsize=9)
        label = f"{unit or 'share'}; yellow: {what}"
        bar = fig.colorbar(im, ax=ax, shrink=0.85, label=label, extend="neither")
        bar.formatter.set_useOffset(False)  # type: ignore[attr-defined]  # a ScalarFormatter
    rest = f"; mean over {', '.join(keys[2:])} too" if len(keys) > 2 else ""
    fig.suptitle(f"{title}: {counted(len(df), 'run')}, {counted(df['seed'].nunique(), 'seed')} "
                 f"per point{rest} "
                 "('–': no value, e.g. no approach so no TTC)", fontsize=9.5)  # fmt: skip
    return fig


def status_chart(df, keys: list[str], title: str):
    """Runs by status: one stacked bar per grid point (or per level of the first key)."""
    import pandas as pd

    levels = [_levels(df, k) for k in keys[:2]]
    label = levels[0].astype(str) if len(levels) == 1 else (
        levels[0].astype(str) + "\n" + levels[1].astype(str)
    )  # fmt: skip
    if label.nunique() > 40:
        label = levels[0].astype(str)
    counts = pd.crosstab(label, df["status"]).reindex(columns=list(STATUSES), fill_value=0)
    counts = counts.loc[:, counts.sum() > 0]
    try:
        order = sorted(counts.index, key=lambda s: [float(p) for p in str(s).split("\n")])
    except ValueError:
        order = sorted(counts.index)
    counts = counts.loc[order]
    fig = new_figure(max(5.5, 0.42 * len(counts) + 2.5), 3.8)
    ax = fig.add_subplot()
    bottom = np.zeros(len(counts))
    pos = np.arange(len(counts))
    for status in counts.columns:
        v = counts[status].to_numpy(dtype=float)
        ax.bar(pos, v, bottom=bottom, color=STATUS_COLOURS[status], label=status, width=0.8)
        bottom += v
    ax.set_xticks(pos, counts.index, fontsize=7)
    names = keys[0] if len(keys) == 1 or label.equals(levels[0].astype(str)) else (
        f"{keys[0]} (top) / {keys[1]} (bottom)"
    )  # fmt: skip
    ax.set_xlabel(names)
    ax.set_ylabel("runs")
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7.5, title="status")
    ax.set_title(f"{title}: runs by status ({len(df)} runs)")
    return fig


def metric_lines(df, key: str, title: str):
    """Metrics against one swept key: median, IQR band and min-max band over seeds."""
    import pandas as pd

    x = pd.to_numeric(df[key], errors="coerce")
    numeric = x.notna().all()
    group = df.assign(_x=x if numeric else df[key].astype(str))
    fig = new_figure(10.5, 5.8)
    axes = fig.subplots(2, 3, sharex=True).ravel()
    for ax, (col, name, unit) in zip(axes, LINE_METRICS, strict=True):
        stats = group.groupby("_x")[col].agg(
            median="median", q1=lambda s: s.quantile(0.25), q3=lambda s: s.quantile(0.75),
            lo="min", hi="max", n="count",
        )  # fmt: skip
        xs = stats.index.to_numpy() if numeric else np.arange(len(stats))
        if col == "completed":
            share = group.groupby("_x")[col].mean()
            ax.plot(xs, share.to_numpy(), "o-", color="#2ca02c", label="share completed")
            ax.set_ylim(-0.05, 1.05)
        else:
            ax.fill_between(xs, stats["lo"], stats["hi"], color="#1f77b4", alpha=0.15, lw=0,
                            label="min–max over seeds")  # fmt: skip
            ax.fill_between(xs, stats["q1"], stats["q3"], color="#1f77b4", alpha=0.35, lw=0,
                            label="inter-quartile range")  # fmt: skip
            ax.plot(xs, stats["median"], "o-", color="#1f77b4", ms=3.5, label="median")
        if not numeric:
            ax.set_xticks(xs, stats.index, rotation=30)
        ax.set_title(name, fontsize=9)
        ax.set_ylabel(f"{name} [{unit}]" if unit else name)
        ax.ticklabel_format(axis="y", useOffset=False)
        if col != "completed":
            values = pd.to_numeric(group[col], errors="coerce").to_numpy(dtype=float)
            ax.set_ylim(*_span(values[np.isfinite(values)], pad=0.08))
    for ax in axes[3:]:
        ax.set_xlabel(key)
    axes[1].legend(fontsize=7, loc="best")
    fig.suptitle(
        f"{title}: metrics against {key} ({counted(len(df), 'run')}, "
        f"{counted(df['seed'].nunique(), 'seed')} per value; "
        "runs without a value, e.g. no TTC, are left out)",
        fontsize=9.5,
    )
    return fig


def write_plots(csv: Path, out: Path) -> list[Path]:
    """Write the charts of one sweep CSV into ``out``; returns the files written."""
    df, keys = read_sweep(csv)
    stem = csv.stem
    written = []
    with style():
        if len(keys) >= 2:
            written.append(save(heatmaps(df, keys, stem), out / f"{stem}_heatmaps.png"))
        else:
            written.append(save(metric_lines(df, keys[0], stem), out / f"{stem}_metrics.png"))
        written.append(save(status_chart(df, keys, stem), out / f"{stem}_status.png"))
        if catalogue.is_catalogue(keys):  # a sweep over ego.driver (examples/r157/catalogue)
            chart = catalogue.figure(df, keys, stem)
            written.append(save(chart, out / f"{stem}_catalogue.png"))
            table = out / f"{stem}_catalogue.md"
            table.write_text(catalogue.markdown(catalogue.table(df, keys), stem) + "\n")
            written.append(table)
        if "criticality" in df.columns:  # a search's CSV (lcsim search)
            from runner.views import search_plots

            chart = search_plots.criticality_chart(df, stem)
            written.append(save(chart, out / f"{stem}_criticality.png"))
            chart = search_plots.space_chart(df, keys, stem)
            written.append(save(chart, out / f"{stem}_space.png"))
    return written


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``lcsim plot``."""
    p = add_command(
        subparsers,
        "plot",
        main,
        help="charts of a sweep's summary CSV (heatmaps, status, metrics against a key)",
        description=(
            "Read a sweep's summary CSV (lcsim sweep --out FILE.csv) and draw: for two or more "
            "swept keys, heatmaps over the first two of the share of completed runs, the minimum "
            "TTC and gap and the peak accelerations (mean over seeds); for one swept key, the "
            "metrics against it with their spread over seeds; in both cases the runs by status."
        ),
        epilog="Example: lcsim plot results/sweep.csv --out results/plots",
    )
    p.add_argument("csv", type=Path, metavar="SWEEP.csv", help="a sweep summary CSV")
    p.add_argument("--out", type=out_path, default=DEFAULT_OUT, metavar="DIR",
                   help=f"output folder (default: {DEFAULT_OUT}/)")  # fmt: skip
    return p


def main(args: argparse.Namespace) -> int:
    """Handler of ``lcsim plot``."""
    read_sweep(args.csv)  # bad input is reported before any folder is made
    out = charts.out_dir(args.out)
    for path in write_plots(args.csv, out):
        print(path)
    return 0
