"""lcsim plot: charts of a sweep CSV (written by hand here: plotting never runs SUMO)."""

from __future__ import annotations

import pytest
from png_support import assert_png

from runner.cli import main
from runner.results import SUMMARY_COLUMNS, write_rows


def sweep_csv(path, keys: dict[str, list[float]], seeds=(1, 2, 3)):
    """A sweep summary CSV in runner.batch.sweep's format, with plausible metric values."""
    import itertools

    rows = []
    names = list(keys)
    for i, (point, seed) in enumerate(itertools.product(itertools.product(*keys.values()), seeds)):
        v = dict(zip(names, point, strict=True))
        first = point[0]
        rows.append({
            "run_id": i, "seed": seed, **v,
            "status": ["completed", "changed", "no_change", "collision"][(i + seed) % 4],
            "message": "", "min_ttc_s": 2.0 + first / 10 + seed, "min_gap_m": first / 2 + seed,
            "max_fa": 1.5 + 0.1 * seed, "min_lon_acc": -1.0 - 0.2 * seed, "max_lat_acc": 0.9,
            "lc_duration_s": 6.25, "collisions": 0,
        })  # fmt: skip
    write_rows(path, ["run_id", "seed", *names, *SUMMARY_COLUMNS], rows)
    return path


@pytest.mark.parametrize(
    "name, keys, charts",
    [
        # two swept keys: heatmaps over them
        ("grid", {"lead.gap": [20.0, 40.0, 60.0], "ego.speed": [25, 30]}, "heatmaps"),
        # one: the metrics against it
        ("line", {"traffic.flow": [0.0, 600.0, 1200.0, 1800.0]}, "metrics"),
    ],
)
def test_the_charts_of_a_sweep_and_its_status(tmp_path, name, keys, charts):
    csv = sweep_csv(tmp_path / f"{name}.csv", keys)
    out = tmp_path / "out"
    assert main(["plot", str(csv), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [f"{name}_{charts}.png", f"{name}_status.png"]
    for p in out.iterdir():
        assert_png(p)


def test_random_samples_are_binned(tmp_path):
    values = [10.0 + 0.37 * k for k in range(40)]
    csv = sweep_csv(tmp_path / "rand.csv", {"target.lag_gap": values, "lead.gap": [20.0, 40.0]},
                    seeds=(1,))  # fmt: skip
    assert main(["plot", str(csv), "--out", str(tmp_path / "o")]) == 0
    assert_png(tmp_path / "o" / "rand_heatmaps.png")


@pytest.mark.parametrize(
    "content, needle",
    [
        (None, "no such sweep CSV file"),
        ("run_id,seed,status,message\n0,1,completed,\n", "no swept keys"),
        ("a,b\n1,2\n", "not a sweep summary CSV"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, content, needle):
    csv = tmp_path / "s.csv"
    if content is not None:
        csv.write_text(content)
    assert main(["plot", str(csv), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lcsim: error: ") and needle in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()
