//! Geofence and rally points: the two lists an autopilot keeps beside the mission and
//! uses when something goes wrong. The fence bounds where the aircraft may be (a
//! breach triggers the fence action, RTL on both firmwares by default); a rally point
//! is where RTL goes instead of straight home.
//!
//! Both PX4 and ArduPilot (4.0 and later) move these over the mission protocol with
//! `mission_type` FENCE or RALLY, as items of their own commands (MAV_CMD 5001-5004 for
//! fence areas, 5100 for a rally point). Neither list has a home item at seq 0. The
//! items map one to one, so a round trip through the vehicle loses nothing.
//!
//! The fence's altitude limit is not an item on either firmware: it is a parameter
//! (ArduPilot `FENCE_ALT_MAX`, PX4 `GF_MAX_VER_DIST`). It is kept here so the files can
//! carry it and the operator is told what to set.

use serde::{Deserialize, Serialize};

use crate::mission::model::{AltFrame, MissionItem, deg_to_e7, e7_to_deg, frame};

/// MAV_CMD numbers of fence and rally items.
pub mod fence_cmd {
    pub const FENCE_RETURN_POINT: u16 = 5000;
    pub const FENCE_POLYGON_VERTEX_INCLUSION: u16 = 5001;
    pub const FENCE_POLYGON_VERTEX_EXCLUSION: u16 = 5002;
    pub const FENCE_CIRCLE_INCLUSION: u16 = 5003;
    pub const FENCE_CIRCLE_EXCLUSION: u16 = 5004;
    pub const RALLY_POINT: u16 = 5100;
}

/// A fence position, as the vehicle stores it: 1e-7 degree integers, so a round trip
/// through the vehicle or a file loses nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FencePoint {
    pub lat_e7: i32,
    pub lon_e7: i32,
}

impl FencePoint {
    pub fn new(lat_deg: f64, lon_deg: f64) -> Self {
        FencePoint {
            lat_e7: deg_to_e7(lat_deg),
            lon_e7: deg_to_e7(lon_deg),
        }
    }
    pub fn lat_deg(&self) -> f64 {
        e7_to_deg(self.lat_e7)
    }
    pub fn lon_deg(&self) -> f64 {
        e7_to_deg(self.lon_e7)
    }
}

/// A polygon the aircraft must stay inside (`inclusion`) or outside of. Vertices are
/// in order, not closed (the last vertex joins the first).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FencePolygon {
    pub inclusion: bool,
    pub vertices: Vec<FencePoint>,
}

/// A circle the aircraft must stay inside (`inclusion`) or outside of.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FenceCircle {
    pub inclusion: bool,
    pub center: FencePoint,
    pub radius_m: f64,
}

/// The whole geofence of a mission. Empty when the mission has none.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Geofence {
    pub polygons: Vec<FencePolygon>,
    pub circles: Vec<FenceCircle>,
    /// The altitude limit, metres AMSL, when one is planned (a firmware parameter, not
    /// an item: see the module doc).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_alt_amsl_m: Option<f64>,
}

/// One rally point: a position and an altitude in `frame` (relative to home, as QGC
/// and Mission Planner write them, unless the file says otherwise).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RallyPoint {
    pub lat_e7: i32,
    pub lon_e7: i32,
    pub alt_m: f32,
    pub frame: AltFrame,
}

impl RallyPoint {
    pub fn new(lat_deg: f64, lon_deg: f64, alt_m: f64, frame: AltFrame) -> Self {
        RallyPoint {
            lat_e7: deg_to_e7(lat_deg),
            lon_e7: deg_to_e7(lon_deg),
            alt_m: alt_m as f32,
            frame,
        }
    }
    pub fn lat_deg(&self) -> f64 {
        e7_to_deg(self.lat_e7)
    }
    pub fn lon_deg(&self) -> f64 {
        e7_to_deg(self.lon_e7)
    }

