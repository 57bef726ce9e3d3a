//! `mavplan render`: the map (and, with `--profile`, the altitude profile) of any
//! mission file. The mission is read and checked exactly as `mavplan check` does it
//! ([`super::check::load_and_check`], the same flags), so the lowest-clearance ring is
//! the check's; the pictures are the library's ([`crate::render`]).

use std::path::{Path, PathBuf};

use clap::Args;

use super::check::{CheckInput, Checked, load_and_check};
use crate::error::{CliResult, Exit, Failure};
use crate::render::{Imagery, RenderError, Scene, map_png, profile_png, write_png};

#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub check: CheckInput,
    /// Where to write the map (PNG, 1000 x 800 px); the directory must exist.
    #[arg(long, value_name = "FILE.png")]
    pub out: PathBuf,
    /// Also write the altitude profile as flown (PNG, 1200 x 450 px).
    #[arg(long, value_name = "FILE.png")]
    pub profile: Option<PathBuf>,
    /// A georeferenced RGB image (any GDAL raster of 3 8-bit bands, any CRS) to drape
    /// over the hillshade.
    #[arg(long, value_name = "FILE")]
    pub imagery: Option<PathBuf>,
    /// No spinner while the DEM loads (it is drawn on stderr only when it is a terminal).
    #[arg(short, long)]
    pub quiet: bool,
}

/// A picture that could not be made: the input's fault (3) or the output's (6).
fn failure(e: RenderError) -> Failure {
    let exit = match e {
        RenderError::Mission(_) | RenderError::Imagery { .. } => Exit::BadInput,
        RenderError::Io { .. } | RenderError::Draw(_) | RenderError::Encode(_) => Exit::Output,
    };
    Failure::new(exit, e)
}

/// An output must be named `.png`: anything else would hold a PNG under a name that
/// says otherwise.
fn png_path(flag: &str, p: &Path) -> CliResult {
    let is_png = p
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if is_png {
        Ok(())
    } else {
        Err(Failure::msg(
            Exit::BadInput,
            format!(
                "{flag} {}: the picture is a PNG; name it FILE.png",
                p.display()
            ),
        ))
    }
}

pub fn run(a: RenderArgs) -> CliResult {
    png_path("--out", &a.out)?;
    if let Some(p) = &a.profile {
        png_path("--profile", p)?;
        if *p == a.out {
            return Err(Failure::msg(
                Exit::BadInput,
                format!("--profile and --out are both {}", p.display()),
            ));
        }
    }
    let mission_path = &a.check.mission;
    if mission_path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        return Err(Failure::msg(
            Exit::BadInput,
            format!(
                "{}: a .route.json is the planner's curve, not a mission (its waypoints, \
                 take-off and end are made by `mavplan plan`); render the NAME.plan or \
                 NAME.waypoints written beside it",
                mission_path.display()
            ),
        ));
    }
    // A bad image is found before the DEM is loaded.
    let imagery = a
        .imagery
        .as_deref()
        .map(Imagery::open)
        .transpose()
        .map_err(failure)?;
    let Checked {
        mission,
        terrain,
        aircraft,
        settings,
        report,
    } = load_and_check(&a.check, false, a.quiet)?;
    let name = mission_path
        .file_stem()
        .map_or("mission".into(), |s| s.to_string_lossy().into_owned());
    let mut scene = Scene::of_mission(
        &name,
        &terrain,
        &mission,
        &aircraft,
        &settings,
        a.check.clearance,
        Some(&report),
    )
    .map_err(failure)?;
    if let Some(img) = &imagery
        && scene.drape_imagery(img).map_err(failure)? == 0.0
    {
        errln!("note: the imagery does not reach the map; it is drawn without it");
    }
    // Both pictures are drawn before either is written.
    let map = map_png(&scene).map_err(failure)?;
    let profile = a
        .profile
        .as_ref()
        .map(|p| profile_png(&scene).map(|png| (p, png)))
        .transpose()
        .map_err(failure)?;
    write_png(&a.out, &map).map_err(failure)?;
    outln!("{}", a.out.display())?;
    if let Some((path, png)) = profile {
        write_png(path, &png).map_err(failure)?;
        outln!("{}", path.display())?;
    }
    // The check's verdict in one line: the picture is drawn either way (a failing
    // mission is when it matters most), so the exit code does not carry it.
    let lowest = match (report.min_clearance_m, report.min_clearance_at) {
        (Some(c), Some(at)) => format!(", lowest clearance {c:.1} m at {at}"),
        _ => String::new(),
    };
    outln!(
        "{name}: {} the terrain check (clearance {:.0} m{lowest}){}",
        if report.ok() { "passes" } else { "FAILS" },
        report.clearance_m,
        report
            .problems
            .first()
            .map_or(String::new(), |p| format!(": {}", p.message))
    )?;
    Ok(())
}
