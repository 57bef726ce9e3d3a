#!/usr/bin/env python3
"""Hand-worked checks of the corpus instrument (check.py, demgrid.py).

    python3 benches/corpus/test_check.py     (needs numpy and GDAL's CLI tools)

Not part of `cargo test` or CI: the instrument is a benchmark tool.
"""

from __future__ import annotations

import math
import subprocess
import tempfile
from pathlib import Path

import numpy as np

import check
import demgrid


def synthetic_dem(tmp: Path, values: list[list[float]], cell: float = 10.0,
                  x0: float = 500000.0, y0: float = 4000000.0) -> Path:
    """A UTM 11N GeoTIFF with the given rows of heights (-9999 = nodata)."""
    asc = tmp / "dem.asc"
    rows = len(values)
    body = "\n".join(" ".join(str(v) for v in r) for r in values)
    asc.write_text(f"ncols {len(values[0])}\nnrows {rows}\nxllcorner {x0}\n"
                   f"yllcorner {y0 - rows * cell}\ncellsize {cell}\nNODATA_value -9999\n{body}\n")
    tif = tmp / "dem.tif"
    subprocess.run(["gdal_translate", "-q", "-a_srs", "EPSG:32611", str(asc), str(tif)], check=True)
    return tif


def test_fillet_right_angle() -> None:
    # (0,0) -> (1000,0) -> (1000,1000) with R = 100: the turn starts R tan(45 deg) = 100 m
    # before the corner, so 900 m straight, a quarter circle about (900, 100), 900 m straight.
    pts = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0]])
    path = check.flown_path(pts, np.array([100.0, 100.0, 100.0]), 100.0, 5.0)
    seg = np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))
    expected = 900 + math.pi / 2 * 100 + 900
    assert abs(seg.sum() - expected) < 0.1, seg.sum()
    on_arc = (path[:, 0] > 900 + 1e-6) & (path[:, 1] < 100 - 1e-6)
    r = np.hypot(path[on_arc, 0] - 900, path[on_arc, 1] - 100)
    assert on_arc.sum() > 10 and np.allclose(r, 100, atol=1e-6)
    # Nothing of the path comes nearer the corner than the arc's midpoint: 100 (sqrt 2 - 1).
    d = np.hypot(path[:, 0] - 1000, path[:, 1])
    assert abs(d.min() - 100 * (math.sqrt(2) - 1)) < 0.1


def test_fillet_short_legs_shrink_the_radius() -> None:
    # Legs of 80 m and a 90 degree turn at R = 100: the 100 m tangent does not fit, and
    # is cut to half a leg, 40 m (a 40 m arc).
    pts = np.array([[0.0, 0.0], [80.0, 0.0], [80.0, 80.0]])
    path = check.flown_path(pts, np.zeros(3), 100.0, 1.0)
    seg = np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))
    assert abs(seg.sum() - (40 + math.pi / 2 * 40 + 40)) < 0.05, seg.sum()


def test_a_sharp_turn_that_fits_is_flown_at_the_turn_radius() -> None:
    # East 300 m, then back west-north-west 2000 m: a 150 degree turn at R = 50 starts
    # 50 tan(75 deg) = 186.6 m before the corner, more than half the first leg, and fits:
    # 113.4 m straight, 50 x 5 pi / 6 of arc, 2000 - 186.6 m straight.
    a = math.radians(150)
    pts = np.array([[0.0, 0.0], [300.0, 0.0], [300.0 + 2000 * math.cos(a), 2000 * math.sin(a)]])
    path = check.flown_path(pts, np.zeros(3), 50.0, 1.0)
    seg = np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))
    t = 50 * math.tan(math.radians(75))
    expected = (300 - t) + 50 * 5 * math.pi / 6 + (2000 - t)
    assert abs(seg.sum() - expected) < 0.05, (seg.sum(), expected)
    # Two turns sharing a leg too short for both arcs: each is cut to half of it.
    pts = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 150.0], [0.0, 150.0]])
    path = check.flown_path(pts, np.zeros(4), 100.0, 1.0)
    seg = np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))
    assert abs(seg.sum() - (925 + 2 * math.pi / 2 * 75 + 925)) < 0.05, seg.sum()


