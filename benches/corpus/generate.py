#!/usr/bin/env python3
"""Seeded generator of the mission corpus (issue #10 item 7).

For each shipped DEM it draws missions of the kind a new user brings: start and goal
on valley floors far apart, the straight line between them blocked by a ridge, and a
ceiling either below that ridge ("around": the route must go round it) or above it
("over"). The direction point is a few hundred metres from the start: for a multirotor
towards the goal within 60 degrees; for a fixed wing, which takes off along it, down the
valley as an operator would launch it (`launch_direction`). Clearance and
turn radius are drawn per DEM from ranges that suit its cell size and relief.

Every mission is solvable in principle, at the DEM's own resolution: the highest
ground within the lateral margin plus the clearance lies below the ceiling all along
some 4-connected chain of cells from start to goal (for "over", along the straight
line itself), around the start (a turn radius) and around the goal (the loiter
circle), and along the leg to the direction point. For "around" the ceiling also lies
below the straight line's ridge plus the clearance, so the line is blocked at every
allowed altitude.

`skeleton_alt` is written as a user would guess it: a little above the valley floors,
max(start ground, goal ground) + clearance + a margin of 10-40 % of the clearance.

Deterministic: the same --seed gives the same files (numpy's PCG64 per DEM).

    python3 benches/corpus/generate.py [--seed 2026] [--per-dem 20]

Needs numpy and scipy (benches/corpus/requirements.txt) and GDAL's CLI tools.
"""

from __future__ import annotations

import argparse
import collections
import math
from pathlib import Path

import numpy as np
from scipy import ndimage

import demgrid

HERE = Path(__file__).resolve().parent
MISSIONS = HERE / "missions"

LATERAL_MARGIN_M = 30.0  # mavplan's default, not written to the specs

# Per DEM: vehicle and the ranges the mission's settings are drawn from. Fixed wings
# on the SRTM/ASTER mountains (clearance and turn radius scaled to 30-90 m cells and
# kilometres of relief); multirotors on Big Tujunga (as the shipped spec) and on the
# 5 m Christmas Island DEM, whose relief is under 250 m.
PROFILES = {
    "rainier": dict(vehicle="fixed-wing", firmware="px4", clearance=(100, 150),
                    turn_radius=(300, 400), direction_m=(500, 1000), sep=(0.35, 0.75)),
    "everest": dict(vehicle="fixed-wing", firmware="ardupilot", clearance=(120, 150),
                    turn_radius=(400, 500), direction_m=(500, 1000), sep=(0.35, 0.75)),
    "tujunga": dict(vehicle="multirotor", firmware="ardupilot", cruise_speed=12.0,
                    clearance=(60, 100), turn_radius=(100, 200), direction_m=(300, 800),
                    sep=(0.35, 0.8)),
    "exploradores": dict(vehicle="fixed-wing", firmware="px4", clearance=(80, 100),
                         turn_radius=(150, 200), direction_m=(300, 800), sep=(0.35, 0.8)),
    "christmas": dict(vehicle="multirotor", firmware="ardupilot", cruise_speed=10.0,
                      clearance=(15, 25), turn_radius=(20, 50), direction_m=(200, 400),
                      sep=(0.35, 0.8)),
}


def disc(radius_cells: int) -> np.ndarray:
    r = max(radius_cells, 1)
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    return x * x + y * y <= r * r + r  # a little fuller than the exact disc


