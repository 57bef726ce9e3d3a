#!/usr/bin/env python3
"""The corpus benchmark (issue #10 item 7): plan every corpus mission with mavplan and
measure the answers with instruments that do not share its code.

For every spec in missions/ (or those named):
- `mavplan plan` with seeds 1..3, with the spec's `skeleton_alt` and without it (a copy
  of the spec without that key: the planner is to choose the slice itself);
- for each planned mission, the independent clearance check of the written
  `.waypoints` (check.py: GDAL's own pixels, fillets and loiter circle modelled,
  lateral margin sampled) and its flown length, against OMPL's (ompl_results.json);
- the paper's Methods I/II/III (`mavplan route --init skeleton|random|line`) with the
  spec's skeleton_alt: feasibility and J_cost.
Writes results/<label>-runs.json (every run) and results/<label>-summary.{json,md}.

    python3 benches/corpus/run.py [--label baseline] [--seeds 1 2 3] [--method-seeds 1]
                                  [--bin target/release/mavplan] [--build] [SPEC...]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

import check
import demgrid

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
TOLERANCE_M = 0.5  # the check passes a mission whose worst sample is this close


def spec_copy(spec_path: Path, tmp: Path, skeleton_alt: float | None, tag: str) -> Path:
    """The spec with skeleton_alt replaced (or removed when None), dem made absolute."""
    out = []
    for line in spec_path.read_text().splitlines():
        if re.match(r"\s*skeleton_alt\s*=", line):
            if skeleton_alt is not None:
                out.append(f"skeleton_alt = {skeleton_alt:.1f}")
            continue
        m = re.match(r'\s*dem\s*=\s*"(.*)"', line)
        if m:
            line = f'dem = "{(spec_path.parent / m.group(1)).resolve()}"'
        out.append(line)
    (tmp / tag).mkdir(exist_ok=True)
    p = tmp / tag / spec_path.name
    p.write_text("\n".join(out) + "\n")
    return p


def timed(cmd: list[str]) -> tuple[int, float, str, str]:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    return r.returncode, time.perf_counter() - t0, r.stdout, r.stderr


def error_kind(stderr: str) -> str:
    """The error's wording with the numbers and coordinates taken out, to group refusals."""
    line = next((s for s in stderr.splitlines() if s.startswith("error")), stderr.strip()[:200])
    line = re.sub(r"-?\d+(\.\d+)?", "#", line)
    return line[:160]


def native_cell_m(native: check.NativeDem) -> float:
    gt = native.gt
    if not native.geographic:
        return abs(gt[1])
    lat = gt[3] + gt[5] * native.rows / 2
    r = 6371008.8
    return min(abs(gt[1]) * math.pi / 180 * r * math.cos(math.radians(lat)),
               abs(gt[5]) * math.pi / 180 * r)


