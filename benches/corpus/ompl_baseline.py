#!/usr/bin/env python3
"""OMPL baseline for the mission corpus: BIT* in 3-D over the DEM (issue #10 item 7).

For each spec: a 3-D RealVectorStateSpace in the DEM's metric frame (demgrid.py: the
DEM's own grid when it is projected, its UTM zone when geographic); a state is valid
when the bilinear terrain under it is known and z >= terrain + clearance and
z <= ceiling (voids and the world outside the DEM are invalid). Motions are checked
at points at most half a DEM cell apart, vectorized with numpy. The objective is path
length.

Start: above the start at the take-off height mavplan uses (ground + max(takeoff_agl,
clearance)). Goal: above the goal at any valid altitude up to the ceiling (a set of
goal states, clearance/2 apart), since the mission's goal altitude is the route's.
OMPL ignores the turn radius, the direction point, the climb limits and the lateral
margin (unless --lateral-margin is given): its length is a lower bound for mavplan's.

With --climb-limits, a motion is also valid only when it climbs and descends within
the vehicle's limits (the spec's max_climb and max_descent, else mavplan's defaults:
12° and 12° for a fixed wing, 45° and 30° for a multirotor), so a climb higher than a
straight line allows is flown as BIT* finds it (zig-zags with sharp corners: still
no turn radius), and the length is a lower bound for a vehicle that cannot climb
vertically. It runs Informed RRT* (see PLANNERS) and writes ompl_results_climb.json.

With --airplane (fixed wings only), the vehicle is a Dubins airplane (OMPL's
OwenStateSpace, after Owen, Beard and McLain 2015): it starts above the start on the
take-off heading (towards the direction point), turns at no less than the spec's turn
radius, climbs and descends at no more than the smaller of the two limits (helices where
a straight climb is too short), and reaches the goal on any of 8 headings. OMPL's
informed sampler has no such space, so BIT* cannot run: RRT* on uniform samples (OMPL
warns that the space's distance is not symmetric; every motion of the answer is checked
again). Its length is the fair bound for a fixed wing, as far as RRT* converges in the
time limit (an estimate from above of the airplane's optimum, not a proof). It writes
ompl_results_airplane.json.

With --airplane --from-ground the airplane leaves the ground at the start, as the
mission's take-off does, instead of starting at the clearance above it: past the 30 m
launch field the height it needs above the ground grows at 0.24 x tan(limit) with its
distance from the start (the straight line, never more than the distance flown) up to
the clearance, the rule mavplan's check holds a fixed wing's climb-out to
(docs/mission.md). Where a mission climbs at the limit from the start, starting at the
clearance saves clearance / tan(limit) of run (376 m for 80 m at 12°), which no fixed
wing has. It writes ompl_results_airplane_ground.json.

With --takeoff-run as well, the airplane starts where mavplan's NAV_TAKEOFF ends: it
climbs straight ahead on the take-off heading at the limit to takeoff_agl (60 m, 282 m
of run at 12°), as PX4 and ArduPlane fly a fixed-wing take-off, and is free to turn
only from there; that run is added to its length. Without it the airplane turns from
the first metre. It writes ompl_results_airplane_takeoff.json.

Lengths are 3-D, in the metric frame's metres. Time to first solution is wall time
from solve() to OMPL's first solution callback.

    python3 benches/corpus/ompl_baseline.py [--time-limit 30] [--out FILE] [SPEC...]

Never run in CI: the committed ompl_results.json is the data the runner reads.
"""

from __future__ import annotations

import argparse
import hashlib
import re
import json
import math
import os
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

import demgrid

HERE = Path(__file__).resolve().parent


def spec_sha256(p: Path, with_direction: bool = False) -> str:
    """A hash of what the baseline reads from the spec: every line but comments and the
    direction point (OMPL has no initial heading, but the airplane's starts on it), so
    choosing another take-off heading does not make a 10 s solve stale."""
    skip = r"\s*#" if with_direction else r"\s*(#|direction\s*=)"
    keep = [line for line in p.read_text().splitlines() if not re.match(skip, line)]
    return hashlib.sha256("\n".join(keep).encode()).hexdigest()[:16]