    /// The MAV_CMD_NAV_RALLY_POINT item the vehicle stores.
    pub fn to_item(&self) -> MissionItem {
        MissionItem {
            command: fence_cmd::RALLY_POINT,
            frame: self.frame.mav_frame_int(),
            params: [0.0; 4],
            lat_e7: self.lat_e7,
            lon_e7: self.lon_e7,
            alt_m: self.alt_m,
            autocontinue: false,
        }
    }

    /// The rally point an item holds; None for any other command or a frame without
    /// a global altitude.
    pub fn from_item(item: &MissionItem) -> Option<RallyPoint> {
        if item.command != fence_cmd::RALLY_POINT {
            return None;
        }
        Some(RallyPoint {
            lat_e7: item.lat_e7,
            lon_e7: item.lon_e7,
            alt_m: item.alt_m,
            frame: item.alt_frame()?,
        })
    }
}

/// Why a list of fence items is not a fence.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FenceItemsError {
    #[error("fence item {seq}: MAV_CMD {command} is not a fence command")]
    NotFence { seq: usize, command: u16 },
    #[error(
        "fence item {seq}: a polygon vertex says its polygon has {count} vertices, which is not a polygon (at least 3)"
    )]
    BadVertexCount { seq: usize, count: f32 },
    #[error("fence items {start}..: the polygon's {expected} vertices end after {found}")]
    ShortPolygon {
        start: usize,
        expected: usize,
        found: usize,
    },
    #[error("fence item {seq}: a circle's radius {radius_m} m is not a positive distance")]
    BadRadius { seq: usize, radius_m: f32 },
}

impl Geofence {
    pub fn is_empty(&self) -> bool {
        self.polygons.is_empty() && self.circles.is_empty()
    }

    /// The items the vehicle stores, in the order MAVLink requires: each polygon's
    /// vertices consecutive, each carrying the polygon's vertex count in param1; each
    /// circle one item with its radius in param1.
    pub fn to_items(&self) -> Vec<MissionItem> {
        let mut out = Vec::new();
        for p in &self.polygons {
            let command = if p.inclusion {
                fence_cmd::FENCE_POLYGON_VERTEX_INCLUSION
            } else {
                fence_cmd::FENCE_POLYGON_VERTEX_EXCLUSION
            };
            for v in &p.vertices {
                out.push(MissionItem {
                    command,
                    frame: frame::GLOBAL_INT,
                    params: [p.vertices.len() as f32, 0.0, 0.0, 0.0],
                    lat_e7: v.lat_e7,
                    lon_e7: v.lon_e7,
                    alt_m: 0.0,
                    autocontinue: false,
                });
            }
        }
        for c in &self.circles {
            let command = if c.inclusion {
                fence_cmd::FENCE_CIRCLE_INCLUSION
            } else {
                fence_cmd::FENCE_CIRCLE_EXCLUSION
            };
            out.push(MissionItem {
                command,
                frame: frame::GLOBAL_INT,
                params: [c.radius_m as f32, 0.0, 0.0, 0.0],
                lat_e7: c.center.lat_e7,
                lon_e7: c.center.lon_e7,
                alt_m: 0.0,
                autocontinue: false,
            });
        }
        out
    }

