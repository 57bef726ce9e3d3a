//! Step 8: the route as a file — WGS84 for people and autopilots, local metres (with
//! the frame's WKT) for exact reuse downstream. Built from [`RouteLocal`] and the
//! [`LocalFrame`] the grid is in; serialized with serde_json (shortest round-trip float
//! formatting, so the same route always gives the same bytes).

use serde::{Deserialize, Serialize};

use super::cost::CostTerms;
use super::planner::RouteLocal;
use crate::terrain::{LocalFrame, TerrainError};

/// A 3-D WGS84 position with its altitude above mean sea level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeoPoint {
    pub lat: f64,
    pub lon: f64,
    pub alt_amsl_m: f64,
}

/// A skeleton candidate as written to the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RouteCandidate {
    pub rank: usize,
    /// The slice the candidate was found at.
    pub skeleton_alt_amsl_m: f64,
    pub graph_length_m: f64,
    pub cost: CostTerms,
    pub control_points: Vec<GeoPoint>,
    pub control_points_local: Vec<[f64; 3]>,
}

/// The `.route.json` file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Route {
    pub control_points: Vec<GeoPoint>,
    pub order: usize,
    pub knots: Vec<f64>,
    pub samples: Vec<GeoPoint>,
    pub cost: CostTerms,
    pub candidates: Vec<RouteCandidate>,
    /// Rank of the candidate the route was optimized from, if skeleton-initialized.
    pub from_candidate: Option<usize>,
    pub convergence: Vec<f64>,
    pub seed: u64,
    /// The slice the route was planned at (S, D and G are at this altitude).
    pub skeleton_alt_amsl_m: f64,
    /// What the planner decided on the user's behalf, in plain words.
    pub notes: Vec<String>,
    /// WKT of the local frame the `*_local` coordinates are in.
    pub local_frame: String,
    pub control_points_local: Vec<[f64; 3]>,
    pub samples_local: Vec<[f64; 3]>,
}

fn to_geo(frame: &LocalFrame, pts: &[[f64; 3]]) -> Result<Vec<GeoPoint>, TerrainError> {
    let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p[0], p[1])).collect();
    let ll = frame.to_wgs84_many(&xy)?;
    Ok(ll
        .into_iter()
        .zip(pts)
        .map(|(w, p)| GeoPoint {
            lat: w.lat_deg,
            lon: w.lon_deg,
            alt_amsl_m: p[2],
        })
        .collect())
}

impl Route {
    pub fn from_local(r: &RouteLocal, frame: &LocalFrame) -> Result<Route, TerrainError> {
        let candidates = r
            .candidates
            .iter()
            .map(|c| {
                Ok(RouteCandidate {
                    rank: c.rank,
                    skeleton_alt_amsl_m: c.skeleton_alt_amsl_m,
                    graph_length_m: c.graph_length_m,
                    cost: c.cost,
                    control_points: to_geo(frame, &c.control_points_m)?,
                    control_points_local: c.control_points_m.clone(),
                })
            })
            .collect::<Result<Vec<_>, TerrainError>>()?;
        Ok(Route {
            control_points: to_geo(frame, &r.control_points_m)?,
            order: r.order,
            knots: r.knots.clone(),
            samples: to_geo(frame, &r.samples_m)?,
            cost: r.cost,
            candidates,
            from_candidate: r.from_candidate,
            convergence: r.convergence.clone(),
            seed: r.seed,
            skeleton_alt_amsl_m: r.skeleton_alt_amsl_m,
            notes: r.notes.clone(),
            local_frame: frame.wkt().to_string(),
            control_points_local: r.control_points_m.clone(),
            samples_local: r.samples_m.clone(),
        })
    }

    /// Pretty JSON with a trailing newline.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("plain data serializes");
        s.push('\n');
        s
    }
}
