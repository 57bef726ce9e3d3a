//! NAME.profile.png: altitude against distance flown, over the terrain under the path,
//! with the clearance band above the terrain and the closest approach annotated. The
//! distance is the horizontal distance flown, round every helix and loiter circle, so a
//! loiter-to-altitude helix shows as the climb (or descent) it is, spread over the
//! length of its turns; the take-off, helices, loiters and the way down or home are
//! shaded and named.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{FONT, FlownSample, RenderError, Scene, encode_png, fonts};
use crate::mission::flight::FlightPart;

/// Width and height of the profile in pixels.
pub const PROFILE_SIZE: (u32, u32) = (1200, 450);

const TERRAIN_FILL: RGBColor = RGBColor(150, 122, 90);
const BAND_FILL: RGBColor = RGBColor(235, 120, 100);
const ROUTE: RGBColor = RGBColor(20, 70, 200);

/// How the profile's pixels relate to distance flown and altitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileLayout {
    /// Pixel column of distance 0 and pixel row of altitude 0 m AMSL (continuous).
    pub x0_px: f64,
    pub y0_px: f64,
    pub px_per_m: f64,
    /// Pixels per metre of altitude (rows run down: higher is a smaller row).
    pub px_per_alt_m: f64,
}

impl ProfileLayout {
    /// Continuous pixel position of (distance flown, altitude AMSL).
    pub fn to_px(&self, dist_m: f64, alt_m: f64) -> (f64, f64) {
        (
            self.x0_px + dist_m * self.px_per_m,
            self.y0_px - alt_m * self.px_per_alt_m,
        )
    }
}

/// Render the profile as PNG bytes of [`PROFILE_SIZE`].
pub fn profile_png(scene: &Scene) -> Result<Vec<u8>, RenderError> {
    profile_png_with_layout(scene).map(|(png, _)| png)
}

/// The profile and how its pixels relate to distance and altitude.
pub fn profile_png_with_layout(scene: &Scene) -> Result<(Vec<u8>, ProfileLayout), RenderError> {
    fonts();
    let (w, h) = PROFILE_SIZE;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let layout = {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let l = draw(&root, scene)?;
        root.present()?;
        l
    };
    Ok((encode_png(&buf, PROFILE_SIZE)?, layout))
}

/// A phase of the flight the profile names: not the legs and turns of the route.
fn phase_of(part: FlightPart) -> Option<(&'static str, RGBColor)> {
    match part {
        FlightPart::Takeoff(_) => Some(("take-off", RGBColor(214, 238, 214))),
        FlightPart::Helix(_) => Some(("helix", RGBColor(230, 218, 246))),
        FlightPart::Loiter(_) => Some(("loiter", RGBColor(246, 238, 200))),
        FlightPart::Descent(_) => Some(("descent", RGBColor(218, 230, 242))),
        FlightPart::Return(_) => Some(("return", RGBColor(218, 230, 242))),
        FlightPart::Leg(_) | FlightPart::Turn(_) => None,
    }
}

