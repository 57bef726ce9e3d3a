"""A DEM as heights on a metric grid, read with GDAL's command-line tools and numpy.

This is the corpus instrument's own terrain model, written apart from mavplan's
`src/terrain` so that the generator and the OMPL baseline do not inherit its choices
by accident. It only shells out to `gdalinfo`, `gdal_translate` and `gdaltransform`.

The metric frame:
- a DEM in a projected CRS in metres is used on its own grid (no resampling);
- a geographic DEM is resampled onto the WGS84 / UTM zone of its centre, at the mean
  of its pixel's two sides in metres. Each target cell centre is mapped to lon/lat
  (gdaltransform on a coarse lattice, bilinear in between: the projection is smooth,
  the error is far below a millimetre) and the height there is the bilinear value of
  the DEM's own pixels, unknown when any pixel carrying weight is a void.
Heights are float64 numpy arrays, NaN for voids and outside the DEM.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
CACHE = Path(os.environ.get("CORPUS_CACHE", "/tmp/mavplan-corpus-cache"))

# The five shipped DEMs (the RGB image in dem/ is not a DEM).
DEMS = {
    "rainier": "mt_rainier_srtm3_epsg4326.tif",
    "everest": "mt_everest_srtm3_voids_epsg4326.tif",
    "tujunga": "big_tujunga_srtm30m_utm11n.tif",
    "exploradores": "exploradores_aster30m_utm18s.tif",
    "christmas": "christmas_island_5m_mga48.tif",
}


def run(cmd: list[str], stdin: str | None = None) -> str:
    return subprocess.run(
        cmd, input=stdin, capture_output=True, text=True, check=True
    ).stdout


def gdal_info(path: Path) -> dict:
    return json.loads(run(["gdalinfo", "-json", str(path)]))


def read_native(path: Path) -> tuple[np.ndarray, dict]:
    """The DEM's own pixels as float64 (NaN = nodata), and gdalinfo's JSON."""
    info = gdal_info(path)
    band = info["bands"][0]
    nodata = band.get("noDataValue")
    cols, rows = info["size"]
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(tmp) / "dem.bin"
        run(["gdal_translate", "-q", "-of", "ENVI", "-ot", "Float32", str(path), str(raw)])
        a = np.fromfile(raw, dtype="<f4").reshape(rows, cols)
    h = a.astype(np.float64)
    if nodata is not None:
        # Float32 pixels against the declared value at float32 precision, as GDAL does.
        h[a == np.float32(nodata)] = np.nan
    return h, info


def bilinear(h: np.ndarray, fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
    """Bilinear value at fractional pixel-centre indices (fx along columns, fy along rows).

    Inside the raster but in the outer half pixel the edge value is held; outside the
    raster the answer is NaN; NaN wherever a pixel carrying weight is NaN.
    """
    rows, cols = h.shape
    fx = np.asarray(fx, dtype=np.float64)
    fy = np.asarray(fy, dtype=np.float64)
    inside = (fx >= -0.5) & (fx <= cols - 0.5) & (fy >= -0.5) & (fy <= rows - 0.5)
    x = np.clip(fx, 0.0, cols - 1.0)
    y = np.clip(fy, 0.0, rows - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), cols - 2 if cols > 1 else 0)
    y0 = np.minimum(np.floor(y).astype(np.int64), rows - 2 if rows > 1 else 0)
    tx = x - x0
    ty = y - y0
    x1 = np.minimum(x0 + 1, cols - 1)
    y1 = np.minimum(y0 + 1, rows - 1)
    w00 = (1 - tx) * (1 - ty)
    w10 = tx * (1 - ty)
    w01 = (1 - tx) * ty
    w11 = tx * ty
    out = np.zeros(x.shape)
    bad = ~inside
    for w, yy, xx in ((w00, y0, x0), (w10, y0, x1), (w01, y1, x0), (w11, y1, x1)):
        v = h[yy, xx]
        carries = w > 0
        bad |= carries & ~np.isfinite(v)
        out += np.where(carries & np.isfinite(v), v, 0.0) * w
    out[bad] = np.nan
    return out


def transform(points: np.ndarray, s_srs: str, t_srs: str) -> np.ndarray:
    """(x, y) rows from one CRS to another with gdaltransform, traditional GIS axis order."""
    text = "\n".join(f"{x:.10f} {y:.10f}" for x, y in points) + "\n"
    out = run(["gdaltransform", "-s_srs", s_srs, "-t_srs", t_srs, "-output_xy"], text)
    vals = np.array([list(map(float, line.split())) for line in out.strip().splitlines()])
    return vals.reshape(-1, 2)


@dataclass
class MetricGrid:
    """Heights on a north-up metric grid: cell (r, c) centre at (x0 + (c+.5) cell, y0 - (r+.5) cell)."""

    name: str
    path: Path
    srs: str  # the metric CRS, as gdaltransform accepts it (EPSG code or a WKT file path)
    x0: float
    y0: float
    cell_m: float
    h: np.ndarray

    def sample(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        fx = (np.asarray(x) - self.x0) / self.cell_m - 0.5
        fy = (self.y0 - np.asarray(y)) / self.cell_m - 0.5
        return bilinear(self.h, fx, fy)

    def xy_of(self, r: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.x0 + (np.asarray(c) + 0.5) * self.cell_m, self.y0 - (np.asarray(r) + 0.5) * self.cell_m

    def to_wgs84(self, xy: np.ndarray) -> np.ndarray:
        """(lon, lat) rows."""
        return transform(xy, self.srs, "EPSG:4326")

    def from_wgs84(self, lonlat: np.ndarray) -> np.ndarray:
        return transform(lonlat, "EPSG:4326", self.srs)


def _is_geographic(info: dict) -> bool:
    return info["coordinateSystem"]["wkt"].lstrip().startswith("GEOGCRS")


def load(name: str) -> MetricGrid:
    """The metric grid of a shipped DEM (cached under CORPUS_CACHE)."""
    path = REPO / "dem" / DEMS[name]
    CACHE.mkdir(parents=True, exist_ok=True)
    cache = CACHE / f"{name}.npz"
    wkt_file = CACHE / f"{name}.wkt"
    if cache.exists() and cache.stat().st_mtime > path.stat().st_mtime:
        z = np.load(cache, allow_pickle=False)
        return MetricGrid(name, path, str(z["srs"]), float(z["x0"]), float(z["y0"]),
                          float(z["cell"]), z["h"])
    native, info = read_native(path)
    gt = info["geoTransform"]
    if not _is_geographic(info):
        assert abs(abs(gt[1]) - abs(gt[5])) < 1e-9 and gt[2] == 0 and gt[4] == 0
        wkt_file.write_text(info["coordinateSystem"]["wkt"])
        grid = MetricGrid(name, path, str(wkt_file), gt[0], gt[3], gt[1], native)
    else:
        grid = _warp_geographic(name, path, native, gt)
    np.savez_compressed(cache, srs=grid.srs, x0=grid.x0, y0=grid.y0, cell=grid.cell_m, h=grid.h)
    return grid


def _warp_geographic(name: str, path: Path, native: np.ndarray, gt: list) -> MetricGrid:
    rows, cols = native.shape
    lon_c = gt[0] + gt[1] * cols / 2
    lat_c = gt[3] + gt[5] * rows / 2
    zone = int(math.floor((lon_c + 180) / 6)) + 1
    srs = f"EPSG:{(32600 if lat_c >= 0 else 32700) + zone}"
    # The pixel's two sides in metres at the centre, from the projection itself.
    c = transform(np.array([[lon_c, lat_c], [lon_c + gt[1], lat_c], [lon_c, lat_c + gt[5]]]),
                  "EPSG:4326", srs)
    cell = round((np.hypot(*(c[1] - c[0])) + np.hypot(*(c[2] - c[0]))) / 2, 3)
    # Bounds: the raster's edge, densely, in the metric CRS.
    t = np.linspace(0, 1, 101)
    lon0, lon1 = gt[0], gt[0] + gt[1] * cols
    lat0, lat1 = gt[3], gt[3] + gt[5] * rows
    edge = np.concatenate([
        np.c_[lon0 + (lon1 - lon0) * t, np.full_like(t, lat0)],
        np.c_[lon0 + (lon1 - lon0) * t, np.full_like(t, lat1)],
        np.c_[np.full_like(t, lon0), lat0 + (lat1 - lat0) * t],
        np.c_[np.full_like(t, lon1), lat0 + (lat1 - lat0) * t],
    ])
    e = transform(edge, "EPSG:4326", srs)
    x0 = math.floor(e[:, 0].min() / cell) * cell
    y1 = math.ceil(e[:, 1].max() / cell) * cell
    ncols = int(math.ceil((e[:, 0].max() - x0) / cell))
    nrows = int(math.ceil((y1 - e[:, 1].min()) / cell))
    # lon/lat of every cell centre: exact on a lattice every `step` cells, bilinear between.
    step = 8
    lr = np.arange(0, nrows + step, step)
    lc = np.arange(0, ncols + step, step)
    LC, LR = np.meshgrid(lc, lr)
    pts = np.c_[(x0 + (LC + 0.5) * cell).ravel(), (y1 - (LR + 0.5) * cell).ravel()]
    ll = transform(pts, srs, "EPSG:4326").reshape(len(lr), len(lc), 2)
    rr = np.arange(nrows) / step
    cc = np.arange(ncols) / step
    CC, RR = np.meshgrid(cc, rr)
    lon = bilinear(ll[:, :, 0], CC, RR)
    lat = bilinear(ll[:, :, 1], CC, RR)
    fx = (lon - gt[0]) / gt[1] - 0.5
    fy = (lat - gt[3]) / gt[5] - 0.5
    h = bilinear(native, fx, fy)
    return MetricGrid(name, path, srs, x0, y1, cell, h)