def test_helix_half_a_turn() -> None:
    # A counter-clockwise circle of 100 m about the origin, entered from (100, -500) flying
    # north: the entry tangent point is (100, 0). Climbing half a turn (pi * 100 m of arc at
    # 12 degrees) brings it to z_top at (-100, 0), heading south, which already points at
    # the next waypoint (-100, -500): the exit is there, after exactly half a turn.
    climb = math.tan(math.radians(12.0))
    z_top = math.pi * 100.0 * climb
    samples, exit_pt = check.helix(np.array([100.0, -500.0]), np.array([0.0, 0.0]), 100.0, 1.0,
                                   0.0, z_top, np.array([-100.0, -500.0]), 12.0, 2.0)
    assert np.allclose(exit_pt, [-100.0, 0.0], atol=1e-6)
    leg = samples[samples[:, 1] < -1e-9]
    assert np.allclose(leg[:, 0], 100.0) and np.allclose(leg[:, 2], 0.0)  # straight, level
    arc = samples[np.hypot(samples[:, 0], samples[:, 1]) > 99.999]
    arc = arc[arc[:, 1] >= -1e-9]
    assert np.allclose(np.hypot(arc[:, 0], arc[:, 1]), 100.0)
    assert arc[:, 1].max() > 99.9  # it went round through (0, 100), the left side
    assert abs(samples[-1, 2] - z_top) < 1e-9 and samples[:, 2].max() <= z_top + 1e-9
    # Halfway round (at the top of the circle) it has climbed a quarter turn's worth.
    top = arc[np.argmax(arc[:, 1])]
    assert abs(top[2] - z_top / 2) < 0.05 * z_top
    # Clockwise, the same points touch the circle on their other tangents: entry at
    # atan2(-500, 100) - acos(100 / |P|) = -157.38 degrees, exit (towards (-100, -500))
    # at atan2(-500, -100) + acos(100 / |W|) = -22.62 degrees, 225 degrees round.
    cw, exit_cw = check.helix(np.array([100.0, -500.0]), np.array([0.0, 0.0]), 100.0, -1.0,
                              0.0, 0.0, np.array([-100.0, -500.0]), 12.0, 2.0)
    a_in, a_out = math.radians(-157.38), math.radians(-22.62)
    assert np.allclose(exit_cw, [100 * math.cos(a_out), 100 * math.sin(a_out)], atol=0.01)
    on = cw[np.isclose(np.hypot(cw[:, 0], cw[:, 1]), 100.0)]
    assert np.allclose(on[0, :2], [100 * math.cos(a_in), 100 * math.sin(a_in)], atol=0.01)
    swept = np.sum(np.hypot(np.diff(on[:, 0]), np.diff(on[:, 1])))
    assert abs(swept - math.radians(225.24) * 100) < 0.5


def test_native_bilinear_and_voids() -> None:
    with tempfile.TemporaryDirectory() as t:
        tif = synthetic_dem(Path(t), [[0, 10, 20], [30, 40, 50], [60, 70, -9999]])
        dem = check.NativeDem(tif)
        # Pixel (c, r) holds 10 c + 30 r; bilinear is exact for that plane between centres.
        px = np.array([0.5, 1.0, 1.5, 1.25, 0.2])
        py = np.array([0.5, 1.0, 1.5, 0.75, 0.2])
        v = dem.bilinear(px, py)
        assert np.allclose(v[:3], [0, 20, 40]), v
        assert abs(v[3] - (10 * 0.75 + 30 * 0.25)) < 1e-9
        assert v[4] == 0  # the outer half pixel holds the edge value
        # Next to the void (pixel 2,2) with weight on it: unknown; outside: unknown.
        v = dem.bilinear(np.array([2.2, 3.5]), np.array([2.2, 1.0]))
        assert np.isnan(v).all(), v


def test_check_on_a_flat_dem() -> None:
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        cell = 10.0
        rows = [[100.0] * 60 for _ in range(60)]
        rows[30][40] = 130.0  # one 30 m mast, 10 m right of the track at y = 4 000 000 - 295
        tif = synthetic_dem(tmp, rows, cell)
        h, info = demgrid.read_native(tif)
        gt = info["geoTransform"]
        grid = demgrid.MetricGrid("synthetic", tif, "EPSG:32611", gt[0], gt[3], cell, h)
        native = check.NativeDem(tif)
        native.cell_m = cell
        # Home at (500 050, 3 999 705), take-off to 50 m relative, one leg east at 150 m AMSL.
        ll = grid.to_wgs84(np.array([[500050.0, 3999705.0], [500550.0, 3999705.0]]))
        wpl = tmp / "m.waypoints"
        wpl.write_text("QGC WPL 110\n"
                       f"0\t1\t0\t16\t0\t0\t0\t0\t{ll[0,1]:.8f}\t{ll[0,0]:.8f}\t100.0\t1\n"
                       f"1\t0\t3\t22\t0\t0\t0\t0\t{ll[0,1]:.8f}\t{ll[0,0]:.8f}\t50.0\t1\n"
                       f"2\t0\t3\t16\t0\t0\t0\t0\t{ll[1,1]:.8f}\t{ll[1,0]:.8f}\t50.0\t1\n")
        kw = dict(clearance=40.0, ceiling=200.0, turn_radius=50.0, fixed_wing=False,
                  start_z=150.0)
        # Without a lateral margin the mast (centre 10 m off the track, bilinear to zero at
        # 10 m) is not under the track: 50 m of clearance.
        r = check.check_mission(wpl, grid, native, lateral_margin=0.0, **kw)
        assert abs(r["min_clearance_m"] - 50.0) < 1e-3, r
        assert abs(r["length_m"] - 500.0) < 0.01, r
        # With a 20 m margin the mast top (130 m) counts: 150 - 130 = 20 m, 20 m short.
        r = check.check_mission(wpl, grid, native, lateral_margin=20.0, **kw)
        assert abs(r["min_clearance_m"] - 20.0) < 1e-3, r
        assert abs(r["margin_m"] + 20.0) < 1e-3


