//! The fence and rally points of a planned mission, and the no-fly polygons as the
//! planner and the waypoint step see them.
//!
//! - No-fly polygons are made terrain: the planner's grid copy is raised above the
//!   ceiling inside each polygon widened by the lateral margin ([`raise_no_fly`]),
//!   and the waypoint step reads the ground through [`NoFlyGround`], which is as high
//!   there. Neither can then route through them; the planner itself is untouched.
//!   The check reads the true ground and checks the zones as zones
//!   ([`crate::mission::mission_check::fence_rally_problems`]).
//! - The inclusion fence is the convex polygon of at most
//!   [`MAX_FENCE_ITEMS`] items (less the no-fly vertices) that keeps
//!   `lateral_margin_m + fence_margin_m` outside every point of the flight as flown.
//! - Rally points: see [`rally_points`].

use super::{FILE_ROUNDING_M, MissionError, MissionRequest, Terrain};
use crate::coords::Wgs84;
use crate::mission::fence::{FencePoint, FencePolygon, Geofence, RallyPoint};
use crate::mission::fence_plan::{
    MAX_FENCE_ITEMS, MAX_RALLY_POINTS, circle_polygon, enclosing_polygon, point_at, polygon,
    rally_kept_for_rtl, rally_positions, rtl_rule,
};
use crate::mission::{AltFrame, Mission};
use crate::terrain::{ElevationGrid, Ground, NoHeight};
use geo::{Distance, Euclidean, Point, Polygon};

/// How far above the ceiling a no-fly zone is raised: any height above it would do.
const NO_FLY_RAISE_M: f64 = 1000.0;

/// The no-fly polygons in local metres, as geo polygons (built once: the grid raise
/// and every ground read of the waypoint step test against them).
pub(crate) fn no_fly_local(
    t: &Terrain,
    r: &MissionRequest,
) -> Result<Vec<Polygon<f64>>, MissionError> {
    r.no_fly
        .iter()
        .map(|poly| {
            let ring: Vec<[f64; 2]> = t
                .frame
                .to_local_many(poly)?
                .into_iter()
                .map(|(x, y)| [x, y])
                .collect();
            Ok(polygon(&ring))
        })
        .collect()
}

/// Whether `p` is inside a zone or within `widen_m` of it (geo's distance to a
/// polygon is 0 inside it).
fn in_zone(zones: &[Polygon<f64>], widen_m: f64, p: [f64; 2]) -> bool {
    let p = Point::new(p[0], p[1]);
    zones.iter().any(|z| Euclidean.distance(z, &p) <= widen_m)
}

/// A copy of the planner's grid with every cell whose centre is within `widen_m` of
/// a zone (or in it) raised [`NO_FLY_RAISE_M`] above the ceiling.
pub(crate) fn raise_no_fly(
    grid: &ElevationGrid,
    zones: &[Polygon<f64>],
    widen_m: f64,
    ceiling_amsl_m: f64,
) -> ElevationGrid {
    let mut g = grid.clone();
    let high = (ceiling_amsl_m + NO_FLY_RAISE_M) as f32;
    // A cell's height reaches half a cell diagonal beyond its centre by interpolation.
    let reach = widen_m + grid.cell_m();
    let (w, h) = (g.raster.width, g.raster.height);
    for row in 0..h {
        for col in 0..w {
            let (x, y) = g.raster.pixel_centre(col, row);
            if in_zone(zones, reach, [x, y]) {
                g.raster.heights_m[row * w + col] = high;
            }
        }
    }
    g
}

/// The ground with the no-fly zones (widened) as high walls above the ceiling: what
/// the waypoint step reads, so that no leg it picks cuts through a zone.
pub(crate) struct NoFlyGround<'a> {
    pub inner: &'a dyn Ground,
    pub zones: &'a [Polygon<f64>],
    pub widen_m: f64,
    pub high_m: f64,
}

impl Ground for NoFlyGround<'_> {
    fn elevation_m(&self, x_m: f64, y_m: f64) -> Result<f64, NoHeight> {
        if in_zone(self.zones, self.widen_m, [x_m, y_m]) {
            Ok(self.high_m)
        } else {
            self.inner.elevation_m(x_m, y_m)
        }
    }

    fn cell_m(&self) -> f64 {
        self.inner.cell_m()
    }

    fn lowest_m(&self) -> Option<f64> {
        self.inner.lowest_m()
    }

    fn highest_in_m(&self, poly_m: &[[f64; 2]]) -> Result<f64, NoHeight> {
        let query = polygon(poly_m);
        let touches = self
            .zones
            .iter()
            .any(|z| Euclidean.distance(z, &query) <= self.widen_m);
        if touches {
            Ok(self.high_m)
        } else {
            self.inner.highest_in_m(poly_m)
        }
    }
}

