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
    /// Generations without a better global best after which a swarm stops; 0 runs
    /// every generation (the paper's fixed count).
    pub patience: Option<usize>,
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
        req.patience = match self.patience {
            Some(0) => None,
            Some(n) => Some(n),
            None => req.patience,
        };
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
    /// How far the inclusion fence keeps outside the corridor the check used (the
    /// lateral margin either side of the flight as flown): room for position error
    /// and for the overshoot of a turn back before the fence is breached.
    pub fence_margin_m: f64,
    /// A rally point every this much of the route, and one at the goal.
    pub rally_spacing_m: f64,
    /// No-fly polygons (outer rings, WGS84, not closed): the route keeps the lateral
    /// margin clear of them, and each goes into the fence as an exclusion polygon.
    pub no_fly: Vec<Vec<Wgs84>>,
    pub planner: PlannerSettings,
}

impl MissionRequest {
    pub const DEFAULT_LATERAL_MARGIN_M: f64 = 30.0;
    pub const DEFAULT_MAX_DEVIATION_M: f64 = 100.0;
    pub const DEFAULT_FENCE_MARGIN_M: f64 = 50.0;
    pub const DEFAULT_RALLY_SPACING_M: f64 = 5_000.0;
    /// Largest rally spacing: 1000 km, beyond any route a DEM holds.
    pub const MAX_RALLY_SPACING_M: f64 = 1_000_000.0;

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
            fence_margin_m: Self::DEFAULT_FENCE_MARGIN_M,
            rally_spacing_m: Self::DEFAULT_RALLY_SPACING_M,
            no_fly: Vec::new(),
            planner: PlannerSettings::default(),
        }
    }

    /// Lowest and highest altitude AMSL a request may name (ceiling, skeleton altitude,
    /// floor): below the Dead Sea shore and above any small UAV's ceiling is a typo.
    pub const ALT_RANGE_AMSL_M: (f64, f64) = (-500.0, 20_000.0);
    /// Largest distance setting (clearance, margins, radii, take-off height), metres.
    pub const MAX_DISTANCE_M: f64 = 10_000.0;
    /// Largest waypoint acceptance radius: beyond a few hundred metres the autopilot
    /// counts a waypoint reached long before it, so the legs the check sees are not
    /// the ones flown.
    pub const MAX_ACCEPTANCE_RADIUS_M: f64 = 500.0;
    pub const MAX_CRUISE_SPEED_M_S: f64 = 150.0;
    /// Below walking pace no aircraft holds a route (and flight times become absurd:
    /// a speed of 5e-324 m/s, which is above zero, made the summary's time infinite).
    pub const MIN_CRUISE_SPEED_M_S: f64 = 0.5;
    /// Planner sizes: beyond these the work runs for hours or the memory runs out.
    pub const MAX_CANDIDATES: usize = 1_000;
    pub const MAX_PARTICLES: usize = 1_000;
    pub const MAX_GENERATIONS: usize = 10_000;
    pub const MAX_ORDER: usize = 20;
    /// Fitness evaluations of the swarm in all (particles x generations x candidates
    /// optimized); the defaults use 900.
    pub const MAX_SWARM_EVALUATIONS: usize = 1_000_000;

    /// Every number finite and in its range, the radii ones the vehicle can fly, the
    /// planner's sizes within their limits, and a frame the firmware flies.
    pub fn validate(&self) -> Result<(), RequestError> {
        let a = &self.aircraft;
        let (alt_lo, alt_hi) = Self::ALT_RANGE_AMSL_M;
        let max_d = Self::MAX_DISTANCE_M;
        let distance = "a distance of 0 to 10000 m";
        let above_zero = "a distance above 0 and at most 10000 m";
        let angle = "an angle above 0 and at most 89 degrees";
        let altitude = "an altitude of -500 to 20000 m AMSL";
        let dist = |v: f64| (0.0..=max_d).contains(&v);
        let alt = |v: f64| (alt_lo..=alt_hi).contains(&v);
        let mut rules: Vec<(&'static str, f64, &'static str, bool)> = vec![
            (
                "clearance",
                self.clearance_m,
                distance,
                dist(self.clearance_m),
            ),
            (
                "ceiling",
                self.ceiling_amsl_m,
                altitude,
                alt(self.ceiling_amsl_m),
            ),
            (
                "lateral_margin",
                self.lateral_margin_m,
                distance,
                dist(self.lateral_margin_m),
            ),
            (
                "max_deviation",
                self.max_deviation_m,
                distance,
                dist(self.max_deviation_m),
            ),
            (
                "fence_margin",
                self.fence_margin_m,
                distance,
                dist(self.fence_margin_m),
            ),
            (
                "rally_spacing",
                self.rally_spacing_m / 1000.0,
                "a distance above 0 and at most 1000 km",
                self.rally_spacing_m > 0.0 && self.rally_spacing_m <= Self::MAX_RALLY_SPACING_M,
            ),
            (
                "cruise_speed",
                a.cruise_speed_m_s,
                "a speed of 0.5 to 150 m/s",
                (Self::MIN_CRUISE_SPEED_M_S..=Self::MAX_CRUISE_SPEED_M_S)
                    .contains(&a.cruise_speed_m_s),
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
                distance,
                dist(a.takeoff_agl_m),
            ),
            (
                "acceptance_radius",
                a.acceptance_radius_m,
                "a distance of 0 to 500 m",
                (0.0..=Self::MAX_ACCEPTANCE_RADIUS_M).contains(&a.acceptance_radius_m),
            ),
        ];
        // A fixed wing cannot turn on the spot; a multirotor may (radius 0).
        rules.push(match a.kind {
            VehicleKind::FixedWing => (
                "turn_radius",
                a.turn_radius_m,
                "a distance above 0 and at most 10000 m (a fixed wing cannot turn on the spot)",
                a.turn_radius_m > 0.0 && a.turn_radius_m <= max_d,
            ),
            VehicleKind::Multirotor => (
                "turn_radius",
                a.turn_radius_m,
                distance,
                dist(a.turn_radius_m),
            ),
        });
        for (key, v, need, ok) in [
            (
                "skeleton_alt",
                self.skeleton_alt_amsl_m,
                altitude,
                self.skeleton_alt_amsl_m.is_none_or(alt),
            ),
            (
                "floor",
                self.floor_amsl_m,
                altitude,
                self.floor_amsl_m.is_none_or(alt),
            ),
            (
                "rtl_alt",
                self.rtl_alt_above_home_m,
                "a height of 0 to 10000 m above home",
                self.rtl_alt_above_home_m.is_none_or(dist),
            ),
            (
                "cell",
                self.planner.cell_m,
                above_zero,
                self.planner.cell_m.is_none_or(|c| c > 0.0 && c <= max_d),
            ),
            (
                "q",
                self.planner.q,
                "a probability of 0 to 1",
                self.planner.q.is_none_or(|q| (0.0..=1.0).contains(&q)),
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
        self.validate_loiter()?;
        self.validate_sizes()?;
        self.validate_no_fly()?;
        if self.frame == AltFrame::Terrain && self.firmware == Firmware::Px4 {
            return Err(RequestError::TerrainFrameOnPx4);
        }
        Ok(())
    }

    /// The loiter circle the mission writes is the one the vehicle flies: a fixed wing
    /// cannot circle tighter than its turn radius (the firmware would fly a wider
    /// circle than the one checked; 0 stays allowed, it says "at the turn radius" and
    /// is checked as that), and a negative radius is the firmware's way of
    /// saying counter-clockwise, which mavplan does not write.
    fn validate_loiter(&self) -> Result<(), RequestError> {
        let Some(r) = self.loiter_radius_m else {
            return Ok(());
        };
        let a = &self.aircraft;
        let need = if !r.is_finite() || r > Self::MAX_DISTANCE_M {
            Some("a distance of at most 10000 m")
        } else if r < 0.0 {
            Some(
                "0 or more (a negative radius means a counter-clockwise circle to \
                 PX4 and ArduPilot; mavplan writes clockwise circles)",
            )
        } else if a.kind == VehicleKind::FixedWing && r > 0.0 && r < a.turn_radius_m {
            return Err(RequestError::LoiterTighterThanTurn {
                loiter_radius_m: r,
                turn_radius_m: a.turn_radius_m,
            });
        } else {
            None
        };
        match need {
            Some(need) => Err(RequestError::Invalid {
                key: "loiter_radius",
                value: r,
                need,
            }),
            None => Ok(()),
        }
    }

    /// No-fly polygons of at least three vertices, together few enough that the fence
    /// keeps room for an inclusion polygon of eight vertices within the autopilots'
    /// fence budget ([`crate::mission::fence_plan::MAX_FENCE_ITEMS`]), and neither the
    /// start nor the goal inside one.
    fn validate_no_fly(&self) -> Result<(), RequestError> {
        use crate::mission::fence_plan::{MAX_FENCE_ITEMS, inside};
        let total: usize = self.no_fly.iter().map(Vec::len).sum();
        if let Some(i) = self.no_fly.iter().position(|p| p.len() < 3) {
            return Err(RequestError::NoFly(format!(
                "polygon {i} has {} vertices (a polygon needs 3)",
                self.no_fly[i].len()
            )));
        }
        if total + 8 > MAX_FENCE_ITEMS {
            return Err(RequestError::NoFly(format!(
                "{total} vertices in all; the fence both autopilots store holds \
                 {MAX_FENCE_ITEMS} items, and the inclusion polygon needs 8 of them: simplify \
                 the polygons to {} vertices in all",
                MAX_FENCE_ITEMS - 8
            )));
        }
        for (i, poly) in self.no_fly.iter().enumerate() {
            // Degrees are fine for "is it inside" at this scale.
            let ring: Vec<[f64; 2]> = poly.iter().map(|p| [p.lon_deg, p.lat_deg]).collect();
            for (what, p) in [("start", self.start), ("goal", self.goal)] {
                if inside(&ring, [p.lon_deg, p.lat_deg]) {
                    return Err(RequestError::NoFly(format!(
                        "the {what} {p} is inside no-fly polygon {i}"
                    )));
                }
            }
        }
        Ok(())
    }

    /// The planner's sizes, each within its stated limit, and their product (the
    /// swarm's work) too.
    fn validate_sizes(&self) -> Result<(), RequestError> {
        let p = &self.planner;
        let sizes = [
            ("candidates", p.candidates, 1, Self::MAX_CANDIDATES),
            ("optimize_best", p.optimize_best, 1, Self::MAX_CANDIDATES),
            ("particles", p.particles, 1, Self::MAX_PARTICLES),
            ("generations", p.generations, 1, Self::MAX_GENERATIONS),
            ("patience", p.patience, 0, Self::MAX_GENERATIONS),
            ("order", p.order, 2, Self::MAX_ORDER),
        ];
        for (key, v, min, max) in sizes {
            if let Some(v) = v
                && !(min..=max).contains(&v)
            {
                return Err(RequestError::TooLarge {
                    key,
                    value: v,
                    min,
                    max,
                });
            }
        }
        let defaults = PlanRequest::new([0.0; 2], [0.0; 2], [0.0; 2], None, 0.0, 0.0, 0.0, 1.0);
        let work = p.particles.unwrap_or(defaults.particles)
            * p.generations.unwrap_or(defaults.generations)
            * p.optimize_best.unwrap_or(defaults.optimize_best);
        if work > Self::MAX_SWARM_EVALUATIONS {
            return Err(RequestError::TooMuchWork {
                evaluations: work,
                max: Self::MAX_SWARM_EVALUATIONS,
            });
        }
        Ok(())
    }
}

/// A request that cannot be planned as it stands. Keys are the spec's key names.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RequestError {
    #[error("{0} is required")]
    Missing(&'static str),
    #[error("{key} must be {need}, not {}", crate::formats::show_num(*.value))]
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
    #[error(
        "loiter_radius {loiter_radius_m} m is tighter than the turn radius {turn_radius_m} m: \
         a fixed wing flies a circle at least that wide, so the circle checked would not be the \
         one flown; give loiter_radius >= {turn_radius_m} m"
    )]
    LoiterTighterThanTurn {
        loiter_radius_m: f64,
        turn_radius_m: f64,
    },
    #[error("no_fly: {0}")]
    NoFly(String),
    #[error("{key} must be {min} to {max}, not {value}")]
    TooLarge {
        key: &'static str,
        value: usize,
        min: usize,
        max: usize,
    },
    #[error(
        "particles x generations x optimize_best = {evaluations} fitness evaluations, more \
         than the {max} allowed (hours of work): lower one of them"
    )]
    TooMuchWork { evaluations: usize, max: usize },
}
