//! NAME.map.png: the route over the hillshaded DEM, north up, in the planner's local
//! metric frame (one scale for both axes), with lat/lon ticks on the frame.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use rayon::prelude::*;

use super::{ALT_RAMP, FONT, RenderError, Scene, encode_png, fonts, ramp};
use crate::coords::Wgs84;
use crate::plan::bspline::BSpline;

/// Width and height of the map in pixels.
pub const MAP_SIZE: (u32, u32) = (1000, 800);

// The frame of the plot inside the picture: room for the title above and the
// lat/lon tick labels left and below.
const LEFT_PX: i32 = 84;
const RIGHT_PX: i32 = 16;
const TOP_PX: i32 = 40;
const BOTTOM_PX: i32 = 40;

/// Hypsometric tints, low to high ground within the view (greens, browns, snow).
const TERRAIN_RAMP: [(f64, [u8; 3]); 4] = [
    (0.0, [118, 160, 98]),
    (0.4, [206, 196, 140]),
    (0.75, [160, 128, 96]),
    (1.0, [250, 250, 250]),
];
/// Where the DEM has no height (off the DEM, nodata): a neutral grey.
const NO_GROUND: [u8; 3] = [205, 205, 205];
/// The free area at the skeleton altitude is tinted towards this blue.
const FREE_TINT: [u8; 3] = [60, 130, 230];
const FREE_TINT_ALPHA: f32 = 0.35;
/// The skeleton at the slice: darker than the free tint it lies in.
const SKELETON: RGBColor = RGBColor(20, 40, 140);

/// How the map's pixels relate to local metres: pixel column `c` (a plot pixel)
/// spans `x_min_m + (c - plot_x_px) * m_per_px` eastwards by `m_per_px`, and row `r`
/// spans from `y_max_m - (r - plot_y_px) * m_per_px` southwards.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapLayout {
    pub plot_x_px: i32,
    pub plot_y_px: i32,
    pub plot_w_px: i32,
    pub plot_h_px: i32,
    pub x_min_m: f64,
    pub y_max_m: f64,
    pub m_per_px: f64,
}

impl MapLayout {
    /// Continuous pixel position of a local position.
    pub fn to_px(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        (
            self.plot_x_px as f64 + (x_m - self.x_min_m) / self.m_per_px,
            self.plot_y_px as f64 + (self.y_max_m - y_m) / self.m_per_px,
        )
    }

    /// Local position of the centre of pixel (col, row).
    pub fn to_m(&self, col: i32, row: i32) -> (f64, f64) {
        (
            self.x_min_m + ((col - self.plot_x_px) as f64 + 0.5) * self.m_per_px,
            self.y_max_m - ((row - self.plot_y_px) as f64 + 0.5) * self.m_per_px,
        )
    }

    /// East edge of the plot, local metres.
    pub fn x_max_m(&self) -> f64 {
        self.x_min_m + self.plot_w_px as f64 * self.m_per_px
    }

    /// South edge of the plot, local metres.
    pub fn y_min_m(&self) -> f64 {
        self.y_max_m - self.plot_h_px as f64 * self.m_per_px
    }

    /// Whether a pixel position is inside the plot, `inset` pixels from its edge.
    fn inside(&self, (px, py): (f64, f64), inset: f64) -> bool {
        px >= self.plot_x_px as f64 + inset
            && px <= (self.plot_x_px + self.plot_w_px) as f64 - inset
            && py >= self.plot_y_px as f64 + inset
            && py <= (self.plot_y_px + self.plot_h_px) as f64 - inset
    }

