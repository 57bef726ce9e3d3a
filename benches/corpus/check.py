"""An independent clearance check of a written QGC WPL 110 mission (issue #10 item 7).

`mavplan check` shares the planner's terrain code, so it cannot vouch for the planner.
This check shares nothing with mavplan but the DEM file:

- the mission is read from the `.waypoints` text (home = item 0, AMSL; frame 3 =
  relative: + home altitude; frame 0 = AMSL; the terrain frame is refused);
- the flown path is rebuilt in the DEM's metric frame (demgrid.py; conversions by
  gdaltransform): the take-off point at the take-off altitude, then straight legs
  between the positional items, with a fillet of the turn radius at every interior
  waypoint (tangent R tan(theta/2) before and after it, shortened to half of a leg
  when the leg is shorter, with the radius shrunk to match), and the loiter circle
  at the goal when the item flies one (fixed wing: radius max(|param3|, turn radius)).
  Altitude is linear along each leg, as the autopilot interpolates it; across a fillet
  it runs linearly from the altitude at one tangent point to that at the other;
- the path is sampled at most half a DEM cell apart, and at each sample across the
  track at offsets up to the lateral margin either side, again half a cell apart;
- the ground at each point is the bilinear value of the DEM's own four nearest pixels,
  read with `gdallocationinfo -valonly` (GDAL 3.6 has no `-r bilinear` there, so the
  pixels are read and weighted here); a void or the world outside the DEM is ground
  at +infinity;
- the answer is the smallest (altitude - highest ground across the track) over the
  path, beside the clearance asked for, and the highest altitude beside the ceiling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import demgrid

# The share of a fixed wing's climb gradient by which the clearance it needs grows on
# its climb-out (PANS-OPS: 0.8 % for a 3.3 % design gradient; TERPS: 48 of 200 ft/NM).
CLIMB_OUT_SHARE = 0.24
POSITIONAL = {16, 17, 18, 19, 21, 22, 31}  # WAYPOINT, LOITER_*, LAND, TAKEOFF, LOITER_TO_ALT


@dataclass
class Item:
    seq: int
    frame: int
    cmd: int
    params: tuple[float, float, float, float]
    lat: float
    lon: float
    alt: float


def read_wpl(path: Path) -> list[Item]:
    lines = path.read_text().splitlines()
    if not lines or not lines[0].startswith("QGC WPL 110"):
        raise ValueError(f"{path}: not QGC WPL 110")
    items = []
    for line in lines[1:]:
        f = line.split("\t")
        if len(f) < 12:
            continue
        p = tuple(float(v) for v in f[4:8])
        items.append(Item(int(f[0]), int(f[2]), int(f[3]), p, float(f[8]), float(f[9]),
                          float(f[10])))
    return items


class NativeDem:
    """The DEM's own pixels, read point by point with gdallocationinfo."""

    def __init__(self, path: Path):
        info = demgrid.gdal_info(path)
        self.path = path
        self.gt = info["geoTransform"]
        self.cols, self.rows = info["size"]
        self.nodata = info["bands"][0].get("noDataValue")
        self.geographic = info["coordinateSystem"]["wkt"].lstrip().startswith("GEOGCRS")
        self.cell_m = None  # set by the caller from the metric grid

    def pixels(self, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Values of whole pixels (NaN for nodata and outside)."""
        text = "\n".join(f"{c + 0.5} {r + 0.5}" for c, r in zip(cols, rows)) + "\n"
        out = demgrid.run(["gdallocationinfo", "-valonly", str(self.path)], text)
        vals = out.split("\n")[: len(cols)]
        v = np.array([float(s) if s.strip() else np.nan for s in vals])
        if self.nodata is not None:
            v[np.float32(v) == np.float32(self.nodata)] = np.nan
        return v

    def bilinear(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Bilinear at pixel coordinates (px, py) in GDAL's convention (0,0 = top-left corner)."""
        fx = px - 0.5
        fy = py - 0.5
        inside = (px >= 0) & (px <= self.cols) & (py >= 0) & (py <= self.rows)
        fx = np.clip(fx, 0, self.cols - 1)
        fy = np.clip(fy, 0, self.rows - 1)
        x0 = np.minimum(np.floor(fx).astype(np.int64), self.cols - 2)
        y0 = np.minimum(np.floor(fy).astype(np.int64), self.rows - 2)
        tx, ty = fx - x0, fy - y0
        corners = [(x0, y0, (1 - tx) * (1 - ty)), (x0 + 1, y0, tx * (1 - ty)),
                   (x0, y0 + 1, (1 - tx) * ty), (x0 + 1, y0 + 1, tx * ty)]
        need = np.unique(np.concatenate([np.c_[c[inside], r[inside]]
                                         for c, r, w in corners]), axis=0)
        vals = self.pixels(need[:, 0], need[:, 1])
        key = need[:, 1] * self.cols + need[:, 0]
        order = np.argsort(key)
        key, vals = key[order], vals[order]
        out = np.zeros(px.shape)
        bad = ~inside
        for c, r, w in corners:
            k = r * self.cols + c
            idx = np.clip(np.searchsorted(key, k), 0, len(key) - 1)
            v = np.where(inside & (key[idx] == k), vals[idx], np.nan)
            carries = w > 0
            bad |= carries & np.isnan(v)
            out += np.where(carries & ~np.isnan(v), v, 0.0) * w
        out[bad] = np.nan
        return out


def flown_path(pts: np.ndarray, alts: np.ndarray, turn_radius: float, step: float):
    """Samples (x, y, z, tangent angle) of legs with fillets through 2-D vertices `pts`."""
    n = len(pts)
    # Tangent points: at each interior vertex, d before and after it.
    # A turn is flown at the turn radius where its arc fits between the arcs of its
    # neighbours (each at the turn radius too); one that does not fit is cut to half of
    # its shorter leg (a tighter arc: what a multirotor that slows for it flies; a fixed
    # wing's mission with such a turn is refused by mavplan's own check).
    d_in = np.zeros(n)  # distance before vertex i where its fillet starts (on leg i-1)
    arcs = {}
    legs = np.hypot(*(np.diff(pts, axis=0).T)) if n > 1 else np.zeros(0)
    theta = np.zeros(n)
    full = np.zeros(n)
    for i in range(1, n - 1):
        la, lb = legs[i - 1], legs[i]
        if la < 1e-6 or lb < 1e-6:
            continue
        cosang = np.clip(np.dot(pts[i] - pts[i - 1], pts[i + 1] - pts[i]) / (la * lb), -1, 1)
        theta[i] = math.acos(cosang)
        if theta[i] >= 1e-4:
            full[i] = turn_radius * math.tan(theta[i] / 2) if theta[i] < math.pi - 1e-9 else math.inf
    for i in range(1, n - 1):
        if theta[i] < 1e-4:
            continue
        la, lb = legs[i - 1], legs[i]
        fits = full[i] <= la - full[i - 1] + 1e-9 and full[i] <= lb - full[i + 1] + 1e-9
        d = full[i] if fits else min(full[i], la / 2, lb / 2)
        d_in[i] = d
        arcs[i] = (theta[i], d / math.tan(theta[i] / 2))

    def leg_alt(i, s):  # altitude on leg i (pts[i] -> pts[i+1]) at distance s from pts[i]
        L = np.hypot(*(pts[i + 1] - pts[i]))
        return alts[i] + (alts[i + 1] - alts[i]) * (s / L if L > 0 else 1.0)

    out = []
    for i in range(n - 1):
        p, q = pts[i], pts[i + 1]
        L = np.hypot(*(q - p))
        if L < 1e-6:
            continue
        u = (q - p) / L
        s0 = d_in[i] if i in arcs else 0.0  # the fillet at vertex i covered the first d
        s1 = L - (d_in[i + 1] if (i + 1) in arcs else 0.0)
        k = max(2, int(math.ceil((s1 - s0) / step)) + 1)
        s = np.linspace(s0, s1, k)
        ang = math.atan2(u[1], u[0])
        out.append(np.c_[p[0] + u[0] * s, p[1] + u[1] * s, leg_alt(i, s), np.full(k, ang)])
        if (i + 1) in arcs:
            theta, r = arcs[i + 1]
            v = pts[i + 2] - q
            v = v / np.hypot(*v)
            turn = np.sign(u[0] * v[1] - u[1] * v[0])  # +1 left (counter-clockwise)
            t0 = q - u * d_in[i + 1]
            centre = t0 + turn * r * np.array([-u[1], u[0]])
            z0 = leg_alt(i, s1)
            z1 = leg_alt(i + 1, d_in[i + 1])
            k = max(2, int(math.ceil(r * theta / step)) + 1)
            f = np.linspace(0, 1, k)
            a0 = math.atan2(t0[1] - centre[1], t0[0] - centre[0])
            a = a0 + turn * theta * f
            out.append(np.c_[centre[0] + r * np.cos(a), centre[1] + r * np.sin(a),
                             z0 + (z1 - z0) * f, a + turn * math.pi / 2])
    return np.concatenate(out)


def circle(centre: np.ndarray, radius: float, alt: float, step: float) -> np.ndarray:
    k = max(8, int(math.ceil(2 * math.pi * radius / step)) + 1)
    a = np.linspace(0, 2 * math.pi, k)
    return np.c_[centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a),
                 np.full(k, alt), a + math.pi / 2]