def test_climb_out_needs_a_quarter_of_the_gradient() -> None:
    # A 500 m plain, 30 m cells, with a gully of 350 m from 90 to 240 m east of home.
    # Take-off east to 60 m relative at 12 deg: the line is at 500 + d tan 12 deg (the top
    # at d = 282.3 m); over the gully's middle it is 185 m above the floor, more than
    # the 150 m clearance, and past it (d = 270 m) 57 m above the plain. Then a climb at
    # 11 deg to 2700 m on reaches the clearance at d = 282 + 90 / tan 11 deg = 745 m and ends
    # 60 + 2700 tan 11 deg - 0 = 584.8 m above the plain: the route's lowest point is
    # where it first has the clearance, 150 m.
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        cell = 30.0
        x0, y0 = 500000.0, 4000000.0
        home = (x0 + 75.0, y0 - 135.0)
        rows = [[350.0 if 90.0 <= (x0 + (c + 0.5) * cell - home[0]) <= 240.0 else 500.0
                 for c in range(120)] for _ in range(10)]
        tif = synthetic_dem(tmp, rows, cell)
        h, info = demgrid.read_native(tif)
        gt = info["geoTransform"]
        grid = demgrid.MetricGrid("synthetic", tif, "EPSG:32611", gt[0], gt[3], cell, h)
        native = check.NativeDem(tif)
        native.cell_m = cell
        top = 60.0 / math.tan(math.radians(12.0))
        end_alt = 60.0 + 2700.0 * math.tan(math.radians(11.0))
        ll = grid.to_wgs84(np.array([home, (home[0] + top, home[1]),
                                     (home[0] + top + 2700.0, home[1])]))
        wpl = tmp / "m.waypoints"
        wpl.write_text("QGC WPL 110\n"
                       f"0\t1\t0\t16\t0\t0\t0\t0\t{ll[0,1]:.8f}\t{ll[0,0]:.8f}\t500.0\t1\n"
                       f"1\t0\t3\t22\t15\t0\t0\t0\t{ll[1,1]:.8f}\t{ll[1,0]:.8f}\t60.0\t1\n"
                       f"2\t0\t3\t16\t0\t0\t0\t0\t{ll[2,1]:.8f}\t{ll[2,0]:.8f}\t{end_alt:.3f}\t1\n")
        r = check.check_mission(wpl, grid, native, clearance=150.0, ceiling=3000.0,
                                turn_radius=100.0, lateral_margin=0.0, fixed_wing=True,
                                start_z=500.0)
        assert r["margin_m"] > -0.5, r
        # The clearance holds from 30 + 150 / (0.24 tan 12 deg) = 2971 m on, where the
        # climb is 60 + (2971 - 282) tan 11 deg = 583 m above the plain.
        by_hand = 60.0 + (30.0 + 150.0 / (0.24 * math.tan(math.radians(12.0))) - top) \
            * math.tan(math.radians(11.0))
        assert abs(r["min_clearance_m"] - by_hand) < 5.0, (r, by_hand)
        # The climb-out needs 0.24 tan 12 deg = 0.051 m per metre beyond the 30 m launch
        # site and has tan 12 deg per metre over the plain: the least margin is at the
        # first sample past the site (45 m out): 45 tan 12 deg - 0.051 x 15 = 8.8 m.
        # (Past the gully, 255 m out, it is 54 - 11.5 = 42 m.)
        t12 = math.tan(math.radians(12))
        assert abs(r["climbout_margin_m"] - (45 * t12 - 0.24 * t12 * 15)) < 0.5, r
        # A ridge of 780 m 1500 m out (three cells): at its near cell's centre, 1470 m out,
        # the climb is at 560 + (1470 - 282.3) tan 11 deg = 790.9 m, 10.9 m above it, where
        # the climb-out needs 0.051 x (1470 - 30) = 73.5 m: 63 m short.
        rows2 = [[780.0 if abs(x0 + (c + 0.5) * cell - home[0] - 1500.0) <= 30.0 else v
                  for c, v in enumerate(row)] for row in rows]
        tif2 = synthetic_dem(tmp, rows2, cell)
        native2 = check.NativeDem(tif2)
        native2.cell_m = cell
        r = check.check_mission(wpl, grid, native2, clearance=150.0,
                                ceiling=3000.0, turn_radius=100.0, lateral_margin=0.0,
                                fixed_wing=True, start_z=500.0)
        by_hand = (560.0 + (1470.0 - top) * math.tan(math.radians(11.0)) - 780.0
                   - 0.24 * math.tan(math.radians(12.0)) * (1470.0 - 30.0))
        assert abs(r["climbout_margin_m"] - by_hand) < 3.0, (r, by_hand)


if __name__ == "__main__":
    n = 0
    for name, f in list(globals().items()):
        if name.startswith("test_"):
            f()
            n += 1
            print(f"ok {name}")
    print(f"{n} passed, 0 failed")