    /// The part of segment a-b (pixels) inside the plot shrunk by `inset`
    /// (Liang–Barsky), so thick lines never reach past the frame.
    fn clip(&self, a: (f64, f64), b: (f64, f64), inset: f64) -> Option<((f64, f64), (f64, f64))> {
        let (x0, x1) = (
            self.plot_x_px as f64 + inset,
            (self.plot_x_px + self.plot_w_px) as f64 - inset,
        );
        let (y0, y1) = (
            self.plot_y_px as f64 + inset,
            (self.plot_y_px + self.plot_h_px) as f64 - inset,
        );
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        for (p, q) in [
            (-dx, a.0 - x0),
            (dx, x1 - a.0),
            (-dy, a.1 - y0),
            (dy, y1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        (t0 <= t1).then_some((
            (a.0 + t0 * dx, a.1 + t0 * dy),
            (a.0 + t1 * dx, a.1 + t1 * dy),
        ))
    }
}

/// The map's layout for a scene: the mission area (everything drawn but the
/// skeleton), padded, at one scale that fits the plot. [`map_png`] draws on this one,
/// so an imagery drape made for it lines up pixel for pixel.
pub fn map_layout(scene: &Scene) -> MapLayout {
    let mut pts: Vec<(f64, f64)> = Vec::new();
    pts.extend(scene.flown.iter().map(|s| (s.x_m, s.y_m)));
    for w in &scene.waypoints {
        let r = w.loiter_radius_m.unwrap_or(0.0);
        pts.extend([(w.x_m - r, w.y_m - r), (w.x_m + r, w.y_m + r)]);
    }
    pts.extend(scene.marks.iter().map(|m| (m.x_m, m.y_m)));
    if let Some(r) = scene.route {
        pts.extend(r.samples_m.iter().map(|p| (p[0], p[1])));
        for c in &r.candidates {
            pts.extend(c.control_points_m.iter().map(|p| (p[0], p[1])));
        }
    }
    let pts: Vec<(f64, f64)> = pts
        .into_iter()
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let (x0, y0, x1, y1) = if pts.is_empty() {
        scene.grid.extent_m()
    } else {
        pts.iter().fold(
            (
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ),
            |(a, b, c, d), p| (a.min(p.0), b.min(p.1), c.max(p.0), d.max(p.1)),
        )
    };
    // At least a few DEM cells of ground around a point-like mission.
    let min_span = 20.0 * scene.grid.cell_m();
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let half_w = (0.5 * (x1 - x0)).max(0.5 * min_span) * 1.08;
    let half_h = (0.5 * (y1 - y0)).max(0.5 * min_span) * 1.08;
    let (w_px, h_px) = (
        MAP_SIZE.0 as i32 - LEFT_PX - RIGHT_PX,
        MAP_SIZE.1 as i32 - TOP_PX - BOTTOM_PX,
    );
    // Room for labels (40 px) on every side, on top of the 8 % above.
    let mpp = (2.0 * half_w / (w_px - 80) as f64).max(2.0 * half_h / (h_px - 80) as f64);
    MapLayout {
        plot_x_px: LEFT_PX,
        plot_y_px: TOP_PX,
        plot_w_px: w_px,
        plot_h_px: h_px,
        x_min_m: cx - 0.5 * w_px as f64 * mpp,
        y_max_m: cy + 0.5 * h_px as f64 * mpp,
        m_per_px: mpp,
    }
}

/// The hillshaded, tinted terrain of the plot, row-major RGB, one DEM sample per pixel.
fn terrain_pixels(scene: &Scene, l: &MapLayout) -> Vec<[u8; 3]> {
    let (w, h) = (l.plot_w_px as usize, l.plot_h_px as usize);
    let mut elev = vec![f32::NAN; w * h];
    elev.par_chunks_mut(w).enumerate().for_each(|(r, row)| {
        for (c, e) in row.iter_mut().enumerate() {
            let (x, y) = l.to_m(l.plot_x_px + c as i32, l.plot_y_px + r as i32);
            *e = scene.grid.elevation_m(x, y).map_or(f32::NAN, |v| v as f32);
        }
    });
    let (lo, hi) = elev
        .iter()
        .filter(|e| e.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &e| {
            (a.min(e), b.max(e))
        });
    let span = (hi - lo).max(1.0);
    let free_below = scene
        .route
        .map(|r| r.skeleton_alt_amsl_m - scene.clearance_m);
    // Light from the north-west, 45° up (the cartographic convention).
    let (az, alt) = (315f64.to_radians(), 45f64.to_radians());
    let light = [
        (az.sin() * alt.cos()) as f32,
        (az.cos() * alt.cos()) as f32,
        alt.sin() as f32,
    ];
    // The ramp as a table (the shading runs once per pixel: 0.7 million of them).
    let lut: Vec<[f32; 3]> = (0..256)
        .map(|i| ramp(&TERRAIN_RAMP, i as f64 / 255.0).map(f32::from))
        .collect();
    let inv_span = 255.0 / span;
    let free_below = free_below.map_or(f32::NEG_INFINITY, |f| f as f32);
    let inv_d = (1.0 / (2.0 * l.m_per_px)) as f32;
    // The drape alone goes to the worker threads (the frame in the scene cannot).
    let drape = scene.drape.as_ref();
    let mut out = vec![NO_GROUND; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(r, row)| {
        let (ru, rd) = (r.saturating_sub(1), (r + 1).min(h - 1));
        let (up, here, down) = (
            &elev[ru * w..ru * w + w],
            &elev[r * w..r * w + w],
            &elev[rd * w..rd * w + w],
        );
        for (c, px) in row.iter_mut().enumerate() {
            let e = here[c];
            if !e.is_finite() {
                // No height: grey, the image (if any) showing through it faintly, so
                // a DEM void still reads as one.
                let (x, y) = l.to_m(l.plot_x_px + c as i32, l.plot_y_px + r as i32);
                if let Some(rgb) = drape.and_then(|d| d.colour_at(x, y)) {
                    *px = std::array::from_fn(|i| {
                        ((rgb[i] as u16 + 2 * NO_GROUND[i] as u16) / 3) as u8
                    });
                }
                continue;
            }
            // Central differences where the neighbours are known, else the centre.
            let nb = |v: f32| if v.is_finite() { v } else { e };
            let (cl, cr) = (c.saturating_sub(1), (c + 1).min(w - 1));
            let dzdx = (nb(here[cr]) - nb(here[cl])) * inv_d;
            let dzdy = (nb(up[c]) - nb(down[c])) * inv_d; // rows run south
            let len = (dzdx * dzdx + dzdy * dzdy + 1.0).sqrt();
            let shade = ((-dzdx * light[0] - dzdy * light[1] + light[2]) / len).max(0.0);
            // The image where it has a colour, else the height's tint; either is
            // multiplied by the hillshade, so the relief shows through the image.
            let (x, y) = l.to_m(l.plot_x_px + c as i32, l.plot_y_px + r as i32);
            let base = match drape.and_then(|d| d.colour_at(x, y)) {
                Some(rgb) => rgb.map(f32::from),
                None => lut[((e - lo) * inv_span).clamp(0.0, 255.0) as usize],
            };
            let k = 0.35 + 0.75 * shade;
            let mut rgb = base.map(|v| (v * k).min(255.0));
            if e <= free_below {
                for (v, t) in rgb.iter_mut().zip(FREE_TINT) {
                    *v += FREE_TINT_ALPHA * (t as f32 - *v);
                }
            }
            *px = rgb.map(|v| (v + 0.5) as u8);
        }
    });
    out
}

/// Draw a polyline (local metres) clipped to the plot.
fn polyline<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    l: &MapLayout,
    pts: impl IntoIterator<Item = (f64, f64)>,
    style: ShapeStyle,
) -> Result<(), RenderError>
where
    DB::ErrorType: 'static,
{
    let inset = style.stroke_width as f64 / 2.0 + 1.0;
    let px: Vec<(f64, f64)> = pts.into_iter().map(|(x, y)| l.to_px(x, y)).collect();
    for w in px.windows(2) {
        if let Some((a, b)) = l.clip(w[0], w[1], inset) {
            let seg = [
                (a.0.round() as i32, a.1.round() as i32),
                (b.0.round() as i32, b.1.round() as i32),
            ];
            area.draw(&PathElement::new(seg, style))?;
        }
    }
    Ok(())
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// A round length near `target` (1, 2 or 5 times a power of ten).
fn nice(target: f64) -> f64 {
    let p = 10f64.powf(target.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|k| k * p)
        .rfind(|v| *v <= target)
        .unwrap_or(p)
}

fn length_label(m: f64) -> String {
    if m >= 1000.0 {
        format!("{} km", m / 1000.0)
    } else {
        format!("{m} m")
    }
}

/// Render the map as PNG bytes of [`MAP_SIZE`].
pub fn map_png(scene: &Scene) -> Result<Vec<u8>, RenderError> {
    map_png_with_layout(scene).map(|(png, _)| png)
}

/// The map and how its pixels relate to local metres.
pub fn map_png_with_layout(scene: &Scene) -> Result<(Vec<u8>, MapLayout), RenderError> {
    fonts();
    let l = map_layout(scene);
    let (w, h) = MAP_SIZE;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let terrain = terrain_pixels(scene, &l);
    for r in 0..l.plot_h_px as usize {
        for c in 0..l.plot_w_px as usize {
            let (x, y) = (l.plot_x_px as usize + c, l.plot_y_px as usize + r);
            let i = (y * w as usize + x) * 3;
            buf[i..i + 3].copy_from_slice(&terrain[r * l.plot_w_px as usize + c]);
        }
    }
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw_overlays(&root, scene, &l)?;
        root.present()?;
    }
    Ok((encode_png(&buf, MAP_SIZE)?, l))
}

fn draw_overlays<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    scene: &Scene,
    l: &MapLayout,
) -> Result<(), RenderError>
where
    DB::ErrorType: 'static,
{
    let font = |size: f64| (FONT, size).into_font();
    let centred = Pos::new(HPos::Center, VPos::Center);
    // The skeleton the candidates were found on, thin and dark blue, under them.
    for seg in &scene.skeleton_m {
        polyline(
            root,
            l,
            seg.iter().map(|p| (p[0], p[1])),
            SKELETON.stroke_width(1),
        )?;
    }
    // Candidates in grey, over the skeleton and under everything else.
    if let Some(r) = scene.route {
        for c in &r.candidates {
            let curve = BSpline::new(c.control_points_m.clone(), r.order)
                .map(|b| b.sample(2.0 * l.m_per_px))
                .unwrap_or_else(|_| c.control_points_m.clone());
            polyline(
                root,
                l,
                curve.iter().map(|p| (p[0], p[1])),
                RGBColor(90, 90, 90).stroke_width(1),
            )?;
        }
    }
    // The route coloured by altitude: the planner's curve, or the flown path of a
    // mission without one.
    let route_pts: Vec<[f64; 3]> = match scene.route {
        Some(r) => r.samples_m.clone(),
        None => scene
            .flown
            .iter()
            .map(|s| [s.x_m, s.y_m, s.alt_amsl_m])
            .collect(),
    };
    let (alt_lo, alt_hi) = alt_range(&route_pts);
    let colour_of = |alt: f64| {
        rgb(ramp(
            &ALT_RAMP,
            (alt - alt_lo) / (alt_hi - alt_lo).max(1e-9),
        ))
    };
    polyline(
        root,
        l,
        route_pts.iter().map(|p| (p[0], p[1])),
        BLACK.stroke_width(6),
    )?;
    for w in route_pts.windows(2) {
        let style = colour_of(0.5 * (w[0][2] + w[1][2])).stroke_width(4);
        polyline(root, l, [(w[0][0], w[0][1]), (w[1][0], w[1][1])], style)?;
    }
    // The path as flown (legs and fillets) in a thin white line on the route, and the
    // loiter circles.
    polyline(
        root,
        l,
        scene.flown.iter().map(|s| (s.x_m, s.y_m)),
        WHITE.stroke_width(1),
    )?;
    for wp in &scene.waypoints {
        if let Some(rad) = wp.loiter_radius_m {
            let circle: Vec<(f64, f64)> = (0..=96)
                .map(|k| {
                    let a = k as f64 / 96.0 * std::f64::consts::TAU;
                    (wp.x_m + rad * a.cos(), wp.y_m + rad * a.sin())
                })
                .collect();
            polyline(root, l, circle, WHITE.stroke_width(2))?;
        }
    }
    // Waypoints, numbered by mission item as the check report names them.
    for wp in &scene.waypoints {
        let p = l.to_px(wp.x_m, wp.y_m);
        if !l.inside(p, 6.0) {
            continue;
        }
        let at = (p.0.round() as i32, p.1.round() as i32);
        root.draw(&Circle::new(at, 4, WHITE.filled()))?;
        root.draw(&Circle::new(at, 4, BLACK.stroke_width(1)))?;
        let label = wp.item.to_string();
        let tp = (at.0 + 7, at.1 - 7);
        if l.inside(
            (tp.0 as f64 + 8.0 * label.len() as f64, tp.1 as f64 - 14.0),
            1.0,
        ) {
            root.draw(&Text::new(
                label,
                tp,
                font(13.0)
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Left, VPos::Bottom)),
            ))?;
        }
    }
    // The closest approach to the ground.
    if let Some((c, at)) = scene.min_clearance {
        let p = l.to_px(at[0], at[1]);
        if l.inside(p, 10.0) {
            let at = (p.0.round() as i32, p.1.round() as i32);
            root.draw(&Circle::new(at, 8, RGBColor(220, 20, 20).stroke_width(2)))?;
            let tp = (at.0 + 11, at.1 + 4);
            if l.inside((tp.0 as f64 + 150.0, tp.1 as f64 + 14.0), 1.0) {
                root.draw(&Text::new(
                    format!("min {c:.0} m"),
                    tp,
                    font(13.0)
                        .color(&RGBColor(160, 0, 0))
                        .pos(Pos::new(HPos::Left, VPos::Top)),
                ))?;
            }
        }
    }
    // S, D, G.
    for m in &scene.marks {
        let p = l.to_px(m.x_m, m.y_m);
        if !l.inside(p, 12.0) {
            continue;
        }
        let at = (p.0.round() as i32, p.1.round() as i32);
        let fill = match m.label.as_str() {
            "S" => RGBColor(30, 140, 50),
            "G" => RGBColor(200, 30, 30),
            _ => RGBColor(230, 130, 20),
        };
        root.draw(&Circle::new(at, 10, fill.filled()))?;
        root.draw(&Circle::new(at, 10, WHITE.stroke_width(2)))?;
        root.draw(&Text::new(
            m.label.clone(),
            at,
            (FONT, 14.0, FontStyle::Bold)
                .into_font()
                .color(&WHITE)
                .pos(centred),
        ))?;
    }
    draw_legend(root, l, alt_lo, alt_hi, scene.route.is_some())?;
    draw_scale_and_north(root, scene, l)?;
    // The frame and the lat/lon ticks.
    root.draw(&Rectangle::new(
        [
            (l.plot_x_px - 1, l.plot_y_px - 1),
            (l.plot_x_px + l.plot_w_px, l.plot_y_px + l.plot_h_px),
        ],
        BLACK.stroke_width(1),
    ))?;
    draw_ticks(root, scene, l)?;
    let mut title = format!(
        "{}: route over {}",
        scene.name,
        if scene.drape.is_some() {
            "imagery"
        } else {
            "terrain"
        }
    );
    if let Some(r) = scene.route {
        // Short enough to fit the 1000 px canvas in one line.
        title += &format!(
            "; tint: free at {:.0} m ({:.0} m clearance){}; grey: candidates",
            r.skeleton_alt_amsl_m,
            scene.clearance_m,
            if scene.skeleton_m.is_empty() {
                ""
            } else {
                "; dark blue: skeleton"
            }
        );
    }
    root.draw(&Text::new(
        title,
        (l.plot_x_px, TOP_PX / 2),
        font(15.0)
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center)),
    ))?;
    Ok(())
}

