//! Fuzzing the mission readers and the check with proptest (stable toolchain, runs in
//! seconds, so it stays in CI; raise PROPTEST_CASES for a long run, see
//! docs/reliability.md).
//!
//! Two properties, over valid files of every format that are then mutated (a number
//! replaced by a hostile one: NaN, infinities, 1e308, 3.5e38 beyond f32, subnormals;
//! bytes cut or inserted):
//! 1. No reader panics: each returns a mission or an error.
//! 2. No false PASS: when a mutated file is read and the check passes it, every
//!    positional item's altitude is a finite number above the flat ground it stands
//!    over, and at least the clearance above it from the first item that has the
//!    clearance on (the climb-out before it only has to stay off the ground). This is
//!    held against the ground itself (a 500 m plain), not against anything the check
//!    computes.

use mavplan::Wgs84;
use mavplan::formats::{self, Format};
use mavplan::mission::check::CheckLimits;
use mavplan::mission::mission_check::check_mission;
use mavplan::mission::{Aircraft, AltFrame, Firmware, Home, Mission, MissionItem, VehicleKind};
use mavplan::mission::{cmd, mav_type};
use mavplan::terrain::{ElevationGrid, LocalFrame};
use proptest::prelude::*;
use std::sync::OnceLock;

const PLAIN_M: f64 = 500.0;
const CLEARANCE_M: f64 = 100.0;
const N: usize = 200;
const CELL_M: f64 = 30.0;

fn frame() -> LocalFrame {
    LocalFrame::utm_for(Wgs84::new(46.9, -121.8).unwrap()).unwrap()
}

/// The plain, with its north-west corner 6 km west and north of (46.9, -121.8).
fn plain(f: &LocalFrame) -> ElevationGrid {
    let (x, y) = f.to_local(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
    ElevationGrid::new(
        x - 3000.0,
        y + 3000.0,
        CELL_M,
        N,
        N,
        vec![PLAIN_M as f32; N * N],
    )
}

/// A mission that passes: home on the plain, a takeoff and three waypoints 200 m
/// above home, one AMSL waypoint and a loiter.
fn base(firmware: Firmware) -> Mission {
    let mut m = Mission::new(firmware, mav_type::QUADROTOR);
    m.home = Some(Home::new(46.9, -121.8, PLAIN_M));
    let rel = |c, lat, lon, alt| MissionItem::nav(c, lat, lon, alt, AltFrame::Relative, [0.0; 4]);
    m.items.push(rel(cmd::NAV_TAKEOFF, 46.9, -121.8, 200.0));
    m.items
        .push(rel(cmd::NAV_WAYPOINT, 46.905, -121.795, 200.0));
    m.items.push(MissionItem::nav(
        cmd::NAV_WAYPOINT,
        46.91,
        -121.79,
        750.0,
        AltFrame::Amsl,
        [0.0; 4],
    ));
    m.items
        .push(rel(cmd::NAV_WAYPOINT, 46.905, -121.785, 220.0));
    m.items
        .push(rel(cmd::NAV_LOITER_UNLIM, 46.9, -121.79, 200.0));
    m
}

const HOSTILE: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "Infinity",
    "1e308",
    "-1e308",
    "3.5e38",
    "-3.5e38",
    "1e39",
    "4e-320",
    "0",
    "-0",
    "-1",
    "99999999999",
    "1e9",
    "null",
    "\"x\"",
    "",
];

/// Where numbers start in `text`: byte offsets of a digit run (with sign and dot).
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let start = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.' || b[j] == b'e') {
                j += 1;
            }
            spans.push((start, j));
            i = j;
        } else {
            i += 1;
        }
    }
    spans
}

#[derive(Debug, Clone)]
enum Mutation {
    /// Replace the k-th number (modulo their count) with a hostile one.
    Number(usize, usize),
    /// Cut `len` bytes at a position (fraction of the text).
    Cut(f64, usize),
    /// Insert bytes at a position.
    Insert(f64, Vec<u8>),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), 0..HOSTILE.len()).prop_map(|(k, h)| Mutation::Number(k, h)),
        1 => (0.0..1.0f64, 1..20usize).prop_map(|(at, n)| Mutation::Cut(at, n)),
        1 => (0.0..1.0f64, proptest::collection::vec(any::<u8>(), 1..8))
            .prop_map(|(at, b)| Mutation::Insert(at, b)),
    ]
}

