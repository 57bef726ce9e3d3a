//! Pictures an operator looks at before uploading: a map of the route over the
//! hillshaded DEM, the altitude profile along the flown path, and the swarm's
//! convergence. All three are PNGs of fixed size ([`MAP_SIZE`], [`PROFILE_SIZE`],
//! [`CONVERGENCE_SIZE`]), whatever the size of the DEM: the map samples the DEM once
//! per canvas pixel, so a large DEM is downsampled, never drawn at full resolution.
//!
//! ```text
//! Scene (terrain, flown path, optional planner route and its skeleton)
//!   [+ Imagery::open(FILE) -> Scene::drape_imagery: the image on the map's pixels]
//!   --map_png---------> NAME.map.png
//!   --profile_png-----> NAME.profile.png
//!   --convergence_png-> NAME.convergence.png
//! write_pictures: the three files, each written to a temporary file and renamed
//! write_png: one picture, the same way (`mavplan render`)
//! ```
//!
//! Text is drawn with the DejaVu Sans font shipped in `assets/fonts/` (its licence is
//! beside it) and compiled into the binary, so pictures have labels on any machine.

mod convergence;
mod imagery;
mod map;
mod profile;
mod skeleton;

use std::path::{Path, PathBuf};
use std::sync::Once;

pub use convergence::{CONVERGENCE_SIZE, convergence_png};
pub use imagery::{Drape, Imagery};
pub use map::{MAP_SIZE, MapLayout, map_layout, map_png, map_png_with_layout};
pub use profile::{PROFILE_SIZE, ProfileLayout, profile_png, profile_png_with_layout};
pub use skeleton::skeleton_segments;

use crate::mission::build::default_loiter_radius_m;
use crate::mission::flight::{FlightPart, FlightSettings, build_flight};
use crate::mission::flight_path::AltMode;
use crate::mission::mission_check::MissionCheck;
use crate::mission::{Aircraft, Mission};
use crate::pipeline::{MissionRequest, PlannedMission, Terrain};
use crate::plan::RouteLocal;
use crate::terrain::{ElevationGrid, Ground, LocalFrame};

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("the mission has no flown path to draw: {0}")]
    Mission(String),
    /// The `--imagery` file cannot be draped (bad input, not an output failure).
    #[error("imagery {path}: {reason}")]
    Imagery { path: String, reason: String },
    #[error("drawing failed: {0}")]
    Draw(String),
    #[error("PNG encoding failed: {0}")]
    Encode(String),
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

impl<E: std::error::Error + Send + Sync> From<plotters::drawing::DrawingAreaErrorKind<E>>
    for RenderError
{
    fn from(e: plotters::drawing::DrawingAreaErrorKind<E>) -> Self {
        RenderError::Draw(e.to_string())
    }
}

/// The font family every label is drawn in.
pub(crate) const FONT: &str = "sans-serif";

/// Register the shipped font with plotters (once per process).
pub(crate) fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        for style in [
            plotters::style::FontStyle::Normal,
            plotters::style::FontStyle::Bold,
        ] {
            // The font is compiled in and known to parse (a test draws text with it).
            let _ = plotters::style::register_font(FONT, style, bytes);
        }
    });
}

/// A named point drawn on the map (S, D, G).
#[derive(Debug, Clone, PartialEq)]
pub struct Mark {
    pub label: String,
    pub x_m: f64,
    pub y_m: f64,
}

/// A waypoint of the flown path, in local metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlownWaypoint {
    pub x_m: f64,
    pub y_m: f64,
    /// Altitude AMSL (terrain-frame missions are converted with the ground under it).
    pub alt_amsl_m: f64,
    /// Index of the mission item, as the check report names it.
    pub item: usize,
    pub loiter_radius_m: Option<f64>,
}

/// One point of the flown path, with the horizontal distance flown to it (round
/// every helix and loiter circle too).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlownSample {
    pub x_m: f64,
    pub y_m: f64,
    pub dist_m: f64,
    pub alt_amsl_m: f64,
    /// Ground under the sample, metres AMSL (NaN where unknown).
    pub ground_m: f64,
    /// The piece of the flight it is on (take-off, leg, turn, helix, loiter, ...).
    pub part: FlightPart,
}

/// Everything the pictures show.
pub struct Scene<'a> {
    pub name: String,
    /// The planner's grid: the map's hillshade.
    pub grid: &'a ElevationGrid,
    /// The ground the check holds the mission against: the profile's terrain.
    pub ground: &'a dyn Ground,
    pub frame: &'a LocalFrame,
    pub clearance_m: f64,
    pub waypoints: Vec<FlownWaypoint>,
    pub flown: Vec<FlownSample>,
    /// The planner's route (candidates, curve, slice, convergence), when there is one.
    pub route: Option<&'a RouteLocal>,
    pub marks: Vec<Mark>,
    /// The check's lowest clearance and where it is (local metres).
    pub min_clearance: Option<(f64, [f64; 2])>,
    /// The planner's skeleton at the route's slice, as segments in local metres
    /// (empty without a planner route).
    pub skeleton_m: Vec<[[f64; 2]; 2]>,
    /// An image draped over the map's hillshade ([`Scene::drape_imagery`]).
    pub drape: Option<Drape>,
}

