"""The verdict's bookkeeping without SUMO: ``lcsim search`` ranks a preventable collision above
one the reference driver does not avoid either, and a sweep's report counts the preventable
collisions (its failures). The verdict itself runs in SUMO: ``test_r157_sumo.py``."""

from __future__ import annotations

import io
import textwrap
import tomllib

from runner.batch.search import Criticality
from runner.batch.sweep import parse_sweep, run_sweep
from runner.results import SUMMARY_COLUMNS
from runner.sim.metrics import judge


def collision_row(preventable: object, **metrics: object) -> dict[str, object]:
    return {"status": "collision", "collisions": 1, "preventable": preventable, **metrics}


def test_a_preventable_collision_ranks_above_every_one_the_reference_has_too():
    score = Criticality().score
    # the unpreventable one as critical as a run can be, the preventable one as mild
    worst = collision_row(False, min_ttc_s=0.0, min_gap_m=0.0, min_lon_acc=-10.0)
    mild = collision_row(True)
    assert score(mild) > score(worst) > score(collision_row(None))  # noqa: PLR2004
    assert score(collision_row("True")) == score(mild)  # a CSV cell counts as the value
    # a row without a collision is never preventable, whatever the cell says
    assert score({"status": "completed", "collisions": 0, "preventable": True}) == 0.0


def test_judge_runs_the_reference_only_after_a_collision():
    asked: list[str] = []

    def reference(name: str) -> dict[str, object]:
        asked.append(name)
        return {"status": "no_change"}

    from runner.config import load_scenario

    sc = load_scenario(None, ["scenario.reference=fsm"])
    calm = {"status": "completed", "message": ""}
    judge(sc, calm, "planner", reference)
    assert asked == [] and calm["preventable"] is None and calm["reference"] == "fsm"
    hit = {"status": "collision", "message": "collision with lead"}
    judge(sc, hit, "planner", reference)
    assert asked == ["fsm"] and hit["preventable"] is True
    own = {"status": "collision", "message": "collision with lead"}
    judge(sc, own, "fsm", reference)  # the reference itself collided: no second run
    assert asked == ["fsm"] and own["preventable"] is False


def test_judge_keeps_the_run_when_the_reference_run_fails():
    def broken(name: str) -> dict[str, object]:
        raise RuntimeError("SUMO could not insert ['ego']")

    from runner.config import load_scenario

    hit = {"status": "collision", "message": "collision with lead"}
    judge(load_scenario(None), hit, "planner", broken)
    assert hit["status"] == "collision" and hit["preventable"] is None
    assert "cchdm run that judges it failed" in hit["message"]


def verdict_run(scenario):
    """A deterministic row: a collision for short gaps, preventable for the shortest."""
    gap = scenario.lead.gap
    row = {c: None for c in SUMMARY_COLUMNS}
    row |= {"status": "collision" if gap < 30 else "completed", "message": "", "collisions": 0}
    if gap < 30:
        row |= {"collisions": 1, "preventable": gap < 20, "reference": "cchdm"}
    return row


def test_a_sweeps_report_counts_the_preventable_collisions(tmp_path):
    text = textwrap.dedent("""\
        seeds = [1, 2]
        [grid]
        "lead.gap" = [10.0, 25.0, 40.0]
    """)
    sweep = parse_sweep(tomllib.loads(text), tmp_path / "s.toml")
    report = run_sweep(
        sweep, tmp_path / "out.csv", workers=1, run_fn=verdict_run, progress=False,
        stream=io.StringIO(),
    )  # fmt: skip
    assert report.counts["collision"] == 4 and report.preventable == 2  # noqa: PLR2004
    line = next(x for x in report.table().splitlines() if x.startswith("preventable"))
    assert line.split()[1] == "2" and "of 4 collisions" in line
