//! `mavplan plan`: the main job. Spec and flags become a request
//! ([`super::spec::job`]), the library plans and checks it
//! ([`crate::pipeline::plan_mission`]), and this prints the result. NAME.plan,
//! NAME.waypoints, NAME.geojson, NAME.kml, NAME.route.json, NAME.fence.waypoints and
//! NAME.rally.waypoints (and the pictures NAME.map.png,
//! NAME.profile.png, NAME.convergence.png) are written only when the
//! mission passes the terrain check (or with --force, loudly).

use std::path::{Path, PathBuf};

use clap::Args;

use super::spec::{PlanOptions, job};
use crate::error::{CliResult, Exit, Failure, OrExit};
use crate::mission::Firmware;
use crate::pipeline::{
    MissionError, MissionRequest, PlannedMission, Terrain, plan_mission, refusal_advice,
    write_mission_files,
};
use crate::render::{Imagery, Scene, write_pictures};

#[derive(Debug, Args)]
pub struct PlanCmdArgs {
    /// Mission spec (TOML); every key is optional when given as a flag.
    pub spec: Option<PathBuf>,
    #[command(flatten)]
    pub opts: PlanOptions,
    /// Write the files even when the mission fails the terrain check (DANGEROUS).
    #[arg(long)]
    pub force: bool,
    /// Do not draw NAME.map.png, NAME.profile.png and NAME.convergence.png.
    #[arg(long)]
    pub no_pictures: bool,
    /// A georeferenced RGB image (any GDAL raster of 3 8-bit bands, any CRS) to drape
    /// over the hillshade on NAME.map.png.
    #[arg(long, value_name = "FILE", conflicts_with = "no_pictures")]
    pub imagery: Option<PathBuf>,
    /// No progress spinner or bar (they are drawn on stderr only when it is a terminal).
    #[arg(short, long)]
    pub quiet: bool,
}

/// A library failure as the CLI reports it: exit 3 for bad input, 4 for no safe plan.
pub fn failure(e: MissionError) -> Failure {
    Failure::new(Exit::from(e.kind()), e)
}

/// A spinner on stderr while a long step runs (`message`), drawn only when stderr is
/// a terminal and not `quiet`; it ticks by itself and goes when dropped.
pub fn spinner(message: String, quiet: bool) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let spin = indicatif::ProgressBar::new_spinner();
    spin.set_message(message);
    spin.enable_steady_tick(std::time::Duration::from_millis(120));
    // Cleared, not left behind, whichever way the step ends.
    spin.with_finish(indicatif::ProgressFinish::AndClear)
}

/// Open a DEM with a spinner on a terminal (a DEM near the size limit takes tens of
/// seconds to read and warp; the shipped ones one or two).
pub fn open_terrain(path: &std::path::Path, quiet: bool) -> Result<Terrain, crate::error::Failure> {
    let _spin = spinner(format!("loading {}", path.display()), quiet);
    Terrain::open(path).or_exit(Exit::BadInput)
}

/// The swarm's progress bar, drawn on a terminal only (indicatif hides it otherwise).
pub fn pso_bar() -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("PSO {bar:30} {pos}/{len} generations")
            .expect("static template"),
    );
    bar
}

pub fn run(a: PlanCmdArgs) -> CliResult {
    let job = job(a.spec.as_deref(), a.opts)?;
    let name = &job.name;
    // A bad image is found before the planning, not after it.
    let imagery = a
        .imagery
        .as_deref()
        .map(Imagery::open)
        .transpose()
        .or_exit(Exit::BadInput)?;
    let terrain = open_terrain(&job.dem, a.quiet)?;
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        pso_bar()
    };
    let result = plan_mission(&terrain, &job.request, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    let planned = match result {
        Ok(p) => p,
        Err(MissionError::Unsafe(p)) if a.force => *p,
        Err(MissionError::Unsafe(p)) => {
            super::check::print_report(name, &p.check)?;
            // The take-off heading is the operator's to change: say which clear, or from
            // which the route flies.
            if let Ok(Some(advice)) = refusal_advice(&terrain, &job.request, &p) {
                errln!("hint: {advice}");
            }
            return Err(Failure::msg(
                Exit::NoSafePlan,
                format!(
                    "{}, so no file was written (raise the ceiling, lower the clearance, or use \
                     --force to write it anyway)",
                    MissionError::Unsafe(p)
                ),
            ));
        }
        Err(e) => return Err(failure(e)),
    };
    write_mission_files(&planned, &job.out_dir, name)
        .map_err(|e| Failure::new(Exit::from(e.kind()), e))?;
    // The pictures come after the mission files (each written whole, by rename): a
    // picture that cannot be drawn never costs the operator the mission itself.
    if !a.no_pictures {
        let mut scene = Scene::of_planned(name, &terrain, &planned, &job.request)
            .map_err(|e| Failure::msg(Exit::Output, format!("pictures: {e}")))?;
        if let Some(img) = &imagery {
            let cover = scene
                .drape_imagery(img)
                .map_err(|e| Failure::msg(Exit::Output, format!("pictures: {e}")))?;
            if cover == 0.0 {
                errln!("note: the imagery does not reach the map; it is drawn without it");
            }
        }
        write_pictures(&scene, &job.out_dir)
            .map_err(|e| Failure::msg(Exit::Output, format!("pictures: {e}")))?;
    }
    summary(name, &job.out_dir, &planned, &job.request)?;
    if !planned.check.ok() {
        errln!(
            "WARNING: {name} FAILS the terrain check and was written only because of --force. \
             Do not fly it: {}",
            planned
                .check
                .problems
                .first()
                .map_or("", |p| p.message.as_str())
        );
    }
    Ok(())
}