impl<'a> Scene<'a> {
    /// The scene of a mission on a terrain: its whole flight as flown (take-off or
    /// climb-out, legs and turn arcs, helices and loiters, approach or return), sampled
    /// about 2000 times (never finer than half a DEM cell), and S and G at the first
    /// and last waypoints.
    pub fn of_mission(
        name: &str,
        terrain: &'a Terrain,
        mission: &Mission,
        aircraft: &Aircraft,
        settings: &FlightSettings,
        clearance_m: f64,
        check: Option<&MissionCheck>,
    ) -> Result<Scene<'a>, RenderError> {
        let ground = terrain.ground();
        let flight = build_flight(mission, aircraft, ground, &terrain.frame, settings)
            .map_err(|e| RenderError::Mission(e.to_string()))?;
        let amsl = |x: f64, y: f64, alt: f64| match flight.mode {
            AltMode::Amsl => alt,
            AltMode::Agl => ground.elevation_m(x, y).map_or(f64::NAN, |g| g + alt),
        };
        let waypoints: Vec<FlownWaypoint> = flight
            .points
            .iter()
            .map(|p| FlownWaypoint {
                x_m: p.x_m,
                y_m: p.y_m,
                alt_amsl_m: amsl(p.x_m, p.y_m, p.alt_m),
                item: p.item,
                // The whole flight's drawn path already holds every circle as flown.
                loiter_radius_m: None,
            })
            .collect();
        // About 2000 samples along the flight: finer than the profile's pixels.
        let step = (flight.length_m() / 2000.0)
            .max(0.5 * ground.cell_m())
            .max(1.0);
        // The flight's own probes (no lateral margin: the track itself), with the
        // piece each is on; in the terrain frame the altitude is over the ground there,
        // and a probe over unknown ground has no altitude to draw.
        let mut flown: Vec<FlownSample> = Vec::new();
        for p in flight.probes(step, 0.0) {
            let ground_m = ground.elevation_m(p.x_m, p.y_m).unwrap_or(f64::NAN);
            let alt_amsl_m = if p.agl { ground_m + p.alt_m } else { p.alt_m };
            if !alt_amsl_m.is_finite() {
                continue;
            }
            let dist_m = flown
                .last()
                .map_or(0.0, |q| q.dist_m + (p.x_m - q.x_m).hypot(p.y_m - q.y_m));
            // A vertical climb is probed twice per height (two crossings), and pieces
            // meet at a shared point: each position once.
            if flown
                .last()
                .is_some_and(|q| q.x_m == p.x_m && q.y_m == p.y_m && q.alt_amsl_m == alt_amsl_m)
            {
                continue;
            }
            flown.push(FlownSample {
                x_m: p.x_m,
                y_m: p.y_m,
                dist_m,
                alt_amsl_m,
                ground_m,
                part: p.part,
            });
        }
        let mut marks = Vec::new();
        if let (Some(a), Some(b)) = (waypoints.first(), waypoints.last()) {
            marks.push(Mark {
                label: "S".into(),
                x_m: a.x_m,
                y_m: a.y_m,
            });
            marks.push(Mark {
                label: "G".into(),
                x_m: b.x_m,
                y_m: b.y_m,
            });
        }
        Ok(Scene {
            name: name.to_string(),
            grid: &terrain.grid,
            ground,
            frame: &terrain.frame,
            clearance_m,
            waypoints,
            flown,
            route: None,
            marks,
            min_clearance: check
                .and_then(|c| Some((c.report.min_clearance_m?, c.report.min_clearance_at_m?))),
            skeleton_m: Vec::new(),
            drape: None,
        })
    }

    /// The scene of a planned mission: the mission as flown, the planner's route and
    /// candidates, the skeleton at its slice, and the request's S, D and G.
    pub fn of_planned(
        name: &str,
        terrain: &'a Terrain,
        planned: &'a PlannedMission,
        request: &MissionRequest,
    ) -> Result<Scene<'a>, RenderError> {
        let mut s = Scene::of_mission(
            name,
            terrain,
            &planned.mission,
            &request.aircraft,
            &FlightSettings {
                turn_radius_m: request.aircraft.turn_radius_m,
                climb_deg: request.aircraft.max_climb_deg,
                descent_deg: request.aircraft.max_descent_deg,
                rtl_alt_above_home_m: request.rtl_alt_above_home_m,
                rtl_loiter_radius_m: default_loiter_radius_m(&request.aircraft),
            },
            request.clearance_m,
            Some(&planned.check),
        )?;
        s.route = Some(&planned.route_local);
        let pts = terrain
            .frame
            .to_local_many(&[request.start, request.direction, request.goal])
            .map_err(|e| RenderError::Mission(e.to_string()))?;
        s.marks = ["S", "D", "G"]
            .iter()
            .zip(pts)
            .map(|(l, (x, y))| Mark {
                label: l.to_string(),
                x_m: x,
                y_m: y,
            })
            .collect();
        // The skeleton as the planner made it for this request, over the map's view
        // (the layout does not depend on the skeleton).
        let plan_req = crate::pipeline::planner_request(terrain, request)
            .map_err(|e| RenderError::Mission(e.to_string()))?;
        let l = map_layout(&s);
        s.skeleton_m = skeleton_segments(
            &terrain.grid,
            &plan_req,
            planned.route_local.skeleton_alt_amsl_m,
            (l.x_min_m, l.y_min_m(), l.x_max_m(), l.y_max_m),
        );
        Ok(s)
    }

    /// Drape `imagery` over the map's hillshade: read it once for this scene's map
    /// layout. Returns the share of the map the image covers (0: it misses the map,
    /// which is then drawn as without it).
    pub fn drape_imagery(&mut self, imagery: &Imagery) -> Result<f64, RenderError> {
        let drape = imagery.drape(self.frame, &map_layout(self))?;
        let coverage = drape.coverage();
        // An image that misses the map is not drawn, nor named in the title.
        if coverage > 0.0 {
            self.drape = Some(drape);
        }
        Ok(coverage)
    }
}