def helix(prev: np.ndarray, centre: np.ndarray, radius: float, ccw: float, z_in: float,
          z_top: float, nxt: np.ndarray, climb_deg: float, step: float):
    """Samples of a NAV_LOITER_TO_ALT flown from `prev`: the straight leg to the circle's
    entry tangent point at `z_in`, the circle (counter-clockwise when ccw = +1) climbing at
    `climb_deg` until `z_top`, then on round at `z_top` to the tangent point whose heading
    points at `nxt` (param1 = 1: leave on the heading of the next leg). Returns the samples
    (x, y, z, tangent angle) before the exit and the exit point."""

    def tangent_angle(p: np.ndarray, entry: bool) -> float:
        d = max(float(np.hypot(*(p - centre))), radius)
        beta = math.acos(min(1.0, radius / d))
        base = math.atan2(p[1] - centre[1], p[0] - centre[0])
        # Arriving counter-clockwise touches at base + beta, leaving at base - beta.
        return base + (beta if entry else -beta) * ccw

    a_in = tangent_angle(prev, True)
    t_in = centre + radius * np.array([math.cos(a_in), math.sin(a_in)])
    out = []
    leg = float(np.hypot(*(t_in - prev)))
    if leg > 1e-6:
        k = max(2, int(math.ceil(leg / step)) + 1)
        f = np.linspace(0, 1, k)
        ang = math.atan2(*(t_in - prev)[::-1])
        out.append(np.c_[prev[0] + (t_in[0] - prev[0]) * f, prev[1] + (t_in[1] - prev[1]) * f,
                         np.full(k, z_in), np.full(k, ang)])
    climb_arc = max(0.0, z_top - z_in) / math.tan(math.radians(climb_deg))
    a_out = tangent_angle(nxt, False)
    # Sweep from the entry, climbing, then on to the first exit angle after the climb.
    swept_climb = climb_arc / radius
    rest = ((a_out - (a_in + ccw * swept_climb)) * ccw) % (2 * math.pi)
    total = swept_climb + rest
    k = max(8, int(math.ceil(radius * total / step)) + 1)
    sweep = np.linspace(0, total, k)
    a = a_in + ccw * sweep
    z = np.minimum(z_in + radius * sweep * math.tan(math.radians(climb_deg)), max(z_top, z_in))
    out.append(np.c_[centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), z,
                     a + ccw * math.pi / 2])
    exit_pt = centre + radius * np.array([math.cos(a_out), math.sin(a_out)])
    return np.concatenate(out), exit_pt