/// The fence and rally points, and the parameters the fence's altitude limit needs:
/// neither firmware takes it as a fence item.
fn fence_summary(m: &crate::mission::Mission, req: &MissionRequest) -> CliResult {
    let f = &m.fence;
    let incl = f
        .polygons
        .iter()
        .filter(|p| p.inclusion)
        .map(|p| p.vertices.len());
    let excl = f.polygons.iter().filter(|p| !p.inclusion).count();
    outln!(
        "  fence            inclusion polygon of {} vertices, {:.0} m outside the {:.0} m \
         corridor; {excl} no-fly polygon(s); {} fence items (both autopilots store {})",
        incl.max().unwrap_or(0),
        req.fence_margin_m,
        req.lateral_margin_m,
        f.to_items().len(),
        crate::mission::fence_plan::MAX_FENCE_ITEMS
    )?;
    if let (Some(ceiling), Some(h)) = (f.max_alt_amsl_m, m.home) {
        let above = ceiling - h.alt_amsl_m;
        outln!(
            "  fence altitude   the ceiling, {ceiling:.0} m AMSL = {above:.0} m above home: set \
             {} {above:.0}",
            match m.firmware {
                Firmware::Px4 => "GF_MAX_VER_DIST",
                Firmware::ArduPilot => "FENCE_ALT_MAX (and FENCE_TYPE to include altitude)",
            }
        )?;
    }
    outln!(
        "  rally points     {} along the route{} (every {:.1} km, or wider to stay within \
         PX4's {}), altitudes above home",
        m.rally.len(),
        if req.end == crate::mission::build::EndAction::Rtl {
            " (none where the closing RTL would pick one over home)"
        } else {
            " and at the goal"
        },
        req.rally_spacing_m / 1000.0,
        crate::mission::fence_plan::MAX_RALLY_POINTS
    )?;
    Ok(())
}

fn summary(name: &str, out_dir: &Path, p: &PlannedMission, req: &MissionRequest) -> CliResult {
    let (m, r, a, cost) = (&p.mission, &p.check, &req.aircraft, &p.route_local.cost);
    let nav = m.items.iter().filter(|i| i.is_positional()).count();
    outln!(
        "{name}: {} mission for {} written to {}/",
        if r.ok() { "checked" } else { "UNSAFE" },
        match m.firmware {
            Firmware::Px4 => "PX4",
            Firmware::ArduPilot => "ArduPilot",
        },
        out_dir.display()
    )?;
    outln!(
        "  route length     {:.2} km flown ({:.2} km curve)",
        r.flown_length_m / 1000.0,
        cost.length_m / 1000.0
    )?;
    outln!(
        "  flight time      {:.1} min at {:.1} m/s",
        r.flown_length_m / a.cruise_speed_m_s / 60.0,
        a.cruise_speed_m_s
    )?;
    outln!("  items            {} ({nav} positional)", m.items.len())?;
    if let (Some(c), Some(at)) = (r.min_clearance_m, r.min_clearance_at) {
        outln!(
            "  min clearance    {c:.1} m (required {:.0} m) at {at}",
            r.clearance_m
        )?;
    }
    if let Some(h) = r.max_alt_amsl_m {
        outln!("  highest altitude {h:.1} m AMSL")?;
    }
    outln!(
        "  cost             J1 {:.4}  J2 {:.4}  J3 {:.4}  J_res {:.4}  J4 {:.4}  J5 {:.4}  J_cost {:.4}",
        cost.j1,
        cost.j2,
        cost.j3,
        cost.j_res,
        cost.j4,
        cost.j5,
        cost.j_cost
    )?;
    outln!(
        "  skeleton slice   {:.0} m AMSL",
        p.route_local.skeleton_alt_amsl_m
    )?;
    fence_summary(m, req)?;
    for n in p.route_local.notes.iter().chain(&r.notes) {
        outln!("  note: {n}")?;
    }
    Ok(())
}