fn alt_range(pts: &[[f64; 3]]) -> (f64, f64) {
    let (lo, hi) = pts
        .iter()
        .map(|p| p[2])
        .filter(|a| a.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) }
}

/// The altitude colour bar, top left inside the plot.
fn draw_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    l: &MapLayout,
    lo: f64,
    hi: f64,
    planned: bool,
) -> Result<(), RenderError>
where
    DB::ErrorType: 'static,
{
    let (x0, y0) = (l.plot_x_px + 10, l.plot_y_px + 10);
    let (bw, bh) = (160, 12);
    root.draw(&Rectangle::new(
        [(x0 - 6, y0 - 6), (x0 + bw + 6, y0 + bh + 40)],
        WHITE.mix(0.85).filled(),
    ))?;
    for i in 0..bw {
        let c = rgb(ramp(&ALT_RAMP, i as f64 / (bw - 1) as f64));
        root.draw(&PathElement::new(
            [(x0 + i, y0), (x0 + i, y0 + bh)],
            c.stroke_width(1),
        ))?;
    }
    let font = (FONT, 12.0).into_font().color(&BLACK);
    root.draw(&Text::new(
        format!("{lo:.0}"),
        (x0, y0 + bh + 3),
        font.pos(Pos::new(HPos::Left, VPos::Top)),
    ))?;
    root.draw(&Text::new(
        format!("{hi:.0} m AMSL"),
        (x0 + bw, y0 + bh + 3),
        font.pos(Pos::new(HPos::Right, VPos::Top)),
    ))?;
    root.draw(&Text::new(
        if planned {
            "route altitude (white: as flown)"
        } else {
            "altitude as flown"
        },
        (x0, y0 + bh + 19),
        font.pos(Pos::new(HPos::Left, VPos::Top)),
    ))?;
    Ok(())
}