/// Encode an RGB buffer as PNG (fast compression: the pictures are written on every
/// `plan`, and a few hundred kilobytes more do not matter).
pub(crate) fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, RenderError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        let mut wr = enc
            .write_header()
            .map_err(|e| RenderError::Encode(e.to_string()))?;
        wr.write_image_data(rgb)
            .map_err(|e| RenderError::Encode(e.to_string()))?;
    }
    Ok(out)
}

/// Where the pictures went.
#[derive(Debug, Clone, PartialEq)]
pub struct Pictures {
    pub map: PathBuf,
    pub profile: PathBuf,
    pub convergence: Option<PathBuf>,
}

/// Render NAME.map.png, NAME.profile.png and (with a planner route) NAME.convergence.png
/// into `out_dir`. All three are rendered before any is written; each is written to a
/// temporary file and renamed, so no partial picture is ever left.
pub fn write_pictures(scene: &Scene, out_dir: &Path) -> Result<Pictures, RenderError> {
    // One after the other: the frame (GDAL) cannot be shared between threads, and
    // the map's hillshade already runs on every core.
    let map = map_png(scene)?;
    let profile = profile_png(scene)?;
    let conv = scene.route.map(convergence_png).transpose()?;
    let target = |ext: &str| out_dir.join(format!("{}.{ext}", scene.name));
    let write = |path: PathBuf, bytes: &[u8]| write_png(&path, bytes).map(|()| path);
    Ok(Pictures {
        map: write(target("map.png"), &map)?,
        profile: write(target("profile.png"), &profile)?,
        convergence: conv
            .map(|c| write(target("convergence.png"), &c))
            .transpose()?,
    })
}

/// Write one picture's bytes to `path` through a temporary file renamed into place, so
/// no partial picture is ever left.
pub fn write_png(path: &Path, bytes: &[u8]) -> Result<(), RenderError> {
    crate::io_util::write_atomic(path, bytes).map_err(|source| RenderError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// A colour ramp through `stops` (position 0..1, RGB), `t` clamped to 0..1.
pub(crate) fn ramp(stops: &[(f64, [u8; 3])], t: f64) -> [u8; 3] {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    for w in stops.windows(2) {
        let ((t0, c0), (t1, c1)) = (w[0], w[1]);
        if t <= t1 {
            let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
            let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
            return [mix(c0[0], c1[0]), mix(c0[1], c1[1]), mix(c0[2], c1[2])];
        }
    }
    stops.last().map_or([0, 0, 0], |s| s.1)
}

/// The route's altitude colours, low to high (a viridis-like ramp: dark blue-violet to
/// yellow, readable over the greens and browns of the terrain).
pub const ALT_RAMP: [(f64, [u8; 3]); 5] = [
    (0.0, [68, 1, 84]),
    (0.25, [59, 82, 139]),
    (0.5, [33, 145, 140]),
    (0.75, [94, 201, 98]),
    (1.0, [253, 231, 37]),
];

#[cfg(test)]
pub(crate) mod tests;