/// The raised height of [`NoFlyGround`] for a request.
pub(crate) fn no_fly_height_m(r: &MissionRequest) -> f64 {
    r.ceiling_amsl_m + NO_FLY_RAISE_M
}

fn to_fence_points(t: &Terrain, pts: &[[f64; 2]]) -> Result<Vec<FencePoint>, MissionError> {
    let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p[0], p[1])).collect();
    Ok(t.frame
        .to_wgs84_many(&xy)?
        .into_iter()
        .map(|g| FencePoint::new(g.lat_deg, g.lon_deg))
        .collect())
}

/// The fence for a flight (`flown_m`, the flight as flown, local metres): the no-fly
/// polygons as exclusion polygons, then the inclusion polygon in the items left, and
/// the ceiling as the altitude limit.
pub(crate) fn plan_fence(
    t: &Terrain,
    r: &MissionRequest,
    flown_m: &[[f64; 2]],
) -> Result<Geofence, MissionError> {
    let mut fence = Geofence {
        max_alt_amsl_m: Some(r.ceiling_amsl_m),
        ..Geofence::default()
    };
    let excl: usize = r.no_fly.iter().map(Vec::len).sum();
    let poly = enclosing_polygon(
        flown_m,
        r.lateral_margin_m + r.fence_margin_m,
        MAX_FENCE_ITEMS - excl,
    );
    if poly.len() >= 3 {
        fence.polygons.push(FencePolygon {
            inclusion: true,
            vertices: to_fence_points(t, &poly)?,
        });
    }
    for zone in &r.no_fly {
        fence.polygons.push(FencePolygon {
            inclusion: false,
            vertices: zone
                .iter()
                .map(|p: &Wgs84| FencePoint::new(p.lat_deg, p.lon_deg))
                .collect(),
        });
    }
    Ok(fence)
}

/// Rally points along the route (`route_m`: home, then every positional item, local
/// metres): one every `rally_spacing_m` and one at the goal, at most
/// [`MAX_RALLY_POINTS`]. Each is at the altitude (relative to home) that keeps the
/// clearance above the highest ground under its loiter circle (`loiter_radius_m`)
/// widened by the lateral margin, plus the file rounding, at the position as the file
/// holds it (rounded to 1e-7°), rounded up to the whole metre above home that
/// ArduPilot stores. Where that is above the
/// ceiling, the lowest such place within a quarter spacing along the route is taken
/// instead; where there is none, there is no rally point, and a note says so.
pub(crate) fn rally_points(
    t: &Terrain,
    r: &MissionRequest,
    home_amsl_m: f64,
    route_m: &[[f64; 2]],
    loiter_radius_m: f64,
    notes: &mut Vec<String>,
) -> Result<Vec<RallyPoint>, MissionError> {
    let ground = t.ground();
    let mut cum = vec![0.0];
    for w in route_m.windows(2) {
        let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        cum.push(cum.last().copied().unwrap_or(0.0) + l);
    }
    let total = cum.last().copied().unwrap_or(0.0);
    // A rally point at `p` as the file holds it (rounded to 1e-7°, which moves the
    // circle by up to a centimetre: on a steep slope that can take in higher ground
    // than the exact position does), and the altitude its circle needs there.
    let stored_need = |p: [f64; 2]| -> Option<(f64, RallyPoint)> {
        let g = t.frame.to_wgs84(p[0], p[1]).ok()?;
        let stored = RallyPoint::new(g.lat_deg, g.lon_deg, 0.0, AltFrame::Relative);
        let (x, y) = t
            .frame
            .to_local(Wgs84 {
                lat_deg: stored.lat_deg(),
                lon_deg: stored.lon_deg(),
            })
            .ok()?;
        let hi = ground
            .highest_in_m(&circle_polygon(
                [x, y],
                loiter_radius_m + r.lateral_margin_m,
            ))
            .ok()?;
        Some((hi + r.clearance_m + FILE_ROUNDING_M, stored))
    };
    // ArduPilot keeps a rally altitude in whole metres (an int16 in `RallyLocation`,
    // the float of the mission item truncated: `MissionItemProtocol_Rally`), so the
    // altitude relative to home is rounded up to the metre: what the vehicle stores is
    // then what was checked, on either firmware.
    let whole = |amsl: f64| home_amsl_m + (amsl - home_amsl_m).ceil();
    let ceiling = r.ceiling_amsl_m;
    let fits = |need: f64| whole(need) <= ceiling;
    let mut out: Vec<RallyPoint> = Vec::new();
    let wanted = rally_positions(route_m, r.rally_spacing_m, MAX_RALLY_POINTS);
    let step_m = t.grid.cell_m().max(50.0);
    for (k, &(p, d)) in wanted.iter().enumerate() {
        let mut best = stored_need(p).filter(|b| fits(b.0));
        if best.is_none() {
            let reach = 0.25 * r.rally_spacing_m.min(total);
            let n = (reach / step_m).ceil() as i64;
            for j in -n..=n {
                let dd = (d + j as f64 * step_m).clamp(0.0, total);
                let q = point_at(route_m, &cum, dd);
                if let Some(c) = stored_need(q).filter(|c| fits(c.0))
                    && best.is_none_or(|b| c.0 < b.0)
                {
                    best = Some(c);
                }
            }
        }
        let Some((amsl, stored)) = best else {
            notes.push(format!(
                "no rally point near {:.1} km along the route{}: no loiter circle there keeps \
                 the clearance under the ceiling",
                d / 1000.0,
                if k + 1 == wanted.len() {
                    " (the goal)"
                } else {
                    ""
                }
            ));
            continue;
        };
        // Relative to home, as QGC and Mission Planner write rally altitudes, in whole
        // metres (exact in the file's float32 too).
        let rel = (amsl - home_amsl_m).ceil();
        out.push(RallyPoint::new(
            stored.lat_deg(),
            stored.lon_deg(),
            rel,
            AltFrame::Relative,
        ));
    }
    Ok(out)
}