/// Apply mutations to the text; byte edits may leave invalid UTF-8, which is lossily
/// repaired, as a reader of a file would see it after the UTF-8 check.
fn mutate(text: &str, ms: &[Mutation]) -> String {
    let mut t = text.to_string();
    for m in ms {
        match m {
            Mutation::Number(k, h) => {
                let spans = number_spans(&t);
                if spans.is_empty() {
                    continue;
                }
                let (a, b) = spans[k % spans.len()];
                t.replace_range(a..b, HOSTILE[*h]);
            }
            Mutation::Cut(at, n) => {
                let mut bytes = t.into_bytes();
                let a = ((bytes.len() as f64 * at) as usize).min(bytes.len());
                let b = (a + n).min(bytes.len());
                bytes.drain(a..b);
                t = String::from_utf8_lossy(&bytes).into_owned();
            }
            Mutation::Insert(at, ins) => {
                let mut bytes = t.into_bytes();
                let a = ((bytes.len() as f64 * at) as usize).min(bytes.len());
                bytes.splice(a..a, ins.iter().copied());
                t = String::from_utf8_lossy(&bytes).into_owned();
            }
        }
    }
    t
}

const FORMATS: [Format; 4] = [
    Format::QgcPlan,
    Format::Waypoints,
    Format::GeoJson,
    Format::Kml,
];

/// Property 2 on one parsed mission: a PASS means every positional item is finite and
/// at least the clearance above the plain.
fn no_false_pass(m: &Mission, f: &LocalFrame, grid: &ElevationGrid) -> Result<(), TestCaseError> {
    let limits = CheckLimits {
        clearance_m: CLEARANCE_M,
        lateral_margin_m: 0.0,
        ceiling_amsl_m: None,
        max_climb_deg: None,
        max_descent_deg: None,
        step_m: CheckLimits::step_for(grid),
    };
    let a = Aircraft::defaults(VehicleKind::Multirotor);
    let Ok(report) = check_mission(m, grid, f, &limits, &a, 0.0) else {
        return Ok(()); // refused: never a PASS
    };
    if !report.ok() {
        return Ok(());
    }
    // The altitudes AMSL of the positional items, in flight order.
    let mut alts: Vec<(usize, f64)> = Vec::new();
    for (i, it) in m.items.iter().enumerate() {
        if !it.is_positional() {
            continue;
        }
        let amsl = match it.alt_frame() {
            Some(AltFrame::Amsl) => it.alt_m as f64,
            Some(AltFrame::Relative) => m.home.unwrap().alt_amsl_m + it.alt_m as f64,
            Some(AltFrame::Terrain) => PLAIN_M + it.alt_m as f64,
            None => continue,
        };
        alts.push((i, amsl));
    }
    // The rule of the whole-flight check (issue #11): every point of the flight is
    // above the ground; from the first one that has the clearance on (to the last one
    // that has it, when the mission ends on the ground), every one has the clearance.
    let high = |a: f64| a >= PLAIN_M + CLEARANCE_M - 0.01;
    let first = alts.iter().position(|&(_, a)| high(a));
    let lands = m
        .items
        .last()
        .is_some_and(|it| it.command == cmd::NAV_LAND || it.command == cmd::NAV_VTOL_LAND);
    let last = if lands {
        alts.iter().rposition(|&(_, a)| high(a))
    } else {
        Some(alts.len().saturating_sub(1))
    };
    prop_assert!(
        first.is_some() || alts.is_empty(),
        "PASS without the clearance: {m:?}"
    );
    for (j, &(i, amsl)) in alts.iter().enumerate() {
        prop_assert!(
            amsl.is_finite() && amsl >= PLAIN_M - 0.01,
            "PASS for item {i} at {amsl} m AMSL, below the {PLAIN_M} m plain: {m:?}"
        );
        let held = first.is_some_and(|f| j >= f) && last.is_some_and(|l| j <= l);
        prop_assert!(
            !held || high(amsl),
            "PASS for item {i} at {amsl} m AMSL over a {PLAIN_M} m plain: {m:?}"
        );
    }
    Ok(())
}

