//! What a caller asks for: one [`MissionRequest`] that owns every default of the main
//! job and says, in the spec's own key names, what is wrong with it.

use crate::coords::Wgs84;
use crate::mission::build::EndAction;
use crate::mission::{Aircraft, AltFrame, Firmware, VehicleKind};
use crate::plan::{Init, PlanRequest};

/// The planner's tuning. Every field left `None` takes the planner's own default
/// ([`PlanRequest::new`]), so that default lives in one place.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlannerSettings {
    /// Skeleton cell size, metres.
    pub cell_m: Option<f64>,
    /// B-spline order K.
    pub order: Option<usize>,
    /// Candidate paths to enumerate on the skeleton (Yen's k).
    pub candidates: Option<usize>,
    /// How many of the cheapest candidates the swarm optimizes.
    pub optimize_best: Option<usize>,
    pub particles: Option<usize>,
    pub generations: Option<usize>,
    /// Disturbance probability per particle and generation.
    pub q: Option<f64>,
    /// (w4 length, w5 turning).
    pub weights: Option<(f64, f64)>,
    pub init: Option<Init>,
    /// Random seed; the same seed gives the same files, byte for byte.
    pub seed: u64,
}

impl PlannerSettings {
    /// Put the set fields over a planner request's defaults.
    pub(crate) fn apply(&self, req: &mut PlanRequest) {
        req.cell_m = self.cell_m.or(req.cell_m);
        req.order = self.order.or(req.order);
        req.candidates = self.candidates.unwrap_or(req.candidates);
        req.optimize_best = self.optimize_best.unwrap_or(req.optimize_best);
        req.particles = self.particles.unwrap_or(req.particles);
        req.generations = self.generations.unwrap_or(req.generations);
        req.q = self.q.unwrap_or(req.q);
        req.weights = self.weights.unwrap_or(req.weights);
        req.init = self.init.unwrap_or(req.init);
        req.seed = self.seed;
    }
}

/// A mission to plan: the points, the limits, the aircraft and how the mission is
/// written. [`MissionRequest::new`] fills every default; change fields after it.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionRequest {
    /// Take-off point (home, on the ground).
    pub start: Wgs84,
    /// Direction point: the initial heading is start -> direction.
    pub direction: Wgs84,
    pub goal: Wgs84,
    /// Height above the highest ground within the lateral margin, everywhere.
    pub clearance_m: f64,
    pub ceiling_amsl_m: f64,
    /// Altitude at which the free area is sliced and skeletonized.
    pub skeleton_alt_amsl_m: Option<f64>,
    /// Lowest altitude the optimizer may use; `None`: lowest terrain + clearance.
    pub floor_amsl_m: Option<f64>,
    pub aircraft: Aircraft,
    pub frame: AltFrame,
    pub firmware: Firmware,
    pub end: EndAction,
    /// Loiter circle radius at the goal; `None`: the vehicle's default.
    pub loiter_radius_m: Option<f64>,
    /// For `end = "rtl"`: the autopilot's RTL altitude, metres above home (RTL_ALTITUDE
    /// on ArduPlane, RTL_ALT on ArduCopter, RTL_RETURN_ALT on PX4); `None`: the lowest
    /// that keeps the clearance on the straight line home.
    pub rtl_alt_above_home_m: Option<f64>,
    /// Half-width of the corridor whose ground counts, either side of the track.
    pub lateral_margin_m: f64,
    /// Largest distance of a leg from the planned curve.
    pub max_deviation_m: f64,
    pub planner: PlannerSettings,
}

impl MissionRequest {
    pub const DEFAULT_LATERAL_MARGIN_M: f64 = 30.0;
    pub const DEFAULT_MAX_DEVIATION_M: f64 = 100.0;

    /// A request with every default: the vehicle's aircraft limits, relative altitudes,
    /// PX4, a loiter at the goal, a 30 m lateral margin.
    pub fn new(
        start: Wgs84,
        direction: Wgs84,
        goal: Wgs84,
        clearance_m: f64,
        ceiling_amsl_m: f64,
        vehicle: VehicleKind,
    ) -> Self {
        MissionRequest {
            start,
            direction,
            goal,
            clearance_m,
            ceiling_amsl_m,
            skeleton_alt_amsl_m: None,
            floor_amsl_m: None,
            aircraft: Aircraft::defaults(vehicle),
            frame: AltFrame::Relative,
            firmware: Firmware::Px4,
            end: EndAction::Loiter,
            loiter_radius_m: None,
            rtl_alt_above_home_m: None,
            lateral_margin_m: Self::DEFAULT_LATERAL_MARGIN_M,
            max_deviation_m: Self::DEFAULT_MAX_DEVIATION_M,
            planner: PlannerSettings::default(),
        }
    }