def pct(v: list[float], q: float) -> float | None:
    return float(np.percentile(v, q)) if v else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("specs", nargs="*", type=Path)
    ap.add_argument("--label", default="baseline")
    ap.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    ap.add_argument("--method-seeds", nargs="*", type=int, default=[1])
    ap.add_argument("--bin", type=Path, default=REPO / "target/release/mavplan")
    ap.add_argument("--build", action="store_true", help="cargo build --release first")
    ap.add_argument("--no-methods", action="store_true")
    ap.add_argument("--no-auto", action="store_true", help="skip the runs without skeleton_alt")
    ap.add_argument("--auto-only", action="store_true", help="only the runs without skeleton_alt")
    ap.add_argument("--skeleton-frac", type=float, default=0.0,
                    help="raise skeleton_alt this share of the way to the ceiling (diagnostic)")
    ap.add_argument("--ompl", type=Path, default=HERE / "ompl_results.json")
    ap.add_argument("--ompl-climb", type=Path, default=HERE / "ompl_results_climb.json",
                    help="the climb-limited baseline (ompl_baseline.py --climb-limits), "
                         "for the fixed wings' second ratio")
    ap.add_argument("--ompl-airplane", type=Path, default=HERE / "ompl_results_airplane.json",
                    help="the Dubins-airplane baseline (ompl_baseline.py --airplane), for "
                         "the fixed wings' third ratio")
    ap.add_argument("--ompl-airplane-ground", type=Path,
                    default=HERE / "ompl_results_airplane_ground.json",
                    help="the Dubins airplane from the ground (ompl_baseline.py --airplane "
                         "--from-ground), for the fixed wings' fourth ratio")
    ap.add_argument("--ompl-airplane-takeoff", type=Path,
                    default=HERE / "ompl_results_airplane_takeoff.json",
                    help="the airplane from the top of the take-off climb (ompl_baseline.py "
                         "--airplane --from-ground --takeoff-run), for the fixed wings' "
                         "fifth ratio")
    ap.add_argument("--merge", nargs="+", type=Path, metavar="RUNS_JSON",
                    help="plan nothing: summarize these runs files under --label, a later "
                         "file's run replacing an earlier one of the same spec, variant, "
                         "seed and method (a rerun of some missions with a fixed binary)")
    args = ap.parse_args()
    if args.merge:
        merge(args)
        return
    if args.build or not args.bin.exists():
        subprocess.run(["cargo", "build", "--release"], cwd=REPO, check=True)
    specs = args.specs or sorted((HERE / "missions").glob("*.toml"))
    ompl = {}
    if args.ompl.exists():
        ompl = {r["spec"]: r for r in json.loads(args.ompl.read_text())["results"]}
    results_dir = HERE / "results"
    results_dir.mkdir(exist_ok=True)
    version = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO,
                             capture_output=True, text=True).stdout.strip()
    runs = []
    natives: dict[str, check.NativeDem] = {}
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        for spec_path in specs:
            spec = tomllib.loads(spec_path.read_text())
            dem = next(n for n, f in demgrid.DEMS.items() if spec["dem"].endswith(f))
            grid = demgrid.load(dem)
            if dem not in natives:
                natives[dem] = check.NativeDem(grid.path)
                natives[dem].cell_m = native_cell_m(natives[dem])
            native = natives[dem]
            no_skel = spec_copy(spec_path, tmp, None, "auto")
            with_skel = spec_path
            if args.skeleton_frac:
                # A user who retries higher: the guess moved this share of the way to the ceiling.
                alt = spec["skeleton_alt"] + args.skeleton_frac * (spec["ceiling"] - spec["skeleton_alt"])
                with_skel = spec_copy(spec_path, tmp, alt, "raised")
            o = ompl.get(spec_path.name, {})
            variants = [("skeleton_alt", with_skel), ("auto", no_skel)]
            if args.no_auto:
                variants = variants[:1]
            if args.auto_only:
                variants = variants[1:]
            for variant, path in variants:
                for seed in args.seeds:
                    out = tmp / f"{variant}-{seed}"
                    out.mkdir(exist_ok=True)
                    rc, wall, so, se = timed([str(args.bin), "plan", str(path), "--seed",
                                              str(seed), "--out-dir", str(out),
                                              # The plan, not the pictures (docs/render.md).
                                              "--no-pictures"])
                    run = dict(spec=spec_path.name, dem=dem, kind=spec_kind(spec_path),
                               variant=variant, seed=seed, rc=rc, wall_s=round(wall, 3))
                    if rc == 0:
                        wpl = out / f"{spec['name']}.waypoints"
                        try:
                            chk = check.check_mission(
                                wpl, grid, native, clearance=spec["clearance"],
                                ceiling=spec["ceiling"], turn_radius=spec["turn_radius"],
                                lateral_margin=spec.get("lateral_margin", 30.0),
                                fixed_wing=spec.get("vehicle", "fixed-wing") == "fixed-wing",
                                start_z=o.get("start_z_m", float("nan")))
                            run["check"] = chk
                            climb = chk.get("climbout_margin_m")
                            run["passes"] = (chk["margin_m"] is not None
                                             and chk["margin_m"] >= -TOLERANCE_M
                                             and (climb is None or climb >= -TOLERANCE_M)
                                             and chk["over_ceiling_m"] <= TOLERANCE_M)
                        except Exception as e:  # noqa: BLE001 - a broken file is a finding
                            run["check_error"] = str(e)
                            run["passes"] = False
                        if o.get("solved") and "check" in run:
                            run["length_ratio"] = run["check"]["length_m"] / o["length_m"]
                        route = out / f"{spec['name']}.route.json"
                        if route.exists():
                            run["cost"] = json.loads(route.read_text())["cost"]
                        for line in so.splitlines():
                            if "slice" in line.lower():
                                run["slice"] = line.strip()
                    else:
                        run["error"] = error_kind(se)
                        run["stderr"] = se.strip()[-600:]
                    runs.append(run)
                    print(f"{spec_path.name} {variant} seed {seed}: rc {rc} {wall:.2f} s "
                          + (f"margin {run['check']['margin_m']:.1f} m ratio "
                             f"{run.get('length_ratio', float('nan')):.3f}"
                             if "check" in run else run.get("error", run.get("check_error", ""))),
                          flush=True)
            if args.no_methods:
                continue
            for init in ("skeleton", "random", "line"):
                for seed in args.method_seeds:
                    rt = tmp / "m.route.json"
                    rt.unlink(missing_ok=True)
                    # `route` takes the spec itself, through the same conversion as
                    # `plan` (vehicle, margins and the planner's wider corridor).
                    cmd = [str(args.bin), "route", str(spec_path),
                           "--init", init, "--seed", str(seed), "--out", str(rt),
                           # The paper runs every generation; so does its comparison.
                           "--patience", "0"]
                    rc, wall, so, se = timed(cmd)
                    run = dict(spec=spec_path.name, dem=dem, kind=spec_kind(spec_path),
                               variant="method", init=init, seed=seed, rc=rc,
                               wall_s=round(wall, 3))
                    if rt.exists():
                        run["cost"] = json.loads(rt.read_text())["cost"]
                    else:
                        run["error"] = error_kind(se)
                        m = re.search(r"J_res\s*=?\s*([0-9.eE+-]+)", se)
                        if m:
                            run["j_res"] = float(m.group(1))
                    runs.append(run)
    (results_dir / f"{args.label}-runs.json").write_text(json.dumps(
        dict(label=args.label, commit=version, bin=str(args.bin), seeds=args.seeds,
             command="python3 benches/corpus/run.py " + " ".join(sys.argv[1:]),
             load_average=os.getloadavg(), runs=runs), indent=1) + "\n")
    summary = summarize(runs, ompl, [s.name for s in specs], load_solved(args.ompl_climb),
                        load_solved(args.ompl_airplane),
                        load_solved(args.ompl_airplane_ground),
                        load_solved(args.ompl_airplane_takeoff))
    summary.update(label=args.label, commit=version,
                   command="python3 benches/corpus/run.py " + " ".join(sys.argv[1:]))
    write_summary(results_dir, args.label, summary)


