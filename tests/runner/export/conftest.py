"""Run folders of short real SUMO runs, shared by the export tests (each made once a worker)."""

from __future__ import annotations

from pathlib import Path

import pytest
from export_support import BRAKING, CONSTANT_SPEED, CUT_IN, CUT_OUT, DEFAULT, make_run


@pytest.fixture(scope="session")
def default_run(tmp_path_factory) -> Path:
    return make_run(tmp_path_factory.mktemp("default_run"), DEFAULT)


@pytest.fixture(scope="session")
def braking_run(tmp_path_factory) -> Path:
    return make_run(tmp_path_factory.mktemp("braking_run"), BRAKING)


@pytest.fixture(scope="session")
def constant_speed_run(tmp_path_factory) -> Path:
    return make_run(tmp_path_factory.mktemp("constant_speed_run"), CONSTANT_SPEED)


@pytest.fixture(scope="session")
def cut_in_run(tmp_path_factory) -> Path:
    return make_run(tmp_path_factory.mktemp("cut_in_run"), CUT_IN)


@pytest.fixture(scope="session")
def cut_out_run(tmp_path_factory) -> Path:
    return make_run(tmp_path_factory.mktemp("cut_out_run"), CUT_OUT)