    /// Every number finite and in its range, and a frame the firmware flies.
    pub fn validate(&self) -> Result<(), RequestError> {
        let a = &self.aircraft;
        let at_least_zero = "a finite number of 0 or more";
        let above_zero = "a finite number above 0";
        let angle = "an angle above 0 and at most 89 degrees";
        let finite = "a finite number";
        let mut rules: Vec<(&'static str, f64, &'static str, bool)> = vec![
            (
                "clearance",
                self.clearance_m,
                at_least_zero,
                self.clearance_m >= 0.0,
            ),
            ("ceiling", self.ceiling_amsl_m, finite, true),
            (
                "lateral_margin",
                self.lateral_margin_m,
                at_least_zero,
                self.lateral_margin_m >= 0.0,
            ),
            (
                "max_deviation",
                self.max_deviation_m,
                at_least_zero,
                self.max_deviation_m >= 0.0,
            ),
            (
                "cruise_speed",
                a.cruise_speed_m_s,
                above_zero,
                a.cruise_speed_m_s > 0.0,
            ),
            (
                "max_climb",
                a.max_climb_deg,
                angle,
                a.max_climb_deg > 0.0 && a.max_climb_deg <= 89.0,
            ),
            (
                "max_descent",
                a.max_descent_deg,
                angle,
                a.max_descent_deg > 0.0 && a.max_descent_deg <= 89.0,
            ),
            (
                "takeoff_agl",
                a.takeoff_agl_m,
                at_least_zero,
                a.takeoff_agl_m >= 0.0,
            ),
            (
                "acceptance_radius",
                a.acceptance_radius_m,
                at_least_zero,
                a.acceptance_radius_m >= 0.0,
            ),
        ];
        // A fixed wing cannot turn on the spot; a multirotor may (radius 0).
        rules.push(match a.kind {
            VehicleKind::FixedWing => (
                "turn_radius",
                a.turn_radius_m,
                above_zero,
                a.turn_radius_m > 0.0,
            ),
            VehicleKind::Multirotor => (
                "turn_radius",
                a.turn_radius_m,
                at_least_zero,
                a.turn_radius_m >= 0.0,
            ),
        });
        for (key, v, need, ok) in [
            ("skeleton_alt", self.skeleton_alt_amsl_m, finite, true),
            ("floor", self.floor_amsl_m, finite, true),
            ("loiter_radius", self.loiter_radius_m, finite, true),
            (
                "rtl_alt",
                self.rtl_alt_above_home_m,
                at_least_zero,
                self.rtl_alt_above_home_m.is_none_or(|h| h >= 0.0),
            ),
            (
                "cell",
                self.planner.cell_m,
                above_zero,
                self.planner.cell_m.is_none_or(|c| c > 0.0),
            ),
        ] {
            if let Some(v) = v {
                rules.push((key, v, need, ok));
            }
        }
        for (key, value, need, ok) in rules {
            if !(value.is_finite() && ok) {
                return Err(RequestError::Invalid { key, value, need });
            }
        }
        if self.frame == AltFrame::Terrain && self.firmware == Firmware::Px4 {
            return Err(RequestError::TerrainFrameOnPx4);
        }
        Ok(())
    }
}

/// A request that cannot be planned as it stands. Keys are the spec's key names.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RequestError {
    #[error("{0} is required")]
    Missing(&'static str),
    #[error("{key} must be {need}, not {value}")]
    Invalid {
        key: &'static str,
        value: f64,
        need: &'static str,
    },
    #[error(
        "PX4 does not fly the terrain altitude frame (it rejects it with \
         MAV_MISSION_UNSUPPORTED_FRAME): use the relative or AMSL frame, or ArduPilot"
    )]
    TerrainFrameOnPx4,
}