/// The valid file each mutation starts from, rendered once per format and firmware.
fn base_text(format: usize, px4: bool) -> &'static str {
    static TEXTS: OnceLock<Vec<String>> = OnceLock::new();
    let texts = TEXTS.get_or_init(|| {
        FORMATS
            .iter()
            .flat_map(|f| {
                [Firmware::ArduPilot, Firmware::Px4].map(|fw| f.render(&base(fw)).unwrap())
            })
            .collect()
    });
    &texts[2 * format + usize::from(px4)]
}

thread_local! {
    /// The frame (an OSR transformation, dear to make) and the plain, made once per
    /// test thread: a case costs the read and the check, not their set-up.
    static GROUND: (LocalFrame, ElevationGrid) = {
        let f = frame();
        let g = plain(&f);
        (f, g)
    };
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(300)
}

/// Property 1 alone, for one reader: a mutated file of its format is read or refused,
/// never a panic. Cheap per case, so that the long runs reach millions of cases per
/// reader (docs/reliability.md).
fn reader_survives(format: usize, px4: bool, ms: &[Mutation]) {
    let firmware = if px4 {
        Firmware::Px4
    } else {
        Firmware::ArduPilot
    };
    let bad = mutate(base_text(format, px4), ms);
    let _ = FORMATS[format].parse(&bad, firmware);
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: cases(),
        ..ProptestConfig::default()
    })]

    #[test]
    fn readers_never_panic_and_check_never_passes_a_bad_number(
        fmt in 0..4usize,
        px4 in any::<bool>(),
        ms in proptest::collection::vec(mutation(), 1..4),
    ) {
        let firmware = if px4 { Firmware::Px4 } else { Firmware::ArduPilot };
        let format = FORMATS[fmt];
        let bad = mutate(base_text(fmt, px4), &ms);
        if let Ok(m) = format.parse(&bad, firmware) {
            GROUND.with(|(f, g)| no_false_pass(&m, f, g))?;
        }
    }

    #[test]
    fn mutated_plan_files_never_panic_the_reader(
        px4 in any::<bool>(),
        ms in proptest::collection::vec(mutation(), 1..4),
    ) {
        reader_survives(0, px4, &ms);
    }

    #[test]
    fn mutated_waypoints_files_never_panic_the_reader(
        px4 in any::<bool>(),
        ms in proptest::collection::vec(mutation(), 1..4),
    ) {
        reader_survives(1, px4, &ms);
    }

    #[test]
    fn mutated_geojson_files_never_panic_the_reader(
        px4 in any::<bool>(),
        ms in proptest::collection::vec(mutation(), 1..4),
    ) {
        reader_survives(2, px4, &ms);
    }

    #[test]
    fn mutated_kml_files_never_panic_the_reader(
        px4 in any::<bool>(),
        ms in proptest::collection::vec(mutation(), 1..4),
    ) {
        reader_survives(3, px4, &ms);
    }

    #[test]
    fn arbitrary_text_never_panics_a_reader(text in ".{0,400}", fmt in 0..4usize) {
        let _ = FORMATS[fmt].parse(&text, Firmware::ArduPilot);
    }
}

#[test]
fn the_base_mission_passes_in_every_format() {
    // Property 2 would hold trivially if the base mission never passed.
    let f = frame();
    let grid = plain(&f);
    for format in FORMATS {
        let m = format
            .parse(&format.render(&base(Firmware::Px4)).unwrap(), Firmware::Px4)
            .unwrap();
        let limits = CheckLimits {
            clearance_m: CLEARANCE_M,
            lateral_margin_m: 0.0,
            ceiling_amsl_m: None,
            max_climb_deg: None,
            max_descent_deg: None,
            step_m: CheckLimits::step_for(&grid),
        };
        let a = Aircraft::defaults(VehicleKind::Multirotor);
        let r = check_mission(&m, &grid, &f, &limits, &a, 0.0).unwrap();
        assert!(r.ok(), "{format:?}: {:?}", r.problems);
    }
    // And a mission 1e308 m up is refused by every reader, not passed.
    let mut m = base(Firmware::ArduPilot);
    m.items[1].alt_m = f32::INFINITY;
    for format in FORMATS {
        if let Ok(text) = format.render(&m) {
            assert!(
                format.parse(&text, Firmware::ArduPilot).is_err(),
                "{format:?}"
            );
        }
    }
    let _ = formats::DEFAULT_FIRMWARE;
}
