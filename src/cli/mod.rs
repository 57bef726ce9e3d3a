//! The command line: clap definitions, one file per subcommand. Each turns its flags
//! into library requests once, calls the library ([`crate::pipeline`] for the main
//! job) and prints what comes back; this is the only place that prints errors and
//! chooses exit codes.

use clap::{Parser, Subcommand};

use crate::error::{CliResult, Exit};

#[macro_use]
mod out;

pub mod check;
pub mod clear;
pub mod convert;
pub mod dem;
pub mod download;
pub mod link_args;
pub mod plan;
pub mod render;
pub mod route;
pub mod sim_vehicle;
pub mod skeleton;
pub mod spec;
pub mod upload;

const EXIT_CODES: &str = "\
Exit codes:
  0  success (also when the reader of stdout closes it early, e.g. `| head -1`)
  2  usage error: the command line does not parse, or a required key is missing
  3  bad input: any bad value, coordinate, DEM, spec or mission file (the message
     names the item and field); a point outside the DEM; a setting the vehicle cannot fly
  4  no safe plan: the planner finds no route, or the checker refuses the mission
  5  link or vehicle failure
  6  an output could not be written (file or stdout): disk full, no permission";

#[derive(Debug, Parser)]
#[command(
    name = "mavplan",
    version,
    about = "Plan terrain-following UAV missions from real DEMs and upload them over MAVLink",
    after_help = EXIT_CODES
)]
pub struct Cli {
    /// Log what each stage did and how long it took, on stderr (-v), and the
    /// candidates tried (-vv: each climb-out variant and its problems; -vvv: also
    /// those screened out).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

// Parsed once per run: the size of the plan variant (every spec key) costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The main job: plan a checked mission from a spec (TOML) and/or flags and write
    /// NAME.plan, NAME.waypoints, NAME.geojson, NAME.kml and NAME.route.json.
    #[command(after_help = EXIT_CODES)]
    Plan(Box<plan::PlanCmdArgs>),
    /// Check a mission file against the terrain: every leg, turn and loiter.
    #[command(after_help = EXIT_CODES)]
    Check(check::CheckArgs),
    /// Draw the map (and with --profile the altitude profile) of a mission file,
    /// checked as `check` checks it.
    #[command(after_help = EXIT_CODES)]
    Render(render::RenderArgs),
    /// Plan a terrain-following B-spline route (skeleton candidates + PSO).
    #[command(after_help = EXIT_CODES)]
    Route(Box<route::RouteArgs>),
    /// Write the free area, its Zhang–Suen skeleton and the skeleton graph (for QGIS).
    #[command(after_help = EXIT_CODES)]
    Skeleton(skeleton::SkeletonArgs),
    /// Convert a mission file between .plan, .waypoints, .geojson and .kml.
    #[command(after_help = EXIT_CODES)]
    Convert(convert::ConvertArgs),
    /// Inspect and sample DEM files.
    #[command(subcommand, after_help = EXIT_CODES)]
    Dem(dem::DemCommand),
    /// Upload a mission file over MAVLink, read it back and verify it.
    #[command(after_help = EXIT_CODES)]
    Upload(upload::UploadArgs),
    /// Download the vehicle's mission into a file.
    #[command(after_help = EXIT_CODES)]
    Download(download::DownloadArgs),
    /// Clear the vehicle's mission.
    #[command(after_help = EXIT_CODES)]
    Clear(clear::ClearArgs),
    /// Run a simulated PX4/ArduPilot mission service (tests, demos).
    #[command(after_help = EXIT_CODES)]
    SimVehicle(sim_vehicle::SimVehicleArgs),
}

/// A mission file that could not be written: a disk or permission failure is an
/// output failure (6); a mission the format cannot hold, or a bad extension, is bad
/// input (3).
pub(crate) fn write_failure(e: crate::formats::FormatError) -> crate::error::Failure {
    let exit = match e {
        crate::formats::FormatError::Io { .. } => Exit::Output,
        _ => Exit::BadInput,
    };
    crate::error::Failure::new(exit, e)
}

/// Parse the command line, run it, print any error once, and return the exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // `--help | head -1` must not panic either: print() returns the error.
            let _ = e.print();
            return if e.use_stderr() {
                Exit::Usage.code()
            } else {
                0
            };
        }
    };
    if cli.verbose > 0 {
        let level = match cli.verbose {
            1 => tracing::Level::INFO,
            2 => tracing::Level::DEBUG,
            _ => tracing::Level::TRACE,
        };
        // Logs go to stderr, so they never mix with a report or JSON on stdout.
        tracing_subscriber::fmt()
            .with_max_level(level)
            .with_writer(std::io::stderr)
            .with_ansi(false)
            .with_target(false)
            .init();
    }
    match run(cli) {
        Ok(()) => 0,
        Err(f) if f.is_closed_stdout() => 0,
        Err(f) => {
            errln!("error: {}", message(&f.error));
            f.exit.code()
        }
    }
}

/// The error and its causes, each said once: several library errors put their cause
/// in their own message and also hand it on as the source.
fn message(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
    }
    text
}

pub fn run(cli: Cli) -> CliResult {
    match cli.command {
        Command::Dem(c) => dem::run(c),
        Command::Upload(a) => upload::run(a),
        Command::Download(a) => download::run(a),
        Command::Clear(a) => clear::run(a),
        Command::SimVehicle(a) => sim_vehicle::run(a),
        Command::Convert(a) => convert::run(a),
        Command::Check(a) => check::run(a),
        Command::Render(a) => render::run(a),
        Command::Plan(a) => plan::run(*a),
        Command::Skeleton(a) => skeleton::run(a),
        Command::Route(a) => route::run(*a),
    }
}