/// Home and every positional item, in local metres: the route the rally points go along.
pub(crate) fn route_of(t: &Terrain, m: &Mission) -> Result<Vec<[f64; 2]>, MissionError> {
    let mut geo = Vec::new();
    if let Some(h) = m.home {
        geo.push(Wgs84 {
            lat_deg: h.lat_deg(),
            lon_deg: h.lon_deg(),
        });
    }
    for it in m.items.iter().filter(|i| i.is_positional()) {
        geo.push(Wgs84 {
            lat_deg: crate::mission::model::e7_to_deg(it.lat_e7),
            lon_deg: crate::mission::model::e7_to_deg(it.lon_e7),
        });
    }
    Ok(t.frame
        .to_local_many(&geo)?
        .into_iter()
        .map(|(x, y)| [x, y])
        .collect())
}

/// Keep of a mission's rally points those its closing RTL would not choose over home
/// from where it begins ([`rally_kept_for_rtl`]).
pub(crate) fn keep_rally_for_rtl(
    t: &Terrain,
    m: &mut Mission,
    a: &crate::mission::Aircraft,
) -> Result<(), MissionError> {
    if let Some(c) = crate::mission::mission_check::rtl_choice(m, &t.frame, a)? {
        let kept = rally_kept_for_rtl(
            m.firmware, a.kind, c.from_m, c.home_m, &c.rally_m, c.slack_m,
        );
        m.rally = kept.into_iter().map(|k| m.rally[k]).collect();
    }
    Ok(())
}

/// What `plan` says when an RTL mission drops rally points, and on which parameters
/// the ones kept (`m.rally`) rely.
pub(crate) fn rtl_rally_note(m: &Mission, a: &crate::mission::Aircraft, dropped: usize) -> String {
    let kept = m.rally.len();
    let why = match m.firmware {
        crate::mission::Firmware::Px4 => {
            "only points farther than home from the goal are kept".to_string()
        }
        crate::mission::Firmware::ArduPilot => format!(
            "the {kept} kept are farther than that from where the return begins, and a larger \
             RALLY_LIMIT_KM would send the return to one"
        ),
    };
    format!(
        "{dropped} rally point(s) left out: the mission ends in RTL, and its return would go to \
         them instead of home ({}; {why})",
        rtl_rule(m.firmware, a.kind)
    )
}
