"""Charts of a search CSV (``lcsim search``), drawn by ``lcsim plot`` (never runs SUMO).

Two charts besides the sweep's: the criticality of each run against its run number (how fast the
search found the critical runs), and the explored scenario space (pairs of the searched keys, each
run a dot coloured by its criticality, the critical runs ringed).
"""

from __future__ import annotations

import numpy as np

from runner.batch.critical import CRITICAL_TTC, is_critical
from runner.results import STATUSES
from runner.views.charts import LIMIT, STATUS_COLOURS, new_figure

#: At most this many searched keys in the pairs chart (the first ones, in file order).
MAX_PAIR_KEYS = 6


def is_search(df) -> bool:
    """Whether a summary DataFrame is a search's (it has the criticality column)."""
    return "criticality" in df.columns


def _critical_mask(df) -> np.ndarray:
    return np.array([is_critical(r) for r in df.to_dict("records")], dtype=bool)


def criticality_chart(df, title: str):
    """Criticality against the run number by status; the best so far; the critical runs so far."""
    import pandas as pd

    fig = new_figure(9.0, 4.2)
    ax = fig.add_subplot()
    run = df["run_id"].to_numpy(dtype=float)
    score = pd.to_numeric(df["criticality"], errors="coerce").to_numpy(dtype=float)
    for status in STATUSES:
        m = (df["status"] == status).to_numpy() & np.isfinite(score)
        if m.any():
            ax.scatter(run[m], score[m], s=14, color=STATUS_COLOURS[status], label=status,
                       edgecolors="none", zorder=3)  # fmt: skip
    critical = _critical_mask(df)
    if critical.any():
        ax.scatter(run[critical], score[critical], s=42, facecolors="none", edgecolors=LIMIT,
                   linewidths=0.9, label=f"critical (collision or TTC < {CRITICAL_TTC:g} s)",
                   zorder=4)  # fmt: skip
    best = np.fmax.accumulate(np.where(np.isfinite(score), score, -np.inf))
    ax.step(run, np.where(np.isfinite(best), best, np.nan), where="post", color="#333333",
            lw=1.0, label="most critical so far", zorder=2)  # fmt: skip
    ax.set_xlabel("run number (run_id)")
    ax.set_ylabel("criticality")
    count = ax.twinx()
    count.step(run, np.cumsum(critical), where="post", color=LIMIT, lw=1.0, ls="--")
    count.set_ylabel("critical runs so far", color=LIMIT)
    count.tick_params(axis="y", colors=LIMIT)
    count.spines["right"].set_visible(True)
    count.grid(False)
    from matplotlib.ticker import MaxNLocator

    count.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.legend(loc="upper left", bbox_to_anchor=(1.1, 1.0), fontsize=7.5)
    ax.set_title(
        f"{title}: criticality of each run ({len(df)} runs, {int(critical.sum())} critical)"
    )
    return fig


def space_chart(df, keys: list[str], title: str):
    """The explored scenario space: each pair of searched keys, dots coloured by criticality."""
    import pandas as pd

    shown = keys[:MAX_PAIR_KEYS]
    n = len(shown)
    score = pd.to_numeric(df["criticality"], errors="coerce").to_numpy(dtype=float)
    critical = _critical_mask(df)
    order = np.argsort(np.where(np.isfinite(score), score, -np.inf), kind="stable")
    finite = score[np.isfinite(score)]
    vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    size = 1.0 + 1.55 * n
    fig = new_figure(size + 1.0, size)
    axes = fig.subplots(n, n, squeeze=False)
    values = {k: pd.to_numeric(df[k], errors="coerce").to_numpy(dtype=float) for k in shown}
    image = None
    for i, ky in enumerate(shown):
        for j, kx in enumerate(shown):
            ax = axes[i][j]
            if j > i:
                ax.set_axis_off()
                continue
            if i == j:
                v = values[kx][np.isfinite(values[kx])]
                bins = np.linspace(v.min(), v.max(), 16) if v.size and v.max() > v.min() else 8
                ax.hist(v, bins=bins, color="#bbbbbb", label="all runs")
                if critical.any():
                    ax.hist(values[kx][critical], bins=bins, color=LIMIT, label="critical")
                ax.set_yticks([])
            else:
                x, y = values[kx][order], values[ky][order]
                image = ax.scatter(x, y, c=score[order], s=7, cmap="magma_r", vmin=vmin,
                                   vmax=vmax, edgecolors="none")  # fmt: skip
                if critical.any():
                    ax.scatter(values[kx][critical], values[ky][critical], s=22,
                               facecolors="none", edgecolors=LIMIT, linewidths=0.6)  # fmt: skip
            if i == n - 1:
                ax.set_xlabel(kx, fontsize=7.5)
            else:
                ax.tick_params(labelbottom=False)
            if j == 0 and i > 0:
                ax.set_ylabel(ky, fontsize=7.5)
            elif j > 0:
                ax.tick_params(labelleft=False)
            ax.tick_params(labelsize=6.5)
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.6, label="criticality")
    if critical.any():
        axes[0][0].legend(fontsize=6.5, loc="upper right")
    more = f"; first {n} of {len(keys)} keys" if len(keys) > n else ""
    fig.suptitle(
        f"{title}: the explored scenario space ({len(df)} runs; ringed: collision or "
        f"TTC < {CRITICAL_TTC:g} s{more})",
        fontsize=9.5,
    )
    return fig
