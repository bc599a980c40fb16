"""The DEMs that ship with the package: present in a clone, readable, and the known values."""

from __future__ import annotations

import numpy as np
import pytest
from terrain_files import data_dir

from noe.errors import TerrainError
from noe.terrain import embedded_dem_paths, read_dem


def test_mt_adams_ships_with_the_package_and_reads_its_summit_post():
    paths = embedded_dem_paths("embedded:mt_adams")
    assert [p.name for p in paths] == ["n45.dt0", "n46.dt0"] and all(p.stat().st_size == 34162 for p in paths)
    dem = read_dem([str(p) for p in paths])
    assert dem.bounds_lonlat == pytest.approx((-122.0, 45.0, -121.0, 47.0))
    lon, lat = np.meshgrid(dem.post_x(), dem.post_y())
    near_adams = (np.abs(lat - 46.2024) < 0.1) & (np.abs(lon + 121.4909) < 0.1)
    assert dem.elevation[near_adams].max() == 3643.0  # Mt. Adams' summit post (true summit 3743 m)
    near_rainier = (np.abs(lat - 46.8529) < 0.1) & (np.abs(lon + 121.7604) < 0.1)
    assert dem.elevation[near_rainier].max() == dem.elevation.max() == 4256.0  # Mt. Rainier (true 4392 m)


def test_the_embedded_tiles_are_the_shared_ones():
    shared = data_dir() / "dted0_cascades" / "w122"
    if not shared.is_dir():
        pytest.skip(f"needs the shared DTED0 tiles in {shared} (../shared/data; set NOE_DATA_DIR)")
    for p in embedded_dem_paths("embedded:mt_adams"):
        assert p.read_bytes() == (shared / p.name).read_bytes()


def test_an_unknown_embedded_name_lists_the_known_ones():
    with pytest.raises(TerrainError, match="embedded:jacksboro, embedded:mt_adams"):
        embedded_dem_paths("embedded:everest")