/// Runs of samples on one piece of the flight that [`phase_of`] names: (from, to)
/// distance flown, the piece.
fn phases(f: &[FlownSample]) -> Vec<(f64, f64, FlightPart)> {
    let mut out: Vec<(f64, f64, FlightPart)> = Vec::new();
    let mut i = 0;
    while i < f.len() {
        let part = f[i].part;
        let j = f[i..]
            .iter()
            .position(|s| s.part != part)
            .map_or(f.len(), |n| i + n);
        // Each stretch between two samples is on the piece of the later one: a run
        // begins at the sample before it (where the pieces meet).
        if phase_of(part).is_some() {
            out.push((f[i.saturating_sub(1)].dist_m, f[j - 1].dist_m, part));
        }
        i = j;
    }
    out
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    scene: &Scene,
) -> Result<ProfileLayout, RenderError>
where
    DB::ErrorType: 'static,
{
    let f = &scene.flown;
    let km = |d: f64| d / 1000.0;
    let total_km = f.last().map_or(1.0, |s| km(s.dist_m)).max(1e-3);
    let finite = f
        .iter()
        .flat_map(|s| [s.ground_m, s.alt_amsl_m, s.ground_m + scene.clearance_m])
        .filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = if lo.is_finite() {
        (lo, hi)
    } else {
        (0.0, 100.0)
    };
    let pad = 0.08 * (hi - lo).max(50.0);
    let (y_lo, y_hi) = ((lo - pad).max(lo - 2.0 * pad), hi + 1.5 * pad);
    let title = match scene.min_clearance {
        Some((c, _)) => format!(
            "{}: altitude profile as flown (clearance {:.0} m required, {c:.1} m lowest)",
            scene.name, scene.clearance_m
        ),
        None => format!("{}: altitude profile as flown", scene.name),
    };
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 16.0))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..total_km, y_lo..y_hi)?;
    chart
        .configure_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .x_desc("distance flown (km)")
        .y_desc("metres AMSL")
        .label_style((FONT, 12.0))
        .axis_desc_style((FONT, 13.0))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .draw()?;
    // Two corners of the plot give its linear mapping (plotters rounds to pixels).
    let layout = {
        let a = chart.backend_coord(&(0.0, y_lo));
        let b = chart.backend_coord(&(total_km, y_hi));
        let px_per_alt_m = (a.1 - b.1) as f64 / (y_hi - y_lo);
        ProfileLayout {
            x0_px: a.0 as f64,
            y0_px: a.1 as f64 + y_lo * px_per_alt_m,
            px_per_m: (b.0 - a.0) as f64 / (total_km * 1000.0),
            px_per_alt_m,
        }
    };
    // The named phases, shaded behind everything, their names under the waypoint
    // numbers (where a phase is wide enough to hold one).
    let runs = phases(f);
    for &(d0, d1, part) in &runs {
        let (name, fill) = phase_of(part).expect("named phases only");
        chart.draw_series(std::iter::once(Rectangle::new(
            [(km(d0), y_lo), (km(d1), y_hi)],
            fill.filled(),
        )))?;
        let item = match part {
            // A loiter is numbered by its flown point; the report names its item.
            FlightPart::Loiter(p) => scene.waypoints.get(p).map(|w| w.item),
            FlightPart::Takeoff(k)
            | FlightPart::Helix(k)
            | FlightPart::Descent(k)
            | FlightPart::Return(k) => Some(k),
            FlightPart::Leg(_) | FlightPart::Turn(_) => None,
        };
        let label = match item {
            Some(k) if name != "take-off" => format!("{name} {k}"),
            _ => name.to_string(),
        };
        let width_px = (d1 - d0) * layout.px_per_m;
        if width_px >= 7.0 * label.len() as f64 {
            chart.draw_series(std::iter::once(Text::new(
                label,
                (km(0.5 * (d0 + d1)), y_hi - 18.0 / layout.px_per_alt_m),
                (FONT, 12.0)
                    .into_font()
                    .color(&RGBColor(70, 70, 70))
                    .pos(Pos::new(HPos::Center, VPos::Top)),
            )))?;
        }
    }
    // Runs of known ground, drawn separately so unknown ground leaves a gap.
    let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for s in f {
        if s.ground_m.is_finite() {
            runs.last_mut()
                .expect("never empty")
                .push((km(s.dist_m), s.ground_m));
        } else if !runs.last().expect("never empty").is_empty() {
            runs.push(Vec::new());
        }
    }
    for run in runs.iter().filter(|r| r.len() > 1) {
        // The clearance band: from the ground to the clearance above it.
        let mut band: Vec<(f64, f64)> = run
            .iter()
            .map(|&(d, g)| (d, g + scene.clearance_m))
            .collect();
        band.extend(run.iter().rev().copied());
        chart.draw_series(std::iter::once(Polygon::new(band, BAND_FILL.mix(0.35))))?;
        chart.draw_series(AreaSeries::new(run.iter().copied(), y_lo, TERRAIN_FILL))?;
    }
    chart
        .draw_series(std::iter::once(PathElement::new(
            Vec::<(f64, f64)>::new(),
            BAND_FILL.mix(0.35).stroke_width(8),
        )))?
        .label(format!("clearance band ({:.0} m)", scene.clearance_m))
        .legend(|(x, y)| {
            Rectangle::new([(x, y - 5), (x + 16, y + 5)], BAND_FILL.mix(0.35).filled())
        });
    chart
        .draw_series(std::iter::once(PathElement::new(
            Vec::<(f64, f64)>::new(),
            TERRAIN_FILL.stroke_width(8),
        )))?
        .label("terrain under the path")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], TERRAIN_FILL.filled()));
    chart
        .draw_series(LineSeries::new(
            f.iter()
                .filter(|s| s.alt_amsl_m.is_finite())
                .map(|s| (km(s.dist_m), s.alt_amsl_m)),
            ROUTE.stroke_width(2),
        ))?
        .label("altitude as flown (legs, turns, helices, loiters)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], ROUTE.stroke_width(2)));
    // Waypoints: where the flown path comes closest to each, in order, counting the
    // altitude too: a helix passes over its entry and exit points on every turn, at a
    // new altitude each time, and each mark belongs on the turn that reaches it.
    let mut from = 0;
    for wp in &scene.waypoints {
        let dist_to = |s: &FlownSample| {
            let dz = s.alt_amsl_m - wp.alt_amsl_m;
            let dz = if dz.is_finite() { dz } else { 0.0 };
            (s.x_m - wp.x_m).hypot(s.y_m - wp.y_m).hypot(dz)
        };
        let Some((i, _)) = f
            .iter()
            .enumerate()
            .skip(from)
            .map(|(i, s)| (i, dist_to(s)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
        else {
            continue;
        };
        from = i;
        let d = km(f[i].dist_m);
        chart.draw_series(std::iter::once(PathElement::new(
            [(d, y_lo), (d, y_hi)],
            RGBColor(120, 120, 120).mix(0.6).stroke_width(1),
        )))?;
        if wp.alt_amsl_m.is_finite() {
            chart.draw_series(std::iter::once(Circle::new(
                (d, f[i].alt_amsl_m),
                4,
                ROUTE.filled(),
            )))?;
        }
        chart.draw_series(std::iter::once(Text::new(
            wp.item.to_string(),
            (d, y_hi),
            (FONT, 12.0)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Top)),
        )))?;
    }
    // The check's closest approach, placed at the nearest sample of the flown path.
    if let Some((c, at)) = scene.min_clearance
        && let Some(s) = f
            .iter()
            .min_by(|a, b| {
                (a.x_m - at[0])
                    .hypot(a.y_m - at[1])
                    .total_cmp(&(b.x_m - at[0]).hypot(b.y_m - at[1]))
            })
            .filter(|s| s.alt_amsl_m.is_finite())
    {
        let p = (km(s.dist_m), s.alt_amsl_m);
        let red = RGBColor(200, 0, 0);
        chart.draw_series(std::iter::once(Circle::new(p, 7, red.stroke_width(2))))?;
        let right = p.0 < 0.7 * total_km;
        chart.draw_series(std::iter::once(Text::new(
            format!("min clearance {c:.1} m"),
            p,
            (FONT, 13.0, FontStyle::Bold)
                .into_font()
                .color(&red)
                .pos(Pos::new(
                    if right { HPos::Left } else { HPos::Right },
                    VPos::Bottom,
                )),
        )))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 12.0))
        .draw()?;
    Ok(layout)
}