fn draw_scale_and_north<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    scene: &Scene,
    l: &MapLayout,
) -> Result<(), RenderError>
where
    DB::ErrorType: 'static,
{
    let font = (FONT, 12.0).into_font().color(&BLACK);
    // Scale bar, bottom left: a round length near a fifth of the plot's width.
    let len_m = nice(0.2 * l.plot_w_px as f64 * l.m_per_px);
    let len_px = (len_m / l.m_per_px).round() as i32;
    let (x0, y0) = (l.plot_x_px + 14, l.plot_y_px + l.plot_h_px - 18);
    root.draw(&Rectangle::new(
        [(x0 - 8, y0 - 22), (x0 + len_px + 8, y0 + 10)],
        WHITE.mix(0.85).filled(),
    ))?;
    for k in 0..4 {
        let (a, b) = (x0 + k * len_px / 4, x0 + (k + 1) * len_px / 4);
        let style = if k % 2 == 0 {
            BLACK.filled()
        } else {
            WHITE.filled()
        };
        root.draw(&Rectangle::new([(a, y0), (b, y0 + 6)], style))?;
    }
    root.draw(&Rectangle::new(
        [(x0, y0), (x0 + len_px, y0 + 6)],
        BLACK.stroke_width(1),
    ))?;
    root.draw(&Text::new(
        length_label(len_m),
        (x0 + len_px / 2, y0 - 3),
        font.pos(Pos::new(HPos::Center, VPos::Bottom)),
    ))?;
    // North arrow, top right: true north at the centre of the map, which in a UTM
    // frame is a degree or two off the grid's up.
    let (cx, cy) = l.to_m(l.plot_x_px + l.plot_w_px / 2, l.plot_y_px + l.plot_h_px / 2);
    let north = scene
        .frame
        .to_wgs84(cx, cy)
        .ok()
        .and_then(|p| Wgs84::new((p.lat_deg + 0.01).min(89.9), p.lon_deg).ok())
        .and_then(|q| scene.frame.to_local(q).ok())
        .map(|(qx, qy)| {
            let (dx, dy) = (qx - cx, qy - cy);
            let n = dx.hypot(dy);
            if n > 0.0 {
                (dx / n, dy / n)
            } else {
                (0.0, 1.0)
            }
        })
        .unwrap_or((0.0, 1.0));
    let base = (
        (l.plot_x_px + l.plot_w_px - 34) as f64,
        (l.plot_y_px + 62) as f64,
    );
    let tip = (base.0 + 36.0 * north.0, base.1 - 36.0 * north.1);
    let side = (-north.1 * 7.0, -north.0 * 7.0);
    let back = (tip.0 - 14.0 * north.0, tip.1 + 14.0 * north.1);
    let p = |v: (f64, f64)| (v.0.round() as i32, v.1.round() as i32);
    root.draw(&Rectangle::new(
        [
            p((base.0 - 20.0, base.1 - 56.0)),
            p((base.0 + 20.0, base.1 + 8.0)),
        ],
        WHITE.mix(0.85).filled(),
    ))?;
    root.draw(&PathElement::new([p(base), p(tip)], BLACK.stroke_width(2)))?;
    root.draw(&Polygon::new(
        vec![
            p(tip),
            p((back.0 + side.0, back.1 + side.1)),
            p((back.0 - side.0, back.1 - side.1)),
        ],
        BLACK.filled(),
    ))?;
    root.draw(&Text::new(
        "N",
        p((tip.0 + 6.0 * north.0, tip.1 - 10.0 * north.1)),
        (FONT, 14.0, FontStyle::Bold)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center)),
    ))?;
    Ok(())
}

