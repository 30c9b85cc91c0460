"""``lcsim search``: the file, criticality, the optimiser loop, the scenario files, resume.

The runs use the cheap run functions of ``search_support.py`` (a known critical region, no SUMO);
the search in real SUMO is in ``test_search_sumo.py``.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import pytest
from batch_support import read_rows, without_wall
from search_support import killed_search, landscape_run

from runner.batch.search import (
    Criticality,
    batch_size,
    critical_paths,
    is_critical,
    run_search,
    scenario_toml,
)
from runner.batch.search_file import load_search, parse_search
from runner.cli import main as lcsim
from runner.config import ConfigError, load_scenario
from runner.results import SUMMARY_COLUMNS

SEARCH = """\
seeds = [1]
[random]
n = 40
"ego.speed" = [24.0, 32.0]
"target.lead_gap" = [5.0, 120.0]
"target.lead_speed" = [22.0, 36.0]
"target.lead_accel" = [-8.0, 0.0]
"planner.lon_order" = [4, 6]
[search]
seed = 3
batch = 8
top = 3
"""
KEYS = ["ego.speed", "target.lead_gap", "target.lead_speed", "target.lead_accel",
        "planner.lon_order"]  # fmt: skip


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def quiet(search, out, **kw):
    kw.setdefault("run_fn", landscape_run)
    kw.setdefault("workers", 2)
    return run_search(search, out, progress=False, stream=io.StringIO(), **kw)


# --- the file -------------------------------------------------------------------------------------


def search_error(tmp_path: Path, text: str, capsys) -> str:
    path = write(tmp_path / "search.toml", text)
    code = lcsim(["search", str(path), "--out", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith(f"lcsim: error: {path}: "), err
    assert not (tmp_path / "o.csv").exists()
    return err


RANGES = '[random]\n"ego.speed" = [20.0, 30.0]\n'


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("seed = [1]\n" + RANGES, "seed: unknown key (did you mean seeds?)"),
        ('[grid]\n"ego.speed" = [1.0]\n' + RANGES, "[grid]: a search explores [random] ranges"),
        ("seeds = [1]\n", "[random]: missing"),
        (RANGES + "[search]\nalgoritm = \"tpe\"\n", "search.algoritm: unknown key (did you mean search.algorithm?)"),  # noqa: E501
        (RANGES + '[search]\nalgorithm = "grid"\n', 'search.algorithm = "grid": must be one of "tpe", "cmaes", "random"'),  # noqa: E501
        (RANGES + "[search]\nbatch = 0\n", "search.batch = 0: must be an integer in [1, 10000]"),
        (RANGES + "[search]\nbudget = 2.5\n", "search.budget = 2.5: must be an integer in [1, "),
        (RANGES + "[search]\nseed = -1\n", "search.seed = -1: must be an integer in [0, "),
        (RANGES + "[search]\ntop = true\n", "search.top = true: must be an integer in [0, 1000]"),
        (RANGES + "[search.criticality]\nttc_weight = 1.0\n", "search.criticality.ttc_weight: unknown key"),  # noqa: E501
        (RANGES + "[search.criticality]\ngap = -1.0\n", "search.criticality.gap = -1.0: must be a number in [0, inf)"),  # noqa: E501
        (RANGES + "[search.criticality]\nttc_scale = 0\n", "search.criticality.ttc_scale = 0: must be a number in (0, inf)"),  # noqa: E501
        ('[random]\n"ego.speed" = [30.0, 20.0]\n', "ego.speed = [30.0, 20.0]: must be [low, high]"),
        ('[random]\n"ego.sped" = [20.0, 30.0]\n', "ego.sped: unknown key (did you mean ego.speed"),
        ('[random]\n"planner.mode" = [1, 2]\n', "[random] planner.mode: cannot be sampled"),
        (RANGES, "--budget N is required"),
        ('base = "nope.toml"\n' + RANGES, 'base = "nope.toml": no such file'),
        ("[random\n", "invalid TOML at line 1"),
    ],
)  # fmt: skip
def test_bad_search_files_exit_2_with_one_line(tmp_path, capsys, text, expected):
    assert expected in search_error(tmp_path, text, capsys)


def test_out_is_required_and_its_help_says_so(tmp_path, capsys):
    path = write(tmp_path / "s.toml", SEARCH)
    with pytest.raises(SystemExit) as info:
        lcsim(["search", str(path)])
    assert info.value.code == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("lcsim: error: ") and "required: --out" in line
    with pytest.raises(SystemExit):
        lcsim(["search", "--help"])
    usage = capsys.readouterr().out.split("\n\n")[0]
    assert " --out FILE.csv " in usage and "[--out" not in usage  # issue 25 item 8


def test_resume_with_a_smaller_budget_is_refused_and_keeps_the_critical_files(search, tmp_path):
    # issue 25 item 4: ranking only the budget's first rows would overwrite the critical
    # scenario files with a worse top list
    out = tmp_path / "s.csv"
    quiet(search, out, budget=16)
    files = sorted(tmp_path.glob("s_critical_*.toml"))
    before = {p: p.read_bytes() for p in [out, *files]}
    assert files
    with pytest.raises(ConfigError) as info:
        quiet(search, out, budget=8, resume=True)
    assert info.value.key == "--budget"
    assert str(info.value) == (
        f"{out}: --budget 8: the file holds 16 points, more than the budget; "
        "give --budget 16 or more to resume it"
    )
    assert {p: p.read_bytes() for p in before} == before
    assert sorted(tmp_path.glob("s_critical_*.toml")) == files
    assert quiet(search, out, budget=16, resume=True).ran == 0  # the same budget resumes


def test_a_sweep_file_with_random_ranges_is_a_search_file(tmp_path):
    search = load_search(write(tmp_path / "s.toml", SEARCH.split("[search]")[0]))
    assert search.keys == tuple(KEYS)
    assert search.settings.budget == 40  # [random] n
    assert search.settings.algorithm == "tpe" and search.settings.top == 5
    assert search.settings.criticality == Criticality()
    # without [search] seed, the file seeds the search (as it seeds a sweep's samples)
    again = load_search(write(tmp_path / "t.toml", SEARCH.split("[search]")[0]))
    assert again.settings.seed == search.settings.seed


def test_batches_have_a_run_for_every_worker():
    search = parse_search({"seeds": [1, 2], "random": {"ego.speed": [20.0, 30.0]},
                           "search": {"batch": 2}})  # fmt: skip
    assert batch_size(search, 1) == 2 and batch_size(search, 4) == 2
    assert batch_size(search, 6) == 3  # 3 points x 2 seeds: 6 runs for 6 workers


# --- criticality ----------------------------------------------------------------------------------


def row(**kw):
    base = {"status": "changed", "collisions": "0", "min_ttc_s": "", "min_gap_m": "30.0",
            "min_lon_acc": "-1.0"}  # fmt: skip
    return {**base, **kw}


def test_a_collision_outranks_every_run_without_one():
    c = Criticality()
    worst_near_miss = c.score(row(min_ttc_s="0.0", min_gap_m="0.0", min_lon_acc="-20.0"))
    mild_collision = c.score(row(status="collision", collisions="1", min_ttc_s="",
                                 min_gap_m="80.0", min_lon_acc="0.0"))  # fmt: skip
    assert worst_near_miss == pytest.approx(1.0)  # 0.5 + 0.3 + 0.2: every term at its maximum
    assert mild_collision > worst_near_miss


def test_each_term_grows_as_its_metric_gets_worse():
    c = Criticality()
    assert c.score(row(min_ttc_s="1.0")) > c.score(row(min_ttc_s="3.0")) > c.score(row())
    assert (
        c.score(row(min_gap_m="2.0")) > c.score(row(min_gap_m="20.0")) > c.score(row(min_gap_m=""))
    )
    assert (
        c.score(row(min_lon_acc="-7.0"))
        > c.score(row(min_lon_acc="-2.0"))
        > c.score(row(min_lon_acc="1.0"))
    )
    # a TTC of ttc_scale scores 1/e of its weight
    exact = c.score(row(min_ttc_s="2.0", min_gap_m="", min_lon_acc="0.0"))
    assert exact == pytest.approx(0.5 / math.e)


def test_weights_are_configurable_and_errors_have_no_score():
    only_braking = Criticality(collision=0.0, ttc=0.0, gap=0.0, braking=1.0, braking_scale=4.0)
    assert only_braking.score(row(status="collision", min_lon_acc="-2.0")) == pytest.approx(0.5)
    assert Criticality().score(row(status="error")) is None
    assert is_critical(row(min_ttc_s="1.9")) and not is_critical(row(min_ttc_s="2.0"))
    assert is_critical(row(status="collision"))


# --- the search -----------------------------------------------------------------------------------


@pytest.fixture
def search(tmp_path):
    return load_search(write(tmp_path / "search.toml", SEARCH))


def test_the_csv_has_the_sweeps_columns_then_criticality_in_run_order(search, tmp_path):
    out = tmp_path / "s.csv"
    report = quiet(search, out)
    rows = read_rows(out)
    assert report.ran == 40 and len(rows) == 40
    assert list(rows[0]) == ["run_id", "seed", *KEYS, *SUMMARY_COLUMNS, "criticality"]
    assert [r["run_id"] for r in rows] == [str(i) for i in range(40)]
    for r in rows:
        for key, (low, high) in search.ranges:
            assert low <= float(r[key]) <= high
        assert r["planner.lon_order"] in ("4", "5", "6")
        assert float(r["criticality"]) == Criticality().score(r)
        assert len(r["ego.speed"].replace(".", "").lstrip("0")) <= 7  # 7 significant digits


def test_same_file_same_csv_with_one_or_two_workers(search, tmp_path):
    quiet(search, tmp_path / "one.csv", workers=1)
    quiet(search, tmp_path / "two.csv", workers=2)
    assert without_wall(read_rows(tmp_path / "one.csv")) == without_wall(
        read_rows(tmp_path / "two.csv")
    )


def test_another_seed_proposes_other_points(tmp_path):
    a = load_search(write(tmp_path / "a.toml", SEARCH))
    b = load_search(write(tmp_path / "b.toml", SEARCH.replace("seed = 3", "seed = 4")))
    quiet(a, tmp_path / "a.csv", budget=8)
    quiet(b, tmp_path / "b.csv", budget=8)
    assert (
        read_rows(tmp_path / "a.csv")[0]["ego.speed"]
        != read_rows(tmp_path / "b.csv")[0]["ego.speed"]
    )


@pytest.mark.parametrize("algorithm", ["tpe", "cmaes"])
def test_the_search_finds_more_critical_runs_than_random_sampling(tmp_path, algorithm):
    """On the landscape, the learned batches concentrate on the critical corner."""
    text = SEARCH.replace("n = 40", "n = 80")
    found = {}
    for name in (algorithm, "random"):
        path = write(tmp_path / f"{name}.toml", text + f'algorithm = "{name}"\n')
        report = quiet(load_search(path), tmp_path / f"{name}.csv")
        found[name] = report.critical
    assert found[algorithm] >= 2 * max(found["random"], 1), found


def test_the_most_critical_runs_are_written_as_scenario_files(search, tmp_path):
    out = tmp_path / "s.csv"
    report = quiet(search, out)
    rows = {int(r["run_id"]): r for r in read_rows(out)}
    paths = critical_paths(out, 3)
    assert [p for p, _, _ in report.top] == paths and all(p.is_file() for p in paths)
    ranked = sorted(rows.values(), key=lambda r: (-float(r["criticality"]), int(r["run_id"])))
    assert [run_id for _, run_id, _ in report.top] == [int(r["run_id"]) for r in ranked[:3]]
    for path, run_id, _ in report.top:
        scenario = load_scenario(path)
        r = rows[run_id]
        assert scenario.scenario.seed == int(r["seed"])
        for key in KEYS:
            assert str(scenario.get(key)) == r[key]
        # run again from the file alone, the run gives the same row
        again = landscape_run(scenario)
        for column in ("status", "min_ttc_s", "min_gap_m", "min_lon_acc"):
            assert str(again[column]) == r[column]


def test_scenario_files_of_an_earlier_search_with_a_larger_top_are_removed(search, tmp_path):
    out = tmp_path / "s.csv"
    quiet(search, out, budget=8)
    assert all(p.is_file() for p in critical_paths(out, 3))
    fewer = load_search(write(tmp_path / "f.toml", SEARCH.replace("top = 3", "top = 1")))
    quiet(fewer, out, budget=8, overwrite=True)
    assert sorted(tmp_path.glob("s_critical_*.toml")) == critical_paths(out, 1)


def test_scenario_files_read_back_exactly(tmp_path):
    base = load_scenario(None).with_values(
        {
            "ego.speed": 0.1 + 0.2,
            "target.lead_gap": 12.5,
            "target.lead_speed": 25.0,
            "planner.mode": "optimal",
            "planner.lon_order": 5,
        }  # fmt: skip
    )
    path = write(tmp_path / "x.toml", scenario_toml(base, ["a comment"]))
    assert path.read_text().startswith("# a comment\n")
    assert load_scenario(path) == base
    assert "lag_gap" not in path.read_text()  # absent: no target-lane lag


def test_a_failing_run_is_an_error_row_and_the_search_goes_on(tmp_path):
    path = write(tmp_path / "s.toml", SEARCH)
    report = quiet(load_search(path), tmp_path / "s.csv",
                   run_fn=__import__("search_support").failing_landscape_run)  # fmt: skip
    rows = read_rows(tmp_path / "s.csv")
    errors = [r for r in rows if r["status"] == "error"]
    assert errors and len(rows) == 40 and report.counts["error"] == len(errors)
    assert all(float(r["target.lead_speed"]) > 31.0 and r["criticality"] == "" for r in errors)
    assert all(r["criticality"] != "" for r in rows if r["status"] != "error")


def test_an_existing_file_is_kept_unless_resume_or_overwrite(search, tmp_path):
    out = tmp_path / "s.csv"
    quiet(search, out, budget=8)
    with pytest.raises(ConfigError, match="exists; --resume"):
        quiet(search, out, budget=8)
    assert quiet(search, out, budget=8, overwrite=True).ran == 8
    assert quiet(search, out, budget=16, resume=True).ran == 8  # a larger budget goes on


def test_resume_refuses_the_file_of_another_search(search, tmp_path):
    out = tmp_path / "s.csv"
    quiet(search, out, budget=8)
    other = load_search(write(tmp_path / "o.toml", SEARCH.replace("seed = 3", "seed = 5")))
    with pytest.raises(ConfigError, match=r"\[search\] seed was 3, is 5; not resuming"):
        quiet(other, out, budget=16, resume=True)
    weights = load_search(write(tmp_path / "w.toml",
                                SEARCH + "[search.criticality]\nttc = 0.9\n"))  # fmt: skip
    with pytest.raises(ConfigError, match=r"\[search\] criticality.ttc was 0.5, is 0.9"):
        quiet(weights, out, budget=16, resume=True)
    # a row that is not what the optimiser proposes again (the fingerprint alone cannot see it)
    text = out.read_text().splitlines()
    cells = text[4].split(",")
    cells[2] = "24.5"
    out.write_text("\n".join([*text[:4], ",".join(cells), *text[5:]]) + "\n")
    with pytest.raises(ConfigError, match="run 3 has 3, 1, 24.5, .* the file is from another"):
        quiet(search, out, budget=16, resume=True)


def test_sigkill_part_way_then_resume_equals_the_uninterrupted_search(search, tmp_path):
    full, cut = tmp_path / "full.csv", tmp_path / "cut.csv"
    quiet(search, full)
    # Killed by its own 19th run (in the third batch of 8): a crash at a fixed point.
    killed_search(search.path, cut, 19, "search_support:killing_landscape_run")
    partial = read_rows(cut)
    assert 16 <= len(partial) < 40  # two batches told, the third cut short
    assert not critical_paths(cut, 1)[0].exists()
    report = quiet(search, cut, resume=True)
    assert report.ran == 40 - len(partial)
    assert without_wall(read_rows(cut)) == without_wall(read_rows(full))
    for a, b in zip(critical_paths(cut, 3), critical_paths(full, 3), strict=True):
        # the file names differ (cut.csv, cut_critical_*), nothing else: not the [cut_in] table
        text = a.read_text().replace("cut.csv", "full.csv").replace("cut_critical", "full_critical")
        assert text == b.read_text()


def test_lcsim_plot_draws_criticality_and_the_explored_space_of_a_search(search, tmp_path):
    from png_support import assert_png

    out = tmp_path / "s.csv"
    quiet(search, out, budget=16)
    assert lcsim(["plot", str(out), "--out", str(tmp_path / "plots")]) == 0
    names = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert names == ["s_criticality.png", "s_heatmaps.png", "s_space.png", "s_status.png"]
    for name in names:
        assert_png(tmp_path / "plots" / name)


def test_the_example_search_file_is_valid():
    example = Path(__file__).parents[2] / "examples" / "search.toml"
    search = load_search(example)
    assert len(search.keys) >= 6 and search.settings.budget == 100
    assert search.base.traffic.flow == 0.0 and search.base.scenario.duration == 20.0


def test_a_dask_local_cluster_gives_the_same_csv(search, tmp_path):
    import distributed  # noqa: F401  (dask[distributed] is in the test extra)

    quiet(search, tmp_path / "pool.csv", budget=16)
    quiet(search, tmp_path / "dask.csv", budget=16, scheduler="local")
    assert without_wall(read_rows(tmp_path / "dask.csv")) == without_wall(
        read_rows(tmp_path / "pool.csv")
    )


def test_a_point_that_breaks_a_rule_between_keys_is_an_error_row(tmp_path):
    text = ('seeds = [1]\n[random]\n"planner.t_min" = [3.0, 9.0]\n"planner.t_max" = [4.0, 10.0]\n'
            '"target.lead_gap" = [5.0, 120.0]\n"target.lead_speed" = [22.0, 36.0]\n'
            "[search]\nseed = 2\nbudget = 24\n")  # fmt: skip
    search = load_search(write(tmp_path / "s.toml", text))
    report = quiet(search, tmp_path / "s.csv")
    rows = read_rows(tmp_path / "s.csv")
    assert len(rows) == 24 and report.ran == len([r for r in rows if r["status"] != "error"])
    bad = [r for r in rows if float(r["planner.t_min"]) > float(r["planner.t_max"])]
    assert bad, "no point broke the rule: the test does not test it"
    for r in rows:
        if r in bad:
            assert r["status"] == "error" and r["message"].startswith("invalid point: ")
            assert "planner.t_min" in r["message"] and r["criticality"] == ""
        else:
            assert r["status"] != "error"