def dem_name_of(spec_path: Path, spec: dict) -> str:
    file = (spec_path.parent / spec["dem"]).resolve().name
    for name, f in demgrid.DEMS.items():
        if f == file:
            return name
    raise SystemExit(f"{spec_path}: {file} is not a shipped DEM")


def takeoff_agl_m(spec: dict) -> float:
    default = 30.0 if spec.get("vehicle", "fixed-wing") == "multirotor" else 60.0
    return max(spec.get("takeoff_agl", default), spec["clearance"])


class Terrain:
    """Validity of states and straight motions against one spec's limits."""

    def __init__(self, grid: demgrid.MetricGrid, clearance: float, ceiling: float,
                 lateral_margin: float, slopes: tuple[float, float] | None = None):
        self.g = grid
        # (rise over run climbing, fall over run descending), or None: any slope.
        self.slopes = slopes
        self.clearance = clearance
        self.ceiling = ceiling
        # From the ground (--from-ground): the launch point and the rise over run at
        # which the height needed above the ground grows from it (see need()).
        self.launch = None
        self.grow = 0.0
        self.step = grid.cell_m / 2
        # The ground itself, for the launch field: mavplan's check leaves the ground
        # there (within the lateral margin of the launch) to the operator.
        self.raw = grid
        h = grid.h
        if lateral_margin > 0:
            from scipy import ndimage

            r = int(math.ceil(lateral_margin / grid.cell_m))
            y, x = np.mgrid[-r:r + 1, -r:r + 1]
            k = x * x + y * y <= r * r
            h = ndimage.maximum_filter(np.where(np.isnan(h), np.inf, h), footprint=k,
                                       mode="constant", cval=np.inf)
            h = np.where(np.isfinite(h), h, np.nan)
            self.g = demgrid.MetricGrid(grid.name, grid.path, grid.srs, grid.x0, grid.y0,
                                        grid.cell_m, h)

    def need(self, x, y):
        """The height needed above the ground: the clearance, or from the ground the
        rule of mavplan's check for a fixed wing's climb-out (docs/mission.md): past
        the 30 m launch field it grows at `grow` with the distance flown from the
        launch until it reaches the clearance. The straight-line distance stands for
        the distance flown, which is never shorter, so the rule is never stricter."""
        if self.launch is None:
            return self.clearance
        d = np.hypot(np.asarray(x) - self.launch[0], np.asarray(y) - self.launch[1])
        return np.minimum(self.clearance, self.grow * np.maximum(0.0, d - LAUNCH_FIELD_M))

    def on_field(self, x, y):
        """Whether (x, y) is on the launch field, where the margin does not apply."""
        if self.launch is None:
            return np.zeros(np.shape(x), dtype=bool)
        d = np.hypot(np.asarray(x) - self.launch[0], np.asarray(y) - self.launch[1])
        return d <= LAUNCH_FIELD_M

    def ok(self, x, y, z) -> np.ndarray:
        ground = self.g.sample(x, y)
        if self.raw is not self.g:
            field = self.on_field(x, y)
            if np.any(field):
                ground = np.where(field, self.raw.sample(x, y), ground)
        with np.errstate(invalid="ignore"):
            return (~np.isnan(ground)) & (z >= ground + self.need(x, y)) & (z <= self.ceiling)

    def state_ok(self, s) -> bool:
        # One state: the same bilinear rule as demgrid.bilinear, in plain Python (numpy's
        # per-call overhead dominates for single points, and BIT* asks for many).
        z = s[2]
        if z > self.ceiling:
            return False
        g = self.raw if bool(self.on_field(s[0], s[1])) else self.g
        h = g.h
        rows, cols = h.shape
        fx = (s[0] - g.x0) / g.cell_m - 0.5
        fy = (g.y0 - s[1]) / g.cell_m - 0.5
        if not (-0.5 <= fx <= cols - 0.5 and -0.5 <= fy <= rows - 0.5):
            return False
        fx = min(max(fx, 0.0), cols - 1.0)
        fy = min(max(fy, 0.0), rows - 1.0)
        x0 = min(int(fx), cols - 2)
        y0 = min(int(fy), rows - 2)
        tx = fx - x0
        ty = fy - y0
        ground = 0.0
        for w, r, c in (((1 - tx) * (1 - ty), y0, x0), (tx * (1 - ty), y0, x0 + 1),
                        ((1 - tx) * ty, y0 + 1, x0), (tx * ty, y0 + 1, x0 + 1)):
            if w > 0:
                v = h[r, c]
                if v != v:  # NaN: a void or outside carries weight
                    return False
                ground += w * v
        return bool(z >= ground + float(self.need(s[0], s[1])))

    def motion_ok(self, a, b) -> bool:
        if self.slopes is not None:
            run = math.hypot(b[0] - a[0], b[1] - a[1])
            rise = b[2] - a[2]
            if rise > self.slopes[0] * run + 1e-9 or -rise > self.slopes[1] * run + 1e-9:
                return False
        d = math.dist((a[0], a[1], a[2]), (b[0], b[1], b[2]))
        n = max(2, int(math.ceil(d / self.step)) + 1)
        t = np.linspace(0.0, 1.0, n)
        return bool(self.ok(a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t,
                            a[2] + (b[2] - a[2]) * t).all())