class Dem:
    """The metric grid plus what the draws need: the margin-wide ground maximum."""

    def __init__(self, name: str):
        self.g = demgrid.load(name)
        h = self.g.h
        self.void = np.isnan(h)
        k = disc(int(math.ceil(LATERAL_MARGIN_M / self.g.cell_m)))
        # Highest ground within the lateral margin; a void inside it makes it unknown.
        self.hmax = ndimage.maximum_filter(np.where(self.void, np.inf, h), footprint=k,
                                           mode="constant", cval=np.inf)
        # Valley floors: cells in the lowest quarter of their neighbourhood's relief (3 km,
        # or a quarter of a small DEM's side),
        # and in the lower half of the DEM's heights.
        rows, cols = h.shape
        size_m = min(rows, cols) * self.g.cell_m
        w = max(3, int(min(3000.0, 0.25 * size_m) / self.g.cell_m) | 1)
        lo = ndimage.minimum_filter(np.where(self.void, np.inf, h), size=w)
        hi = ndimage.maximum_filter(np.where(self.void, -np.inf, h), size=w)
        low_global = h <= np.nanpercentile(h, 50)
        with np.errstate(invalid="ignore"):  # inf - inf where a window is all void
            valley = (~self.void) & (h <= lo + 0.25 * (hi - lo)) & low_global
        # Away from the edge and from voids (the start needs room to turn, the goal to loiter).
        edge = max(8, int(min(1500.0, 0.05 * size_m) / self.g.cell_m))
        inner = np.zeros_like(valley)
        inner[edge:rows - edge, edge:cols - edge] = True
        near_void = ndimage.binary_dilation(self.void, iterations=edge)
        self.cand = np.argwhere(valley & inner & ~near_void)
        self.diag_m = math.hypot(rows, cols) * self.g.cell_m

    def rc(self, x: float, y: float) -> tuple[int, int]:
        return (int((self.g.y0 - y) / self.g.cell_m), int((x - self.g.x0) / self.g.cell_m))

    def line_max(self, a: np.ndarray, b: np.ndarray) -> float:
        """Highest margin-wide ground along a straight segment, probed half a cell apart."""
        n = max(2, int(np.hypot(*(b - a)) / (self.g.cell_m / 2)) + 1)
        t = np.linspace(0, 1, n)
        x = a[0] + (b[0] - a[0]) * t
        y = a[1] + (b[1] - a[1]) * t
        fx = (x - self.g.x0) / self.g.cell_m - 0.5
        fy = (self.g.y0 - y) / self.g.cell_m - 0.5
        v = demgrid.bilinear(self.hmax, fx, fy)
        return float(np.inf if np.isnan(v).any() else v.max())

    def disc_max(self, p: np.ndarray, radius_m: float) -> float:
        r, c = self.rc(*p)
        k = int(math.ceil(radius_m / self.g.cell_m)) + 1
        rows, cols = self.hmax.shape
        if r - k < 0 or c - k < 0 or r + k >= rows or c + k >= cols:
            return math.inf
        win = self.hmax[r - k:r + k + 1, c - k:c + k + 1]
        return float(win[disc(k)].max())

    def connected(self, a_rc, b_rc, ceiling: float, clearance: float) -> bool:
        free = self.hmax + clearance <= ceiling
        if not (free[a_rc] and free[b_rc]):
            return False
        lab, _ = ndimage.label(free)  # 4-connected: no leaks through diagonal corners
        return lab[a_rc] == lab[b_rc]

    def lowest_connecting(self, a_rc, b_rc, clearance: float, hi: float) -> float | None:
        """Lowest ceiling (to 5 m) at which start and goal share a free component."""
        lo = max(self.hmax[a_rc], self.hmax[b_rc]) + clearance
        if not self.connected(a_rc, b_rc, hi, clearance):
            return None
        while hi - lo > 5.0:
            mid = (lo + hi) / 2
            if self.connected(a_rc, b_rc, mid, clearance):
                hi = mid
            else:
                lo = mid
        return hi


# mavplan's fixed-wing defaults: NAV_TAKEOFF climbs along the start -> direction line at
# 12 degrees to 60 m above the start; the climb-out may go on straight at that angle.
FW_MAX_CLIMB_DEG = 12.0
FW_TAKEOFF_AGL_M = 60.0
LAUNCH_HORIZON_M = 4000.0


def launch_direction(dem: Dem, s: np.ndarray, ground_s: float, goal_bearing: float,
                     dist_m: float) -> np.ndarray | None:
    """The direction point an operator launching a fixed wing would give: down the valley.

    For headings 5 degrees apart, how far a straight climb at the aircraft's limit from the
    start stays above the margin-wide ground (up to 4 km); a heading must at least carry the
    take-off to its altitude with 1 m to spare. Of the headings that run at least 80 % as far
    as the best, the one nearest the goal's bearing; the point `dist_m` along it.
    """
    slope = math.tan(math.radians(FW_MAX_CLIMB_DEG - 0.2))
    need_m = FW_TAKEOFF_AGL_M / slope
    step = dem.g.cell_m / 2
    site_m = max(dem.g.cell_m, LATERAL_MARGIN_M)
    d = np.arange(step, LAUNCH_HORIZON_M + step, step)
    runs = []
    for deg in range(0, 360, 5):
        a = math.radians(deg)
        x = s[0] + d * math.cos(a)
        y = s[1] + d * math.sin(a)
        fx = (x - dem.g.x0) / dem.g.cell_m - 0.5
        fy = (dem.g.y0 - y) / dem.g.cell_m - 0.5
        # mavplan's launch field: within a cell or the lateral margin of the start only
        # the ground under the track counts; beyond it the ground across the margin.
        ground = np.where(d <= site_m, demgrid.bilinear(dem.g.h, fx, fy),
                          demgrid.bilinear(dem.hmax, fx, fy))
        ground = np.where(np.isnan(ground), np.inf, ground)
        below = np.nonzero(ground + 1.0 > ground_s + d * slope)[0]
        run = d[below[0]] - step if len(below) else LAUNCH_HORIZON_M
        runs.append((run, a))
    best_run = max(r for r, _ in runs)
    if best_run < need_m:
        return None
    ok = [a for r, a in runs if r >= 0.8 * best_run]

    def off(a: float) -> float:
        return abs((a - goal_bearing + math.pi) % (2 * math.pi) - math.pi)

    a = min(ok, key=off)
    return s + dist_m * np.array([math.cos(a), math.sin(a)])


