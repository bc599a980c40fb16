"""Writers for small elevation files made in tmp_path by the terrain tests."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import rasterio
import rasterio.shutil
from affine import Affine
from rasterio.io import MemoryFile


def data_dir() -> Path:
    """The shared real elevation data: $NOE_DATA_DIR, else ../shared/data beside the repository."""
    return Path(os.environ.get("NOE_DATA_DIR", Path(__file__).resolve().parents[3] / "shared" / "data"))


def write_geotiff(path, values, crs, transform, nodata=None, dtype="float64") -> Path:
    """A single-band GeoTIFF of ``values`` (rows north → south)."""
    values = np.asarray(values)
    with rasterio.open(path, "w", driver="GTiff", height=values.shape[0], width=values.shape[1], count=1,
                       dtype=dtype, crs=crs, transform=transform, nodata=nodata) as dst:
        dst.write(values.astype(dtype), 1)
    return Path(path)


def write_dted(path, values, lat0: int, lon0: int) -> Path:
    """A DTED file (GDAL CreateCopy) for the 1° cell with south-west corner (lat0, lon0); posts include both edges."""
    values = np.asarray(values)
    rows, cols = values.shape
    dy, dx = 1.0 / (rows - 1), 1.0 / (cols - 1)
    transform = Affine(dx, 0.0, lon0 - dx / 2, 0.0, -dy, lat0 + 1 + dy / 2)
    with MemoryFile() as mf:
        with mf.open(driver="GTiff", height=rows, width=cols, count=1, dtype="int16", crs="EPSG:4326",
                     transform=transform, nodata=-32767) as m:
            m.write(values.astype(np.int16), 1)
        with mf.open() as m:
            rasterio.shutil.copy(m, path, driver="DTED")
    return Path(path)
