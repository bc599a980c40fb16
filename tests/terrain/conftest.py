"""Fixtures for the terrain tests: the shared real data, and writers for small files in tmp_path.

Real data lives outside the repository (``../shared/data`` from the repo
root, or ``$NOE_DATA_DIR``); tests that need it skip with a message when it is
absent.  Bad, truncated and synthetic files are made in ``tmp_path`` (writers in
``terrain_files.py``).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from terrain_files import data_dir


def _need(rel: str) -> Path:
    p = data_dir() / rel
    if not p.is_file():
        pytest.skip(f"real elevation data not found: {p} (set NOE_DATA_DIR to the shared data folder)")
    return p


@pytest.fixture
def dted0():
    """dted0 tile path by name, e.g. dted0('w122/n46')."""
    return lambda name: _need(f"dted0_cascades/{name}.dt0")


@pytest.fixture
def adams_tile(dted0) -> Path:
    return dted0("w122/n46")


@pytest.fixture
def saotome() -> Path:
    return _need("dted1_saotome/n00_e006_3arc_v2.dt1")


@pytest.fixture(scope="session")
def adams():
    """Mt. Adams at 25 m: 10 km × 10 km about the summit post (46.2° N, 121.4917° W; 3643 m)."""
    from noe.terrain import LocalFrame, load_terrain

    path = _need("dted0_cascades/w122/n46.dt0")
    return load_terrain(path, LocalFrame(46.2, -121.49166666666667), (-5000, 5000), (-5000, 5000))