def round_up(v: float, step: float = 10.0) -> float:
    return math.ceil(v / step) * step


def draw_mission(dem: Dem, prof: dict, kind: str, rng: np.random.Generator):
    g = dem.g
    c_lo, c_hi = prof["clearance"]
    clearance = float(rng.choice(np.arange(c_lo, c_hi + 1, 5 if c_hi < 50 else 10)))
    tr_lo, tr_hi = prof["turn_radius"]
    turn = float(rng.choice(np.arange(tr_lo, tr_hi + 1, 10 if tr_hi < 100 else 50)))
    loiter_m = 1.5 * turn if prof["vehicle"] == "fixed-wing" else turn
    why = collections.Counter()  # rejected draws, by the line that rejected them
    for _ in range(3000):
        s_rc = tuple(dem.cand[rng.integers(len(dem.cand))])
        g_rc = tuple(dem.cand[rng.integers(len(dem.cand))])
        s = np.array(g.xy_of(*s_rc), dtype=float)
        t = np.array(g.xy_of(*g_rc), dtype=float)
        d = float(np.hypot(*(t - s)))
        if not (prof["sep"][0] * dem.diag_m <= d <= prof["sep"][1] * dem.diag_m):
            why["separation"] += 1
            continue
        hs, hg = float(g.h[s_rc]), float(g.h[g_rc])
        floor_ground = max(hs, hg)
        ridge = dem.line_max(s, t)
        # Blocked by a ridge: the line's highest ground stands well above what the
        # valley slice can fly: 1.5 clearances above the higher floor, so the line needs
        # an altitude at least 1.5 clearances above any skeleton_alt guess below.
        if ridge < floor_ground + 1.5 * clearance:
            why["no ridge on the line"] += 1
            continue
        skel = round_up(floor_ground + clearance + rng.uniform(0.1, 0.4) * clearance)
        if kind == "over":
            if not math.isfinite(ridge):
                why["void on the line"] += 1
                continue  # a void on the line: nothing to fly over
            ceiling = round_up(ridge + clearance + rng.uniform(0.3, 1.0) * clearance)
            c_lo = None
        else:
            line_block = ridge + clearance  # the line is flyable only at or above this
            hi = min(line_block, np.nanmax(g.h) + clearance) - 0.25 * clearance
            c_lo = dem.lowest_connecting(s_rc, g_rc, clearance, hi)
            if c_lo is None:
                why["not connected below the line"] += 1
                continue
            lo = max(c_lo + 0.25 * clearance, skel + 0.5 * clearance)
            if lo > hi:
                why["no ceiling between"] += 1
                continue
            ceiling = math.floor(rng.uniform(lo, hi) / 10) * 10
            if ceiling < lo or not dem.connected(s_rc, g_rc, ceiling, clearance):
                why["not connected at the ceiling"] += 1
                continue
        if skel >= ceiling:
            why["skeleton_alt above the ceiling"] += 1
            continue
        # The take-off reaches max(takeoff_agl, clearance) above the start (mavplan's
        # defaults: 60 m fixed wing, 30 m multirotor) under the ceiling too.
        takeoff = max(60.0 if prof["vehicle"] == "fixed-wing" else 30.0, clearance)
        if hs + takeoff + 5.0 > ceiling:
            why["take-off above the ceiling"] += 1
            continue
        # Room to turn after take-off and to loiter at the goal, under the ceiling.
        if dem.disc_max(s, turn) + clearance > ceiling:
            why["no room to turn at the start"] += 1
            continue
        if dem.disc_max(t, loiter_m + LATERAL_MARGIN_M) + clearance > ceiling:
            why["no room to loiter at the goal"] += 1
            continue
        # The direction point: towards the goal within +-60 degrees, a few hundred metres
        # out, on a leg flyable at the valley slice if possible, else under the ceiling.
        bearing = math.atan2(*(t - s)[::-1])
        best = None
        for _ in range(60):
            a = bearing + math.radians(rng.uniform(-60, 60))
            r = rng.uniform(*prof["direction_m"])
            p = s + r * np.array([math.cos(a), math.sin(a)])
            top = dem.line_max(s, p)
            if top + clearance <= skel:
                best = p
                break
            if best is None and top + clearance <= ceiling:
                best = p
        if best is None:
            why["no direction point"] += 1
            continue
        if prof["vehicle"] == "fixed-wing":
            best = launch_direction(dem, s, hs, bearing, float(np.hypot(*(best - s))))
            if best is None:
                why["no take-off heading"] += 1
                continue
        return dict(kind=kind, start=s, goal=t, direction=best, clearance=clearance,
                    turn_radius=turn, skeleton_alt=skel, ceiling=float(ceiling),
                    ground_start=hs, ground_goal=hg, ridge=ridge, lowest_connecting=c_lo,
                    distance_m=d)
    raise RuntimeError(f"{dem.g.name}: no {kind} mission after 3000 draws: {dict(why)}")


