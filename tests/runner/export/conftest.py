"""Run folders of short real SUMO runs, shared by the export tests (each made once a worker)."""

from __future__ import annotations

from pathlib import Path

import pytest
from export_support import BRAKING, CONSTANT_SPEED, CUT_IN, CUT_OUT, DEFAULT, make_run


def _run_folder(name: str, settings: tuple[str, ...]):
    """The session fixture ``name``: the folder of an ``lcsim run`` with these ``--set``s."""

    @pytest.fixture(scope="session", name=name)
    def run_folder(tmp_path_factory) -> Path:
        return make_run(tmp_path_factory.mktemp(name), settings)

    return run_folder


default_run = _run_folder("default_run", DEFAULT)
braking_run = _run_folder("braking_run", BRAKING)
constant_speed_run = _run_folder("constant_speed_run", CONSTANT_SPEED)
cut_in_run = _run_folder("cut_in_run", CUT_IN)
cut_out_run = _run_folder("cut_out_run", CUT_OUT)