/// The position along `lo..hi` where `f` (monotonic) reaches `target`, by bisection.
fn solve(f: &dyn Fn(f64) -> Option<f64>, lo: f64, hi: f64, target: f64) -> Option<f64> {
    let (flo, fhi) = (f(lo)?, f(hi)?);
    if (target - flo) * (target - fhi) > 0.0 {
        return None;
    }
    let (mut a, mut b) = (lo, hi);
    let up = fhi > flo;
    for _ in 0..40 {
        let m = 0.5 * (a + b);
        if (f(m)? < target) == up {
            a = m;
        } else {
            b = m;
        }
    }
    Some(0.5 * (a + b))
}

/// Round-degree steps for about five ticks over `span` degrees.
fn tick_step(span: f64) -> f64 {
    [
        0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0,
    ]
    .into_iter()
    .find(|s| span / s <= 6.0)
    .unwrap_or(10.0)
}

fn deg_label(v: f64, step: f64, pos: char, neg: char) -> String {
    let decimals = (-step.log10()).ceil().max(0.0) as usize;
    format!(
        "{:.*}°{}",
        decimals,
        v.abs(),
        if v >= 0.0 { pos } else { neg }
    )
}

/// Longitude ticks along the bottom edge and latitude ticks along the left edge, at
/// round degrees, placed where the frame's inverse projection says.
fn draw_ticks<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    scene: &Scene,
    l: &MapLayout,
) -> Result<(), RenderError>
where
    DB::ErrorType: 'static,
{
    let font = (FONT, 12.0).into_font().color(&BLACK);
    let (x_lo, x_hi, y_lo, y_hi) = (l.x_min_m, l.x_max_m(), l.y_min_m(), l.y_max_m);
    let lon_at = |x: f64| scene.frame.to_wgs84(x, y_lo).ok().map(|p| p.lon_deg);
    let lat_at = |y: f64| scene.frame.to_wgs84(x_lo, y).ok().map(|p| p.lat_deg);
    let bottom = l.plot_y_px + l.plot_h_px;
    if let (Some(a), Some(b)) = (lon_at(x_lo), lon_at(x_hi)) {
        let step = tick_step((b - a).abs());
        let mut k = (a.min(b) / step).ceil() as i64;
        while (k as f64) * step <= a.max(b) {
            let v = k as f64 * step;
            if let Some(x) = solve(&lon_at, x_lo, x_hi, v) {
                let px = l.to_px(x, y_lo).0.round() as i32;
                root.draw(&PathElement::new(
                    [(px, bottom), (px, bottom + 5)],
                    BLACK.stroke_width(1),
                ))?;
                root.draw(&Text::new(
                    deg_label(v, step, 'E', 'W'),
                    (px, bottom + 8),
                    font.pos(Pos::new(HPos::Center, VPos::Top)),
                ))?;
            }
            k += 1;
        }
    }
    if let (Some(a), Some(b)) = (lat_at(y_lo), lat_at(y_hi)) {
        let step = tick_step((b - a).abs());
        let mut k = (a.min(b) / step).ceil() as i64;
        while (k as f64) * step <= a.max(b) {
            let v = k as f64 * step;
            if let Some(y) = solve(&lat_at, y_lo, y_hi, v) {
                let py = l.to_px(x_lo, y).1.round() as i32;
                root.draw(&PathElement::new(
                    [(l.plot_x_px - 6, py), (l.plot_x_px - 1, py)],
                    BLACK.stroke_width(1),
                ))?;
                root.draw(&Text::new(
                    deg_label(v, step, 'N', 'S'),
                    (l.plot_x_px - 8, py),
                    font.pos(Pos::new(HPos::Right, VPos::Center)),
                ))?;
            }
            k += 1;
        }
    }
    Ok(())
}