def spec_text(name: str, dem_name: str, m: dict, lonlat: dict, prof: dict, seed: int) -> str:
    def ll(k):
        lon, lat = lonlat[k]
        return f'"{lat:.6f},{lon:.6f}"'

    lines = [
        f"# corpus: kind={m['kind']} seed={seed} dem={dem_name}; generated by benches/corpus/generate.py",
        f"# start ground {m['ground_start']:.0f} m, goal ground {m['ground_goal']:.0f} m, "
        f"{m['distance_m'] / 1000:.1f} km apart; the straight line's highest ground "
        f"(within {LATERAL_MARGIN_M:.0f} m) {m['ridge']:.0f} m"
        + (f"; lowest connecting ceiling ~{m['lowest_connecting']:.0f} m" if m["lowest_connecting"] else ""),
        f'name = "{name}"',
        f'dem = "../../../dem/{demgrid.DEMS[dem_name]}"',
        f"start = {ll('start')}",
        f"direction = {ll('direction')}",
        f"goal = {ll('goal')}",
        f"skeleton_alt = {m['skeleton_alt']:.1f}",
        f"clearance = {m['clearance']:.1f}",
        f"ceiling = {m['ceiling']:.1f}",
        f"turn_radius = {m['turn_radius']:.1f}",
        f'vehicle = "{prof["vehicle"]}"',
    ]
    if "cruise_speed" in prof:
        lines.append(f"cruise_speed = {prof['cruise_speed']:.1f}")
    lines += [
        f'firmware = "{prof["firmware"]}"',
        'frame = "relative"',
        'end = "loiter"',
        "seed = 1",
        'out_dir = "../../../out/corpus"',
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--per-dem", type=int, default=20)
    ap.add_argument("--dems", nargs="*", default=list(demgrid.DEMS))
    ap.add_argument("--out-dir", type=Path, default=MISSIONS,
                    help="a directory beside missions/ (the specs name the DEM by a path "
                         "relative to it), e.g. missions-heldout/ for missions drawn with "
                         "another seed that the planner was never tuned on")
    args = ap.parse_args()
    out_dir = args.out_dir.resolve()
    if out_dir.parent != HERE:
        ap.error(f"--out-dir must be a directory in {HERE}")
    out_dir.mkdir(exist_ok=True)
    for i, name in enumerate(demgrid.DEMS):
        if name not in args.dems:
            continue
        dem = Dem(name)
        prof = PROFILES[name]
        rng = np.random.default_rng([args.seed, i])
        missions = []
        for k in range(args.per_dem):
            missions.append(draw_mission(dem, prof, "around" if k % 2 == 0 else "over", rng))
        pts = np.array([m[key] for m in missions for key in ("start", "direction", "goal")])
        ll = dem.g.to_wgs84(pts).reshape(len(missions), 3, 2)
        for k, m in enumerate(missions):
            lonlat = dict(start=ll[k, 0], direction=ll[k, 1], goal=ll[k, 2])
            spec_name = f"{name}-{k + 1:02d}"
            (out_dir / f"{spec_name}.toml").write_text(
                spec_text(spec_name, name, m, lonlat, prof, args.seed))
        print(f"{name}: {len(missions)} missions")


if __name__ == "__main__":
    main()
