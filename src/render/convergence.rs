//! NAME.convergence.png: the swarm's best fitness after initialization (generation 0)
//! and after each generation, for the winning swarm.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{FONT, RenderError, encode_png, fonts};
use crate::plan::RouteLocal;

/// Width and height of the convergence plot in pixels.
pub const CONVERGENCE_SIZE: (u32, u32) = (800, 450);

/// Render the convergence plot as PNG bytes of [`CONVERGENCE_SIZE`].
pub fn convergence_png(route: &RouteLocal) -> Result<Vec<u8>, RenderError> {
    fonts();
    let (w, h) = CONVERGENCE_SIZE;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let c: Vec<(f64, f64)> = route
            .convergence
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(i, v)| (i as f64, *v))
            .collect();
        let (lo, hi) = c
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.1), b.max(p.1))
            });
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
        let pad = 0.1 * (hi - lo).max(1e-6 * hi.abs().max(1e-6));
        let last = (c.len().max(2) - 1) as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "PSO: best fitness (J_cost) per generation, winning swarm",
                (FONT, 16.0),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..last, (lo - pad)..(hi + pad))?;
        chart
            .configure_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .x_desc("generation (0 = initial swarm)")
            .y_desc("best fitness")
            .label_style((FONT, 12.0))
            .axis_desc_style((FONT, 13.0))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.4}"))
            .draw()?;
        if c.is_empty() {
            root.draw(&Text::new(
                "no swarm ran (the route was not optimized)",
                ((w / 2) as i32, (h / 2) as i32),
                (FONT, 14.0)
                    .into_font()
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            ))?;
        } else {
            let blue = RGBColor(20, 70, 200);
            chart.draw_series(LineSeries::new(c.iter().copied(), blue.stroke_width(2)))?;
            chart.draw_series(c.iter().map(|&p| Circle::new(p, 3, blue.filled())))?;
        }
        root.present()?;
    }
    encode_png(&buf, CONVERGENCE_SIZE)
}