def write_summary(results_dir: Path, label: str, summary: dict) -> None:
    (results_dir / f"{label}-summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    (results_dir / f"{label}-summary.md").write_text(markdown(summary))
    print(markdown(summary))


def spec_kind(p: Path) -> str:
    m = re.search(r"kind=(\w+)", p.read_text())
    return m.group(1) if m else "?"


def merge(args) -> None:
    ompl = {r["spec"]: r for r in json.loads(args.ompl.read_text())["results"]}
    by_key: dict = {}
    sources = []
    for f in args.merge:
        doc = json.loads(f.read_text())
        sources.append(dict(file=f.name, commit=doc.get("commit"), bin=doc.get("bin"),
                            command=doc.get("command")))
        for r in doc["runs"]:
            by_key[(r["spec"], r["variant"], r["seed"], r.get("init"))] = r
    runs = list(by_key.values())
    specs = sorted({r["spec"] for r in runs})
    command = "python3 benches/corpus/run.py " + " ".join(sys.argv[1:])
    summary = summarize(runs, ompl, specs, load_solved(args.ompl_climb), load_solved(args.ompl_airplane),
                        load_solved(args.ompl_airplane_ground),
                        load_solved(args.ompl_airplane_takeoff))
    summary.update(label=args.label, commit=", ".join(str(s["commit"]) for s in sources),
                   command=command, merged_from=sources)
    write_summary(HERE / "results", args.label, summary)


def load_solved(path: Path) -> dict:
    """A baseline file's solved missions by spec name, {} when the file is absent."""
    if not path.exists():
        return {}
    return {r["spec"]: r for r in json.loads(path.read_text())["results"] if r.get("solved")}


def summarize(runs: list[dict], ompl: dict, spec_names: list[str],
              ompl_climb: dict | None = None, ompl_airplane: dict | None = None,
              ompl_airplane_ground: dict | None = None,
              ompl_airplane_takeoff: dict | None = None) -> dict:
    ompl_climb = ompl_climb or {}
    ompl_airplane = ompl_airplane or {}
    ompl_airplane_ground = ompl_airplane_ground or {}
    ompl_airplane_takeoff = ompl_airplane_takeoff or {}
    plan_runs = [r for r in runs if r["variant"] in ("skeleton_alt", "auto")]
    solved = {s for s in spec_names if ompl.get(s, {}).get("solved")}
    out: dict = dict(missions=len(spec_names), ompl_solved=len(solved),
                     ompl_first_solution_median_s=pct(
                         [ompl[s]["first_solution_s"] for s in solved
                          if ompl[s].get("first_solution_s") is not None], 50))
    by = {}
    for variant in ("skeleton_alt", "auto"):
        rs = [r for r in plan_runs if r["variant"] == variant]
        if not rs:
            continue
        planned = [r for r in rs if r["rc"] == 0]
        passing = [r for r in planned if r.get("passes")]
        on_solved = [r for r in rs if r["spec"] in solved]
        ok_on_solved = [r for r in on_solved if r["rc"] == 0 and r.get("passes")]
        ratios = [r["length_ratio"] for r in passing if "length_ratio" in r]
        # OMPL knows no climb limit: a fixed wing's climb-out at 12 degrees (a helix
        # when the route is high above the start) is length it cannot have.
        fixed = {"rainier", "everest", "exploradores"}
        ratios_fw = [r["length_ratio"] for r in passing if "length_ratio" in r and r["dem"] in fixed]
        ratios_mr = [r["length_ratio"] for r in passing
                     if "length_ratio" in r and r["dem"] not in fixed]
        # Against the baseline that climbs within the limits too (fixed wings).
        ratios_fw_climb = [r["check"]["length_m"] / ompl_climb[r["spec"]]["length_m"]
                           for r in passing if r["dem"] in fixed and r["spec"] in ompl_climb]
        # Against the Dubins airplane: the turn radius, the take-off heading and the
        # climb limit (fixed wings; RRT*'s answer in its time limit, so an estimate
        # from above of that bound).
        ratios_fw_airplane = [r["check"]["length_m"] / ompl_airplane[r["spec"]]["length_m"]
                              for r in passing
                              if r["dem"] in fixed and r["spec"] in ompl_airplane]
        # The same airplane leaving the ground as the mission does (RRT*'s answer in
        # its time limit: an estimate from above, like the airplane's).
        ratios_fw_ground = [r["check"]["length_m"] / ompl_airplane_ground[r["spec"]]["length_m"]
                            for r in passing
                            if r["dem"] in fixed and r["spec"] in ompl_airplane_ground]
        # And from the top of the take-off climb, as NAV_TAKEOFF leaves the aircraft.
        ratios_fw_takeoff = [r["check"]["length_m"] / ompl_airplane_takeoff[r["spec"]]["length_m"]
                             for r in passing
                             if r["dem"] in fixed and r["spec"] in ompl_airplane_takeoff]
        above = [r for r in passing if r.get("length_ratio", 0.0) > 1.10]
        # Of those, the fixed-wing runs on missions where that flyable airplane is
        # itself above 1.10 of the plain baseline (1.10 would mean flying less than it).
        above_flyable = [r for r in above if r["dem"] in fixed
                         and r["spec"] in ompl_airplane_takeoff and r["spec"] in ompl
                         and ompl_airplane_takeoff[r["spec"]]["length_m"]
                         > 1.10 * ompl[r["spec"]]["length_m"]]
        # Every run against its own vehicle's fair bound: climb-limited for a fixed
        # wing, the plain baseline for a multirotor (which climbs vertically).
        ratios_fair = ratios_mr + ratios_fw_climb
        fair_complete = len(ratios_fair) == len(ratios)
        # Against what each can fly: the airplane from the top of the take-off climb for
        # a fixed wing (its RRT* answer, an estimate from above), the plain baseline for
        # a multirotor.
        ratios_flyable = ratios_mr + ratios_fw_takeoff
        flyable_complete = len(ratios_flyable) == len(ratios)
        margins = [r["check"]["margin_m"] for r in planned if r.get("check", {}).get("margin_m") is not None]
        errors: dict[str, int] = {}
        for r in rs:
            if r["rc"] != 0:
                errors[r["error"]] = errors.get(r["error"], 0) + 1
        per_dem = {}
        for dem in demgrid.DEMS:
            d = [r for r in rs if r["dem"] == dem]
            if d:
                per_dem[dem] = dict(runs=len(d), planned=sum(r["rc"] == 0 for r in d),
                                    passing=sum(bool(r.get("passes")) for r in d))
        per_kind = {}
        for kind in ("around", "over"):
            d = [r for r in rs if r["kind"] == kind]
            if d:
                per_kind[kind] = dict(runs=len(d), planned=sum(r["rc"] == 0 for r in d))
        all_seeds = {}
        for r in rs:
            all_seeds.setdefault(r["spec"], True)
            all_seeds[r["spec"]] &= r["rc"] == 0 and bool(r.get("passes"))
        by[variant] = dict(
            runs=len(rs), planned=len(planned), passing_check=len(passing),
            share_planned=len(planned) / len(rs),
            share_of_ompl_solved_planned_and_passing=(len(ok_on_solved) / len(on_solved)
                                                      if on_solved else None),
            specs_planned_all_seeds=sum(all_seeds.values()),
            length_ratio_median=pct(ratios, 50), length_ratio_p95=pct(ratios, 95),
            length_ratio_n=len(ratios),
            length_ratio_median_multirotor=pct(ratios_mr, 50),
            length_ratio_p95_multirotor=pct(ratios_mr, 95),
            length_ratio_median_fixed_wing=pct(ratios_fw, 50),
            length_ratio_p95_fixed_wing=pct(ratios_fw, 95),
            length_ratio_median_fixed_wing_climb=pct(ratios_fw_climb, 50),
            length_ratio_p95_fixed_wing_climb=pct(ratios_fw_climb, 95),
            length_ratio_fixed_wing_climb_n=len(ratios_fw_climb),
            length_ratio_median_fixed_wing_airplane=pct(ratios_fw_airplane, 50),
            length_ratio_p95_fixed_wing_airplane=pct(ratios_fw_airplane, 95),
            length_ratio_fixed_wing_airplane_n=len(ratios_fw_airplane),
            fixed_wing_shorter_than_airplane=sum(x < 1.0 for x in ratios_fw_airplane),
            length_ratio_median_fixed_wing_airplane_ground=pct(ratios_fw_ground, 50),
            length_ratio_p95_fixed_wing_airplane_ground=pct(ratios_fw_ground, 95),
            length_ratio_fixed_wing_airplane_ground_n=len(ratios_fw_ground),
            length_ratio_median_fixed_wing_airplane_takeoff=pct(ratios_fw_takeoff, 50),
            length_ratio_p95_fixed_wing_airplane_takeoff=pct(ratios_fw_takeoff, 95),
            length_ratio_fixed_wing_airplane_takeoff_n=len(ratios_fw_takeoff),
            runs_above_1_10=len(above),
            runs_above_1_10_airplane_takeoff_above_1_10=len(above_flyable),
            length_ratio_median_flyable=pct(ratios_flyable, 50) if flyable_complete else None,
            length_ratio_p95_flyable=pct(ratios_flyable, 95) if flyable_complete else None,
            runs_above_1_10_flyable=(int(sum(x > 1.10 for x in ratios_flyable))
                                     if flyable_complete else None),
            length_ratio_median_fair=pct(ratios_fair, 50) if fair_complete else None,
            length_ratio_p95_fair=pct(ratios_fair, 95) if fair_complete else None,
            min_margin_m=min(margins) if margins else None,
            margin_median_m=pct(margins, 50),
            failing_check=[dict(spec=r["spec"], seed=r["seed"],
                                margin_m=r.get("check", {}).get("margin_m"),
                                at=r.get("check", {}).get("min_clearance_at"),
                                error=r.get("check_error"))
                           for r in planned if not r.get("passes")],
            wall_median_s=pct([r["wall_s"] for r in rs], 50),
            wall_median_planned_s=pct([r["wall_s"] for r in planned], 50),
            errors=dict(sorted(errors.items(), key=lambda kv: -kv[1])),
            per_dem=per_dem, per_kind=per_kind)
    out["plan"] = by
    meth = [r for r in runs if r["variant"] == "method"]
    if meth:
        m = {}
        for init in ("skeleton", "random", "line"):
            rs = [r for r in meth if r["init"] == init]
            feas = [r for r in rs if r.get("cost", {}).get("feasible")]
            m[init] = dict(runs=len(rs), feasible=len(feas),
                           share_feasible=len(feas) / len(rs) if rs else None,
                           j_cost_median=pct([r["cost"]["j_cost"] for r in feas], 50),
                           wall_median_s=pct([r["wall_s"] for r in rs], 50))
        # Cost on the runs all three made feasible: the fair comparison.
        key = lambda r: (r["spec"], r["seed"])  # noqa: E731
        feas_by = {init: {key(r): r["cost"]["j_cost"] for r in meth
                          if r["init"] == init and r.get("cost", {}).get("feasible")}
                   for init in ("skeleton", "random", "line")}
        common = set.intersection(*(set(v) for v in feas_by.values()))
        for init in feas_by:
            m[init]["j_cost_median_common"] = pct([feas_by[init][k] for k in common], 50)
        m["common_feasible"] = len(common)
        m["I_cheaper_than_II"] = sum(feas_by["skeleton"][k] < feas_by["random"][k] for k in common)
        m["I_cheaper_than_III"] = sum(feas_by["skeleton"][k] < feas_by["line"][k] for k in common)
        out["methods"] = m
    return out


def fmt(v, spec="{:.3f}") -> str:
    return "—" if v is None else spec.format(v)


def markdown(s: dict) -> str:
    lines = [f"# Corpus benchmark: {s.get('label', '')} (commit {s.get('commit', '')})", "",
             f"`{s.get('command', '')}`", "",
             f"{s['missions']} missions; OMPL BIT* solved {s['ompl_solved']} "
             f"(median first solution {fmt(s['ompl_first_solution_median_s'])} s).", "",
             "| | with skeleton_alt | without (auto) |", "| --- | --- | --- |"]
    p = s["plan"]
    a, b = p.get("skeleton_alt", {}), p.get("auto", {})

    def row(name, key, spec="{:.3f}"):
        lines.append(f"| {name} | {fmt(a.get(key), spec)} | {fmt(b.get(key), spec)} |")

    row("runs", "runs", "{}")
    row("planned", "planned", "{}")
    row("share planned", "share_planned", "{:.1%}")
    row("planned and passing the independent check", "passing_check", "{}")
    row("share of OMPL-solved runs planned and passing", "share_of_ompl_solved_planned_and_passing", "{:.1%}")
    row("specs planned and passing with all seeds", "specs_planned_all_seeds", "{}")
    row("length / OMPL, median", "length_ratio_median")
    row("length / OMPL, 95th percentile", "length_ratio_p95")
    row("length / OMPL, median, multirotor (Tujunga, Christmas)", "length_ratio_median_multirotor")
    row("length / OMPL, 95th percentile, multirotor", "length_ratio_p95_multirotor")
    row("length / OMPL, median, fixed wing (climb-out at 12°, which OMPL lacks)",
        "length_ratio_median_fixed_wing")
    row("length / OMPL, 95th percentile, fixed wing", "length_ratio_p95_fixed_wing")
    row("length / climb-limited OMPL, median, fixed wing", "length_ratio_median_fixed_wing_climb")
    row("length / climb-limited OMPL, 95th percentile, fixed wing",
        "length_ratio_p95_fixed_wing_climb")
    row("length / Dubins-airplane OMPL (turn radius, take-off heading, climb limit), "
        "median, fixed wing", "length_ratio_median_fixed_wing_airplane")
    row("length / Dubins-airplane OMPL, 95th percentile, fixed wing",
        "length_ratio_p95_fixed_wing_airplane")
    row("fixed-wing runs shorter than the Dubins-airplane OMPL (its RRT* not converged)",
        "fixed_wing_shorter_than_airplane", "{}")
    row("length / Dubins airplane from the ground (the take-off's climb too), median, "
        "fixed-wing runs of the missions it was run for", "length_ratio_median_fixed_wing_airplane_ground")
    row("length / Dubins airplane from the ground, 95th percentile",
        "length_ratio_p95_fixed_wing_airplane_ground")
    row("fixed-wing runs against the airplane from the ground", "length_ratio_fixed_wing_airplane_ground_n", "{}")
    row("length / airplane from the top of the take-off climb (its run added), median, "
        "fixed-wing runs of the missions it was run for",
        "length_ratio_median_fixed_wing_airplane_takeoff")
    row("length / airplane from the top of the take-off climb, 95th percentile",
        "length_ratio_p95_fixed_wing_airplane_takeoff")
    row("fixed-wing runs against the airplane from the top of the take-off climb",
        "length_ratio_fixed_wing_airplane_takeoff_n", "{}")
    row("runs above 1.10 of OMPL's", "runs_above_1_10", "{}")
    row("of those, on missions where the airplane from the top of the take-off climb is "
        "itself above 1.10 of OMPL's", "runs_above_1_10_airplane_takeoff_above_1_10", "{}")
    row("length / what each vehicle can fly (fixed wings: the airplane from the top of "
        "the take-off climb; multirotors: OMPL), median", "length_ratio_median_flyable")
    row("length / what each vehicle can fly, 95th percentile", "length_ratio_p95_flyable")
    row("runs above 1.10 of what each vehicle can fly", "runs_above_1_10_flyable", "{}")
    row("length / each vehicle's bound (climb-limited for fixed wings), median",
        "length_ratio_median_fair")
    row("length / each vehicle's bound, 95th percentile", "length_ratio_p95_fair")
    row("worst clearance margin (m; < 0 = below the clearance)", "min_margin_m", "{:.1f}")
    row("median clearance margin (m)", "margin_median_m", "{:.1f}")
    row("median wall time, all runs (s)", "wall_median_s", "{:.2f}")
    row("median wall time, planned runs (s)", "wall_median_planned_s", "{:.2f}")
    for v, d in p.items():
        lines += ["", f"## Refusals ({v})", "", "| count | error (numbers as #) |", "| --- | --- |"]
        lines += [f"| {n} | {e.replace('|', '/')} |" for e, n in d["errors"].items()]
        lines += ["", f"Per DEM ({v}): " + ", ".join(
            f"{k} {x['planned']}/{x['runs']} planned, {x['passing']} pass" for k, x in d["per_dem"].items()),
            f"Per kind ({v}): " + ", ".join(
            f"{k} {x['planned']}/{x['runs']}" for k, x in d["per_kind"].items())]
        if d["failing_check"]:
            lines += ["", f"Planned but failing the independent check ({v}):", ""]
            lines += [f"- {f['spec']} seed {f['seed']}: margin {fmt(f['margin_m'], '{:.1f}')} m at "
                      f"{f['at']} {f['error'] or ''}" for f in d["failing_check"]]
    m = s.get("methods")
    if m:
        lines += ["", "## The paper's Methods I/II/III (`mavplan route --init`, with skeleton_alt)", "",
                  "| method | runs | feasible | J_cost median (feasible) | J_cost median (all three feasible) | wall median (s) |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for init, label in (("skeleton", "I (skeleton)"), ("random", "II (random)"), ("line", "III (line)")):
            x = m[init]
            lines.append(f"| {label} | {x['runs']} | {x['feasible']} | {fmt(x['j_cost_median'], '{:.4f}')} "
                         f"| {fmt(x['j_cost_median_common'], '{:.4f}')} | {fmt(x['wall_median_s'], '{:.2f}')} |")
        lines.append(f"\nOn the {m['common_feasible']} runs all three made feasible, Method I is cheaper "
                     f"than II on {m['I_cheaper_than_II']} and than III on {m['I_cheaper_than_III']}.")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