    /// The fence a list of items holds (as a vehicle sends it back). A return point
    /// (5000) is accepted and not kept; the altitude limit is not in the items.
    pub fn from_items(items: &[MissionItem]) -> Result<Geofence, FenceItemsError> {
        use fence_cmd::*;
        let mut fence = Geofence::default();
        let mut seq = 0;
        while seq < items.len() {
            let it = &items[seq];
            let at = |it: &MissionItem| FencePoint {
                lat_e7: it.lat_e7,
                lon_e7: it.lon_e7,
            };
            match it.command {
                FENCE_POLYGON_VERTEX_INCLUSION | FENCE_POLYGON_VERTEX_EXCLUSION => {
                    let count = it.params[0];
                    if !(count >= 3.0 && count.fract() == 0.0 && count <= 65535.0) {
                        return Err(FenceItemsError::BadVertexCount { seq, count });
                    }
                    let n = count as usize;
                    let run = items[seq..]
                        .iter()
                        .take(n)
                        .take_while(|v| v.command == it.command && v.params[0] == count)
                        .count();
                    if run < n {
                        return Err(FenceItemsError::ShortPolygon {
                            start: seq,
                            expected: n,
                            found: run,
                        });
                    }
                    fence.polygons.push(FencePolygon {
                        inclusion: it.command == FENCE_POLYGON_VERTEX_INCLUSION,
                        vertices: items[seq..seq + n].iter().map(at).collect(),
                    });
                    seq += n;
                }
                FENCE_CIRCLE_INCLUSION | FENCE_CIRCLE_EXCLUSION => {
                    let radius_m = it.params[0];
                    if !(radius_m.is_finite() && radius_m > 0.0) {
                        return Err(FenceItemsError::BadRadius { seq, radius_m });
                    }
                    fence.circles.push(FenceCircle {
                        inclusion: it.command == FENCE_CIRCLE_INCLUSION,
                        center: at(it),
                        radius_m: f64::from(radius_m),
                    });
                    seq += 1;
                }
                FENCE_RETURN_POINT => seq += 1,
                command => return Err(FenceItemsError::NotFence { seq, command }),
            }
        }
        Ok(fence)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ll(lat_deg: f64, lon_deg: f64) -> FencePoint {
        FencePoint::new(lat_deg, lon_deg)
    }

    #[test]
    fn a_fence_round_trips_through_its_items() {
        let fence = Geofence {
            polygons: vec![
                FencePolygon {
                    inclusion: true,
                    vertices: vec![ll(46.0, -121.0), ll(46.1, -121.0), ll(46.1, -121.1)],
                },
                FencePolygon {
                    inclusion: false,
                    vertices: vec![
                        ll(46.05, -121.05),
                        ll(46.06, -121.05),
                        ll(46.06, -121.06),
                        ll(46.05, -121.06),
                    ],
                },
            ],
            circles: vec![FenceCircle {
                inclusion: false,
                center: ll(46.02, -121.02),
                radius_m: 250.0,
            }],
            max_alt_amsl_m: None,
        };
        let items = fence.to_items();
        assert_eq!(items.len(), 3 + 4 + 1);
        // MAVLink's definition: every vertex carries its polygon's vertex count.
        assert!(
            items[..3]
                .iter()
                .all(|i| i.command == 5001 && i.params[0] == 3.0)
        );
        assert!(
            items[3..7]
                .iter()
                .all(|i| i.command == 5002 && i.params[0] == 4.0)
        );
        assert_eq!((items[7].command, items[7].params[0]), (5004, 250.0));
        assert_eq!(Geofence::from_items(&items).unwrap(), fence);
    }

    #[test]
    fn a_polygon_cut_short_is_refused() {
        let fence = Geofence {
            polygons: vec![FencePolygon {
                inclusion: true,
                vertices: vec![ll(1.0, 1.0), ll(1.0, 2.0), ll(2.0, 2.0), ll(2.0, 1.0)],
            }],
            ..Geofence::default()
        };
        let items = fence.to_items();
        assert!(matches!(
            Geofence::from_items(&items[..3]),
            Err(FenceItemsError::ShortPolygon {
                expected: 4,
                found: 3,
                ..
            })
        ));
        let mut bad = items.clone();
        bad[0].params[0] = 2.0;
        assert!(matches!(
            Geofence::from_items(&bad),
            Err(FenceItemsError::BadVertexCount { seq: 0, .. })
        ));
    }

    #[test]
    fn a_rally_point_is_a_5100_item_relative_to_home() {
        let r = RallyPoint::new(46.9, -121.8, 300.0, AltFrame::Relative);
        let it = r.to_item();
        assert_eq!(
            (it.command, it.frame),
            (5100, frame::GLOBAL_RELATIVE_ALT_INT)
        );
        assert_eq!(RallyPoint::from_item(&it), Some(r));
    }
}
