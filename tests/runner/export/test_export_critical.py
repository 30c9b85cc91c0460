"""``lcsim sweep|search --export-critical N``: the most critical runs of a batch run again into
run folders whose summary is the batch's row, and exported."""

from __future__ import annotations

import csv
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from export_support import lcsim

from runner.batch.search import Criticality, critical_paths

xmlschema = pytest.importorskip("xmlschema")
pytest.importorskip("scenariogeneration")

from runner.export.openscenario import schema_dir  # noqa: E402

pytestmark = pytest.mark.sumo

BASE = "[scenario]\nduration = 10.0\n"
#: two runs: B far ahead, and B close and slow (the more critical one)
SWEEP = (
    'base = "base.toml"\nseeds = [3]\n[grid]\n"lead.gap" = [60.0, 15.0]\n"lead.speed" = [25.0]\n'
)
SEARCH = """\
base = "base.toml"
seeds = [3]
[random]
"lead.gap" = [15.0, 60.0]
[search]
budget = 2
batch = 2
startup = 2
top = 2
seed = 5
"""


def rows_of(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def batch_file(folder: Path, text: str) -> Path:
    (folder / "base.toml").write_text(BASE)
    path = folder / "batch.toml"
    path.write_text(text)
    return path


def check_exported(out_csv: Path, rows: list[dict[str, str]]) -> None:
    """The most critical row's scenario file, its run folder (the same summary but wall_s) and
    its OpenSCENARIO files (valid)."""
    (toml,) = [p for p in critical_paths(out_csv, 2) if p.is_file()][:1]
    best = max(rows, key=lambda r: Criticality().score(r))
    assert f"run_id {best['run_id']}," in toml.read_text().splitlines()[0]
    folder = toml.with_suffix("")
    (again,) = rows_of(folder / "run" / "summary.csv")
    for column, value in again.items():
        if column not in ("run_id", "wall_s"):
            assert value == best[column], column
    xosc = folder / "openscenario" / "scenario.xosc"
    xmlschema.XMLSchema(str(schema_dir() / "OpenSCENARIO_1_2.xsd")).validate(str(xosc))
    ego = ET.parse(xosc).getroot().find(".//Private[@entityRef='ego']//AbsoluteTargetSpeed")
    assert float(ego.get("value")) == pytest.approx(27.778)
    assert not (folder.parent / f"{out_csv.stem}_critical_2").exists()  # N = 1


@pytest.mark.parametrize("command, text", [("sweep", SWEEP), ("search", SEARCH)])
def test_a_batch_exports_its_most_critical_run(tmp_path, command, text):
    # two runs either way: the sweep's grid, the search's budget of two points
    batch = batch_file(tmp_path, text)
    out = tmp_path / f"{command}.csv"
    p = lcsim(command, str(batch), "--out", str(out), "--workers", "1", "--no-progress",
              "--export-critical", "1")  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert "exported" in p.stdout
    rows = rows_of(out)
    assert len(rows) == 2
    check_exported(out, rows)


@pytest.mark.parametrize("n", ["-1", "3"])
def test_a_bad_count_is_refused_before_any_run(tmp_path, n):
    search = batch_file(tmp_path, SEARCH)
    out = tmp_path / "search.csv"
    p = lcsim("search", str(search), "--out", str(out), "--export-critical", n)
    assert p.returncode == 2
    assert p.stderr.startswith("lcsim: error: --export-critical") and "[1, 2]" in p.stderr
    assert not out.exists()