def check_mission(wpl: Path, grid: demgrid.MetricGrid, native: NativeDem, *,
                  clearance: float, ceiling: float, turn_radius: float,
                  lateral_margin: float, fixed_wing: bool, start_z: float,
                  max_climb_deg: float = 12.0) -> dict:
    """Clearance of the flight a `.waypoints` file describes.

    A fixed wing's climb-out is flown as it is written: from home (on the ground) along
    the take-off line to the NAV_TAKEOFF point, on through any waypoints before a
    NAV_LOITER_TO_ALT, round that helix (climbing at `max_climb_deg`, the aircraft's
    limit) and out on the tangent towards the next waypoint. On the climb-out the height
    it needs above the ground grows with the distance flown from home at a quarter of
    the climb gradient (`climbout_margin_m` >= 0 says it has it), and from where that
    reaches the clearance, for the whole route, the clearance holds. (A multirotor:
    above the ground until it first has the clearance.)
    """
    items = read_wpl(wpl)
    home = items[0]
    pos = []
    helices = {}  # index in pos of a NAV_LOITER_TO_ALT -> (radius, ccw)
    loiter_r = 0.0
    for it in items[1:]:
        if it.cmd not in POSITIONAL:
            continue
        if it.frame == 10:
            raise ValueError("terrain-frame missions are not checked here")
        alt = it.alt + (home.alt if it.frame in (3, 6) else 0.0)
        lat, lon = it.lat, it.lon
        if (lat == 0 and lon == 0) or math.isnan(lat) or math.isnan(lon):
            lat, lon = home.lat, home.lon  # a take-off without a position climbs at home
        if it.cmd == 22 and fixed_wing and not pos:
            pos.append((home.lon, home.lat, home.alt))  # the take-off run starts at home
        if it.cmd == 31:
            r = abs(it.params[1]) or turn_radius
            # MAVLink: a positive loiter radius is clockwise, negative counter-clockwise.
            helices[len(pos)] = (max(r, turn_radius) if fixed_wing else r,
                                 -1.0 if it.params[1] >= 0 else 1.0)
        pos.append((lon, lat, alt))
        if it.cmd == 17:
            r = abs(it.params[2])
            loiter_r = max(r, turn_radius) if fixed_wing else r
    ll = np.array([[p[0], p[1]] for p in pos])
    xy = grid.from_wgs84(ll)
    alts = np.array([p[2] for p in pos])
    # The cell the check must resolve: the DEM's smaller pixel side in metres.
    step = native.cell_m / 2
    # The climb-out ends where the last helix is left (or at the take-off point when
    # there is no helix); pieces are polylines with fillets, joined at the helices.
    pieces = []
    climb_end = 0
    first = 0
    for h in sorted(helices):
        if h > first:
            pieces.append(flown_path(xy[first:h], alts[first:h], turn_radius, step))
        r, ccw = helices[h]
        prev = xy[h - 1] if h > 0 else xy[h]
        nxt = xy[h + 1] if h + 1 < len(xy) else xy[h]
        z_in = alts[h - 1] if h > 0 else alts[h]
        samples_h, exit_pt = helix(prev, xy[h], r, ccw, z_in, alts[h], nxt, max_climb_deg, step)
        pieces.append(samples_h)
        climb_end = sum(len(p) for p in pieces)
        xy = xy.copy()
        xy[h] = exit_pt  # the route on from the helix starts at its exit tangent point
        first = h
    pieces.append(flown_path(xy[first:], alts[first:], turn_radius, step))
    path = np.concatenate(pieces)
    if not helices and fixed_wing and len(pos) > 1:
        # A straight climb-out: from home past the take-off point to the first waypoint.
        end = xy[min(2, len(xy) - 1)]
        climb_end = max(1, int(np.argmin(np.hypot(path[:, 0] - end[0], path[:, 1] - end[1]))))
    length_m = float(np.sum(np.sqrt(np.sum(np.diff(path[:, :3], axis=0) ** 2, axis=1))))
    if not fixed_wing:
        # The take-off climbs straight up from where OMPL's start is to the first item.
        length_m += max(0.0, alts[0] - start_z)
    samples = path
    if loiter_r > 0:
        samples = np.concatenate([path, circle(xy[-1], loiter_r, alts[-1], step)])
    n_off = int(math.ceil(lateral_margin / step)) if lateral_margin > 0 else 0
    offs = np.linspace(-lateral_margin, lateral_margin, 2 * n_off + 1) if n_off else np.zeros(1)
    nx = -np.sin(samples[:, 3])
    ny = np.cos(samples[:, 3])
    X = samples[:, 0:1] + nx[:, None] * offs[None, :]
    Y = samples[:, 1:2] + ny[:, None] * offs[None, :]
    flat = np.c_[X.ravel(), Y.ravel()]
    gt = native.gt
    if native.geographic:
        lonlat = grid.to_wgs84(flat)
        px = (lonlat[:, 0] - gt[0]) / gt[1]
        py = (lonlat[:, 1] - gt[3]) / gt[5]
    else:  # the metric frame is the DEM's own CRS
        px = (flat[:, 0] - gt[0]) / gt[1]
        py = (flat[:, 1] - gt[3]) / gt[5]
    ground = native.bilinear(px, py).reshape(X.shape)
    ground = np.where(np.isnan(ground), np.inf, ground)
    worst_ground = ground.max(axis=1)
    if fixed_wing and climb_end > 0:
        # The launch field (within a DEM cell or the lateral margin of home, whichever is
        # more) is the operator's to choose: a DEM cannot resolve a runway, so there only
        # the ground under the track counts, not the ground beside it.
        site_m = max(native.cell_m, lateral_margin)
        near = np.hypot(samples[:, 0] - xy[0][0], samples[:, 1] - xy[0][1]) <= site_m
        near[climb_end:] = False
        centre = ground[:, offs.size // 2]
        worst_ground = np.where(near, centre, worst_ground)
    agl_all = samples[:, 2] - worst_ground
    # A fixed wing's climb-out, as departures are designed (PANS-OPS, TERPS): the height
    # it needs above the ground grows with the horizontal distance flown from home at
    # CLIMB_OUT_SHARE of its climb gradient, and the clearance holds from where that
    # reaches it. A multirotor climbs vertically: above the ground until it first has
    # the clearance (its climb-out samples end at climb_end).
    flown = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(samples[:, 0]),
                                                      np.diff(samples[:, 1])))])
    climbout_margin = None
    if fixed_wing:
        gradient = CLIMB_OUT_SHARE * math.tan(math.radians(max_climb_deg))
        site_m = max(native.cell_m, lateral_margin)
        # Measured from the edge of the launch site, as a departure's from the end of
        # the runway.
        low_end = int(np.searchsorted(flown, site_m + clearance / gradient))
        need = gradient * flown[:low_end]
        # On the launch site only the ground under the track counts, and only above it.
        off_site = np.hypot(samples[:low_end, 0] - xy[0][0],
                            samples[:low_end, 1] - xy[0][1]) > site_m
        climb = agl_all[:low_end]
        margins = np.where(off_site, climb - gradient * np.maximum(flown[:low_end] - site_m, 0.0),
                           np.where(climb < 0, climb, np.inf))
        climbout_margin = float(margins.min()) if low_end > 0 else None
        if climbout_margin is not None and math.isinf(climbout_margin):
            climbout_margin = None
    else:
        climb = agl_all[:climb_end]
        reached = np.nonzero(climb >= clearance)[0]
        low_end = int(reached[0]) if len(reached) else climb_end
        climbout_margin = float(climb[:low_end].min()) if low_end > 0 else None
    low_end = min(low_end, len(agl_all) - 1)
    agl = agl_all[low_end:]
    i = int(np.argmin(agl)) + low_end
    agl = agl_all
    at = grid.to_wgs84(samples[i:i + 1, :2])[0]
    return dict(min_clearance_m=float(agl[i]) if math.isfinite(agl[i]) else None,
                min_clearance_at=f"{at[1]:.6f},{at[0]:.6f}",
                unknown_ground=bool(np.isinf(worst_ground).any()),
                climbout_margin_m=climbout_margin,
                margin_m=float(agl[i] - clearance) if math.isfinite(agl[i]) else None,
                max_alt_m=float(samples[:, 2].max()), over_ceiling_m=float(samples[:, 2].max() - ceiling),
                length_m=length_m, samples=int(X.size), step_m=step)
