"""The road every run drives on: one straight two-lane edge along +x, built by netconvert.

The geometry constants below describe the committed ``sumo_net/highway.net.xml``;
``tests/runner/test_network.py`` checks them against SUMO and checks that :func:`build_network`
reproduces the committed file byte for byte.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from runner.road import LANE_WIDTH, N_LANES
from sumo_net import NET_DIR

EDGE_ID = "highway"
ROUTE_ID = "highway_route"  # the one route (this edge) that every vehicle follows

NOD_FILE = NET_DIR / "highway.nod.xml"
EDG_FILE = NET_DIR / "highway.edg.xml"

# netconvert writes a comment with a timestamp and the paths it was given; it has no option to
# leave it out, so build_network replaces it by this fixed text (XML comments may not hold "--").
HEADER = (
    "<!-- lcsim road, built by runner.sim.network.build_network (netconvert with node-files\n"
    "     highway.nod.xml, edge-files highway.edg.xml, no-turnarounds) -->"
)
_GENERATED_COMMENT = re.compile(r"<!-- generated on .*?-->", re.DOTALL)


def lane_id(lane: int) -> str:
    """SUMO's id of lane ``lane`` (0 = right) of the edge."""
    _check_lane(lane)
    return f"{EDGE_ID}_{lane}"


def lane_center_y(lane: int) -> float:
    """y of the centre line of ``lane`` [m]: -1.8 for lane 0 (right), +1.8 for lane 1 (left).

    The lanes are centred on the node line (``spreadType="center"``), which lies at y = 0.
    """
    _check_lane(lane)
    return (lane - (N_LANES - 1) / 2.0) * LANE_WIDTH


def _check_lane(lane: int) -> None:
    if not 0 <= lane < N_LANES:
        raise ValueError(f"lane must be in [0, {N_LANES - 1}], got {lane}")


def netconvert_binary() -> str:
    """Path of the netconvert executable of the installed ``eclipse-sumo`` package.

    Falls back to a ``netconvert`` next to ``sys.executable`` and then on ``PATH``.
    """
    try:
        import sumo

        candidate = Path(sumo.SUMO_HOME) / "bin" / "netconvert"
        if candidate.is_file():
            return str(candidate)
    except ImportError:
        pass
    beside = Path(sys.executable).parent / "netconvert"
    if beside.is_file():
        return str(beside)
    found = shutil.which("netconvert")
    if found is None:
        raise FileNotFoundError("netconvert not found: install the eclipse-sumo package")
    return found


def build_network(out_path: str | os.PathLike[str]) -> Path:
    """Build the road from ``sumo_net/highway.{nod,edg}.xml`` into ``out_path``.

    Parameters
    ----------
    out_path
        The ``.net.xml`` file to write (overwritten).

    Returns
    -------
    Path
        ``out_path``, whose content does not depend on the time or the folders involved.
    """
    out = Path(out_path).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [
        netconvert_binary(),
        "--node-files",
        NOD_FILE.name,
        "--edge-files",
        EDG_FILE.name,
        "--no-turnarounds",
        "--output-file",
        str(out),
    ]
    proc = subprocess.run(cmd, cwd=NET_DIR, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"netconvert failed ({proc.returncode}): {proc.stderr.strip()}")
    text = out.read_text(encoding="utf-8")
    text, n = _GENERATED_COMMENT.subn(HEADER, text, count=1)
    if n != 1:
        raise RuntimeError("netconvert output has no 'generated on' header to normalise")
    out.write_text(text, encoding="utf-8")
    return out