AIRPLANE_GOAL_HEADINGS = 8
# mavplan's check: the launch field (the lateral margin), and the share of the climb
# gradient at which a fixed wing's climb-out needs height above the ground.
LAUNCH_FIELD_M = 30.0
CLIMB_OUT_CLEARANCE_SHARE = 0.24


def climb_limits_deg(spec: dict) -> tuple[float, float]:
    """The spec's climb and descent limits, else mavplan's defaults for its vehicle."""
    multirotor = spec.get("vehicle", "fixed-wing") == "multirotor"
    return (float(spec.get("max_climb", 45.0 if multirotor else 12.0)),
            float(spec.get("max_descent", 30.0 if multirotor else 12.0)))


# BIT* is the baseline. With a slope-limited motion check it was seen to hang
# inside solve() past any time limit (exploradores-17, RNG seed 1: a first solution
# after 43 000 samples, then no return), so the climb-limited baseline uses Informed
# RRT*, which stops on time.
PLANNERS = {"bitstar": og.BITstar, "informed-rrtstar": og.InformedRRTstar,
            "rrtstar": og.RRTstar}


def solve(spec_path: Path, time_limit_s: float, seed: int, lateral_margin: float,
          climb_limits: bool = False, planner_name: str = "bitstar",
          airplane: bool = False, from_ground: bool = False,
          takeoff_run: bool = False) -> dict:
    spec = tomllib.loads(spec_path.read_text())
    name = dem_name_of(spec_path, spec)
    grid = demgrid.load(name)
    clearance = float(spec["clearance"])
    ceiling = float(spec["ceiling"])
    limits = climb_limits_deg(spec) if climb_limits else None
    slopes = None if limits is None else tuple(math.tan(math.radians(d)) for d in limits)
    terrain = Terrain(grid, clearance, ceiling, lateral_margin, slopes)

    def lonlat(key):
        lat, lon = map(float, spec[key].split(","))
        return [lon, lat]

    sg = grid.from_wgs84(np.array([lonlat("start"), lonlat("goal")]))
    ground = grid.sample(sg[:, 0], sg[:, 1])
    start_z = float(ground[0]) + takeoff_agl_m(spec)
    if from_ground:
        # A fixed wing leaves the ground at the start, as mavplan's mission does, and
        # climbs out under the check's rule (Terrain.need).
        start_z = float(ground[0]) + 0.1  # a decimetre up, for the rounding
        terrain.launch = (float(sg[0, 0]), float(sg[0, 1]))
        terrain.grow = CLIMB_OUT_CLEARANCE_SHARE * math.tan(math.radians(min(climb_limits_deg(spec))))

    if airplane:
        # The Dubins airplane (Owen, Beard and McLain 2015): turns at no less than the
        # turn radius, climbs and descends at no more than the limit (one pitch limit:
        # the smaller of the two), in a helix where a straight climb is too short.
        limits = climb_limits_deg(spec)
        space = ob.OwenStateSpace(float(spec["turn_radius"]), math.radians(min(limits)))
    else:
        space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    rows, cols = grid.h.shape
    lo = [grid.x0, grid.y0 - rows * grid.cell_m,
          float(np.nanmin(grid.h)) + (0.0 if from_ground else clearance)]
    hi = [grid.x0 + cols * grid.cell_m, grid.y0, ceiling]
    for i in range(3):
        bounds.setLow(i, lo[i])
        bounds.setHigh(i, hi[i])
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(terrain.state_ok)

    class Motion(ob.MotionValidator):
        def checkMotion(self, a, b, *rest):
            return terrain.motion_ok(a, b)

    # The airplane's motions are Dubins-airplane curves: OMPL's own validator checks
    # states along them at the resolution below (Python's one, given OMPL's states
    # through the base class, crashed in interpolate).
    motion = ob.OwenMotionValidator(si) if airplane else Motion(si)
    si.setMotionValidator(motion)
    # Also for OMPL's own interpolating checks (path simplification, if ever used).
    extent = space.getMaximumExtent() if airplane else math.dist(lo, hi)
    si.setStateValidityCheckingResolution(terrain.step / extent)
    si.setup()

    result = dict(spec=spec_path.name, spec_sha256=spec_sha256(spec_path, airplane), dem=name, time_limit_s=time_limit_s, seed=seed,
                  lateral_margin_m=lateral_margin, climb_limits_deg=limits,
                  planner=planner_name, from_ground=from_ground, takeoff_run=takeoff_run,
                  solved=False, length_m=None,
                  first_solution_s=None, start_z_m=round(start_z, 2))
    start = space.allocState()
    for i, v in enumerate((sg[0, 0], sg[0, 1], start_z)):
        start[i] = float(v)
    # The take-off heading, towards the direction point (the mission's take-off line).
    d = grid.from_wgs84(np.array([lonlat("direction")]))[0]
    u = np.array([d[0] - sg[0, 0], d[1] - sg[0, 1]])
    u = u / np.hypot(u[0], u[1])
    if airplane:
        # On that heading, as mavplan's flight starts.
        start.setYaw(math.atan2(u[1], u[0]))
    run_m = 0.0
    if takeoff_run:
        # From the top of the take-off climb, on its heading (the climb itself is the
        # one mavplan's check holds to the launch rule, and its spec's take-off clears).
        climb = math.tan(math.radians(min(climb_limits_deg(spec))))
        agl = spec.get("takeoff_agl", 60.0)
        ground_run = agl / climb
        start[0] = float(sg[0, 0] + u[0] * ground_run)
        start[1] = float(sg[0, 1] + u[1] * ground_run)
        start[2] = float(ground[0]) + agl
        run_m = math.hypot(ground_run, agl)
        result["takeoff_run_m"] = round(run_m, 1)
        result["start_z_m"] = round(float(start[2]), 2)
    if not terrain.state_ok(start):
        result["error"] = "start state invalid"
        return result
    goal = ob.GoalStates(si)
    z = float(ground[1]) + clearance
    n_goals = 0
    while z <= ceiling + 1e-9:
        # The airplane arrives on any heading (the mission ends circling the goal):
        # eight of them.
        for k in range(AIRPLANE_GOAL_HEADINGS if airplane else 1):
            g = space.allocState()
            for i, v in enumerate((sg[1, 0], sg[1, 1], z)):
                g[i] = float(v)
            if airplane:
                g.setYaw(-math.pi + 2 * math.pi * k / AIRPLANE_GOAL_HEADINGS)
            if terrain.state_ok(g):
                goal.addState(g)
                n_goals += 1
        z += clearance / 2
    if n_goals == 0:
        result["error"] = "no valid goal state"
        return result
    pdef = ob.ProblemDefinition(si)
    pdef.addStartState(start)
    pdef.setGoal(goal)
    pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    planner = PLANNERS[planner_name](si)
    if airplane:
        # OMPL's informed sampler knows no Dubins-airplane space (BIT* cannot run
        # without it): RRT* on uniform samples.
        planner.setInformedSampling(False)
    planner.setProblemDefinition(pdef)
    planner.setup()
    # Time to first solution: the termination condition, which BIT* polls every
    # iteration, notes when its best cost first becomes finite. (This OMPL's Python
    # bindings take no Python intermediate-solution callback.)
    t0 = time.perf_counter()
    first = [None]

    def stop() -> bool:
        now = time.perf_counter() - t0
        if first[0] is None and math.isfinite(planner.bestCost().value()):
            first[0] = now
        return now >= time_limit_s

    t0 = time.perf_counter()
    status = planner.solve(ob.PlannerTerminationCondition(stop))
    wall = time.perf_counter() - t0
    result["wall_s"] = round(wall, 3)
    result["status"] = str(status)
    if pdef.hasExactSolution():
        path = pdef.getSolutionPath()
        bitstar_len = path.length()
        raw = og.PathGeometric(path)
        # BIT*'s answer within the time limit, then OMPL's own shortcutting with the same
        # motion check: the shorter, the tighter the lower bound.
        og.PathSimplifier(si).simplifyMax(path)

        def points(p):
            return [[p.getState(i)[k] for k in range(3)] for i in range(p.getStateCount())]

        def valid(p) -> bool:
            # An airplane's states are joined by Dubins-airplane curves, checked as
            # the planner checked them; the others' by straight lines, with our own
            # motion check.
            if airplane:
                states = [p.getState(i) for i in range(p.getStateCount())]
                return all(si.checkMotion(a, b) for a, b in zip(states, states[1:]))
            ps = points(p)
            return all(terrain.motion_ok(a, b) for a, b in zip(ps, ps[1:]))

        # Re-check the answer: the simplifier splits motions it checked whole, and the
        # pieces are sampled at other points, so one can fail by a hair (seen once with
        # the climb limits). Then the planner's own path, whose motions were checked
        # as they are, is the answer.
        if not valid(path):
            path = raw
            result["simplified_path_failed_recheck"] = True
        assert valid(path)
        vertices = path.getStateCount()
        if airplane:
            # The curve between the states, drawn about 50 m apart.
            drawn = og.PathGeometric(path)
            drawn.interpolate(max(2, int(path.length() / 50.0)))
            pts = points(drawn)
            result.update(turn_radius_m=float(spec["turn_radius"]), max_pitch_deg=min(limits))
        else:
            pts = points(path)
        if takeoff_run:
            # The take-off climb before the planned path, from the ground at the start.
            pts = [[float(sg[0, 0]), float(sg[0, 1]), float(ground[0])]] + pts
        result.update(solved=True, length_m=round(path.length() + run_m, 1),
                      bitstar_length_m=round(bitstar_len + run_m, 1),
                      first_solution_s=None if first[0] is None else round(first[0], 4),
                      vertices=vertices,
                      path_xyz=[[round(v, 1) for v in p] for p in pts])
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("specs", nargs="*", type=Path)
    ap.add_argument("--time-limit", type=float, default=30.0, help="seconds per mission")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--lateral-margin", type=float, default=0.0,
                    help="m; 0 = the issue's definition (ground under the point)")
    ap.add_argument("--climb-limits", action="store_true",
                    help="motions climb and descend within the vehicle's limits")
    ap.add_argument("--airplane", action="store_true",
                    help="fixed wings only: the Dubins airplane (OMPL's OwenStateSpace) "
                         "from the take-off heading, turning at the turn radius and "
                         "climbing within the limit; RRT*")
    ap.add_argument("--from-ground", action="store_true",
                    help="with --airplane: start on the ground at the start, the height "
                         "needed above the ground growing as mavplan's check has it on a "
                         "fixed wing's climb-out; writes ompl_results_airplane_ground.json")
    ap.add_argument("--planner", choices=sorted(PLANNERS), default=None,
                    help="default bitstar, informed-rrtstar with --climb-limits, rrtstar "
                         "with --airplane")
    ap.add_argument("--out", type=Path, default=None,
                    help="default ompl_results.json, or ompl_results_climb.json with "
                         "--climb-limits")
    ap.add_argument("--takeoff-run", action="store_true",
                    help="with --from-ground: the airplane starts at the top of the "
                         "NAV_TAKEOFF climb on the take-off heading (its run added to the "
                         "length); writes ompl_results_airplane_takeoff.json")
    args = ap.parse_args()
    if args.from_ground and not args.airplane:
        ap.error("--from-ground needs --airplane")
    if args.takeoff_run and not args.from_ground:
        ap.error("--takeoff-run needs --from-ground")
    if args.planner is None:
        args.planner = ("rrtstar" if args.airplane
                        else "informed-rrtstar" if args.climb_limits else "bitstar")
    if args.out is None:
        args.out = HERE / ("ompl_results_airplane_takeoff.json" if args.takeoff_run
                           else "ompl_results_airplane_ground.json" if args.from_ground
                           else "ompl_results_airplane.json" if args.airplane
                           else "ompl_results_climb.json" if args.climb_limits
                           else "ompl_results.json")
    specs = args.specs or sorted((HERE / "missions").glob("*.toml"))
    if args.airplane:
        specs = [p for p in specs
                 if tomllib.loads(p.read_text()).get("vehicle", "fixed-wing") == "fixed-wing"]
    ou.setLogLevel(ou.LOG_WARN)
    ou.RNG.setSeed(args.seed)  # once, before any sampling (OMPL refuses it later)
    # Missions already in --out at the same settings, from the same spec text, are kept
    # (the runs are long); the others of the file stay as they are.
    done = {}
    command = "python3 benches/corpus/ompl_baseline.py " + " ".join(sys.argv[1:])
    commands = [command]
    if args.out.exists():
        old = json.loads(args.out.read_text())
        done = {r["spec"]: r for r in old.get("results", [])}
        prior = old.get("commands") or [old["command"]]
        commands = prior + ([command] if command not in prior else [])
    results = []
    for p in specs:
        r = done.get(p.name)
        if not (r and r["time_limit_s"] == args.time_limit and r["seed"] == args.seed
                and r["lateral_margin_m"] == args.lateral_margin
                and bool(r.get("climb_limits_deg")) == (args.climb_limits or args.airplane)
                and r.get("planner", "bitstar") == args.planner
                and r.get("spec_sha256") == spec_sha256(p, args.airplane)
                and r.get("from_ground", False) == args.from_ground
                and r.get("takeoff_run", False) == args.takeoff_run):
            r = solve(p, args.time_limit, args.seed, args.lateral_margin, args.climb_limits,
                      args.planner, args.airplane, args.from_ground, args.takeoff_run)
        results.append(r)
        print(f"{p.name}: solved={r['solved']} length_m={r['length_m']} "
              f"first={r['first_solution_s']}", flush=True)
        doc = dict(
            commands=commands,  # every command that wrote results into this file, in order
            ompl="2.0.1", planner=f"{args.planner} (defaults)", objective="path length",
            validity="z >= bilinear terrain + clearance, z <= ceiling; voids/outside invalid"
                     + ("; motions within the climb and descent limits" if args.climb_limits
                        else "")
                     + ("; Dubins-airplane motions (OwenStateSpace: the turn radius, the "
                        "smaller of the climb and descent limits as the pitch limit) from "
                        "the take-off heading, to the goal on any of 8 headings"
                        if args.airplane else "")
                     + ("; from the ground at the start, the height needed above the "
                        "ground growing at 0.24 x tan(limit) past 30 m from it up to the "
                        "clearance" if args.from_ground else "")
                     + ("; from the top of the take-off climb on its heading (its run "
                        "added)" if args.takeoff_run else ""),
            motion_step="half a DEM cell", results=sorted(
                ({**done, **{r["spec"]: r for r in results}}).values(),
                key=lambda r: r["spec"]))
        args.out.write_text(json.dumps(doc, indent=1) + "\n")
    sys.stdout.flush()
    # nanobind reports the planner objects still alive at exit as leaks; skip that noise.
    os._exit(0)


if __name__ == "__main__":
    main()
