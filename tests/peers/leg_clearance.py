#!/usr/bin/env python3
"""Independent check of a .waypoints mission's straight legs against a DEM.

Reads the file with pymavlink's MAVWPLoader (not our reader), walks every leg
between consecutive positional NAV items in steps of STEP metres (positions
linear in latitude/longitude, altitude linear along the leg, as autopilots fly
them), and asks GDAL's own `gdallocationinfo -wgs84` for the ground height of the
DEM pixel under each point. Prints JSON: per leg {from, to, min_clearance_m,
lat, lon}. Takeoff climbs and landing descents (vertical at one position) and
RTL are not legs here. Nor is anything to or from a NAV_LOITER_TO_ALT (its
position is the centre of the circle flown, not a point on the path), and with
`fixed-wing` nothing from the NAV_TAKEOFF: a fixed wing's take-off ends at its
take-off height, below the clearance by design, and climbs from there on a path
that is not a straight leg (tests/whole_flight.rs holds that part of the flight).

Usage: leg_clearance.py FILE.waypoints DEM STEP_M [fixed-wing]
"""
import json
import math
import subprocess
import sys

try:
    from pymavlink import mavwp
except ImportError as e:
    print(f"pymavlink is not installed ({e}); pip install pymavlink", file=sys.stderr)
    sys.exit(2)

NAV_POSITIONAL = {16, 17, 18, 19, 21, 22, 31}  # waypoint, loiters, land, takeoff, loiter-to-alt
FRAME_AMSL = {0, 5}
FRAME_REL = {3, 6}
FRAME_TERRAIN = {10, 11}


def main():
    path, dem, step = sys.argv[1], sys.argv[2], float(sys.argv[3])
    fixed_wing = len(sys.argv) > 4 and sys.argv[4] == "fixed-wing"
    loader = mavwp.MAVWPLoader()
    loader.load(path)
    items = [loader.wp(i) for i in range(loader.count())]
    home = items[0]
    pts = []  # (seq, lat, lon, alt, kind)
    for it in items[1:]:
        if it.command not in NAV_POSITIONAL:
            continue
        lat, lon = it.x, it.y
        if lat == 0 and lon == 0:
            lat, lon = (pts[-1][1], pts[-1][2]) if pts else (home.x, home.y)
        if it.frame in FRAME_AMSL:
            kind, alt = "amsl", it.z
        elif it.frame in FRAME_REL:
            kind, alt = "amsl", home.z + it.z
        elif it.frame in FRAME_TERRAIN:
            kind, alt = "agl", it.z
        else:
            continue
        if it.command == 21:  # land: fly there at the current altitude, then descend
            pts.append((it.seq, lat, lon, pts[-1][3], pts[-1][4], it.command))
            break
        pts.append((it.seq, lat, lon, alt, kind, it.command))
    queries, owners = [], []
    m_per_deg_lat = 111_132.0
    for k in range(len(pts) - 1):
        a, b = pts[k], pts[k + 1]
        if 31 in (a[5], b[5]) or (fixed_wing and a[5] == 22):
            continue
        m_per_deg_lon = 111_320.0 * math.cos(math.radians(a[1]))
        d = math.hypot((b[1] - a[1]) * m_per_deg_lat, (b[2] - a[2]) * m_per_deg_lon)
        n = max(1, int(math.ceil(d / step)))
        for j in range(n + 1):
            f = j / n
            lat = a[1] + f * (b[1] - a[1])
            lon = a[2] + f * (b[2] - a[2])
            alt = a[3] + f * (b[3] - a[3])
            queries.append(f"{lon:.9f} {lat:.9f}")
            owners.append((k, lat, lon, alt, a[4]))
    out = subprocess.run(
        ["gdallocationinfo", "-wgs84", "-valonly", dem],
        input="\n".join(queries) + "\n",
        capture_output=True,
        text=True,
        check=True,
    ).stdout.splitlines()
    legs = {}
    for (k, lat, lon, alt, kind), v in zip(owners, out):
        v = v.strip()
        ground = float(v) if v else None
        if ground is None:
            clearance = -1e9  # outside the DEM: never safe
        elif kind == "agl":
            clearance = alt
        else:
            clearance = alt - ground
        best = legs.get(k)
        if best is None or clearance < best["min_clearance_m"]:
            legs[k] = {
                "from": pts[k][0],
                "to": pts[k + 1][0],
                "min_clearance_m": clearance,
                "lat": lat,
                "lon": lon,
            }
    print(json.dumps([legs[k] for k in sorted(legs)]))


if __name__ == "__main__":
    main()
