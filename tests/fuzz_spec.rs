//! Fuzzing the TOML mission spec reader and the request it becomes (issue #12 item 6),
//! with proptest on the stable toolchain.
//!
//! Every shipped spec is mutated (a value replaced by a hostile one: NaN, infinities,
//! huge and tiny numbers, negative radii, strings where numbers go, bytes cut or
//! inserted) and taken through the same steps as `mavplan plan` before it opens the
//! DEM: parse, merge into a job, validate. Properties:
//! 1. Nothing panics: each step answers or refuses.
//! 2. A request that validates holds only finite numbers, in the ranges the planner
//!    and the check need (held against the definitions here, not against what the
//!    validation computes).
//!
//! CI runs a few hundred cases; a long run is
//! `PROPTEST_CASES=10000000 cargo test --release --test fuzz_spec` (docs/reliability.md).

use std::path::Path;

use mavplan::cli::spec::{PlanOptions, job_from, parse_spec};
use proptest::prelude::*;

const SPECS: &[&str] = &[
    include_str!("../missions/rainier.toml"),
    include_str!("../missions/everest.toml"),
    include_str!("../missions/tujunga.toml"),
    include_str!("../missions/exploradores.toml"),
    include_str!("../missions/christmas.toml"),
];

const HOSTILE: &[&str] = &[
    "nan",
    "+inf",
    "-inf",
    "1e308",
    "-1e308",
    "0.0",
    "-0.0",
    "-1.0",
    "5e-324",
    "1e9",
    "-400.0",
    "18446744073709551616",
    "-9223372036854775809",
    "0",
    "\"\"",
    "\"nan,nan\"",
    "\"91,0\"",
    "\"0,181\"",
    "\"1e400,1\"",
    "true",
    "[]",
    "{}",
];

#[derive(Debug, Clone)]
enum Mutation {
    /// Replace the value of the k-th `key = value` line.
    Value(usize, usize),
    /// Cut the byte range [a, a + len) (on char boundaries).
    Cut(usize, usize),
    /// Insert a string at a byte position.
    Insert(usize, String),
    /// Append a line.
    Line(String),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        6 => (any::<usize>(), 0..HOSTILE.len()).prop_map(|(k, h)| Mutation::Value(k, h)),
        1 => (any::<usize>(), 0usize..40).prop_map(|(a, n)| Mutation::Cut(a, n)),
        1 => (any::<usize>(), "[=\"\\[\\]{},.#\n a-z0-9]{0,8}").prop_map(|(a, t)| Mutation::Insert(a, t)),
        2 => (
            prop::sample::select(vec![
                "particles", "generations", "patience", "candidates", "optimize_best", "order",
                "cell", "floor", "skeleton_alt", "loiter_radius", "acceptance_radius",
                "takeoff_agl", "bank_angle", "cruise_speed", "max_climb", "max_descent",
                "lateral_margin", "max_deviation", "turn_radius", "seed", "weights",
            ]),
            0..HOSTILE.len(),
        )
            .prop_map(|(k, h)| Mutation::Line(format!("\n{k} = {}\n", HOSTILE[h]))),
    ]
}

fn floor_char(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(text: &str, m: &Mutation) -> String {
    match m {
        Mutation::Value(k, h) => {
            let lines: Vec<&str> = text.lines().collect();
            let keyed: Vec<usize> = (0..lines.len())
                .filter(|&i| !lines[i].trim_start().starts_with('#') && lines[i].contains(" = "))
                .collect();
            let i = keyed[k % keyed.len()];
            let key = lines[i].split(" = ").next().unwrap();
            let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            out[i] = format!("{key} = {}", HOSTILE[*h]);
            out.join("\n")
        }
        Mutation::Cut(a, n) => {
            let a = floor_char(text, a % text.len().max(1));
            let b = floor_char(text, a + n);
            format!("{}{}", &text[..a], &text[b..])
        }
        Mutation::Insert(a, t) => {
            let a = floor_char(text, a % text.len().max(1));
            format!("{}{t}{}", &text[..a], &text[a..])
        }
        Mutation::Line(l) => format!("{text}{l}"),
    }
}

fn finite_in(v: f64, lo: f64, hi: f64) -> bool {
    v.is_finite() && v >= lo && v <= hi
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(400),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn spec_reader_and_validation_never_pass_a_bad_number(
        which in 0..SPECS.len(),
        muts in prop::collection::vec(mutation(), 1..4),
    ) {
        let mut text = SPECS[which].to_string();
        for m in &muts {
            text = apply(&text, m);
        }
        let Ok(spec) = parse_spec(&text, Path::new("missions/fuzz.toml")) else {
            return Ok(());
        };
        let Ok(job) = job_from(spec, PlanOptions::default()) else {
            return Ok(());
        };
        let r = job.request;
        if r.validate().is_err() {
            return Ok(());
        }
        for p in [r.start, r.direction, r.goal] {
            prop_assert!(finite_in(p.lat_deg, -90.0, 90.0) && finite_in(p.lon_deg, -180.0, 180.0), "{p:?}");
        }
        prop_assert!(finite_in(r.clearance_m, 0.0, 1e5), "clearance {}", r.clearance_m);
        prop_assert!(finite_in(r.ceiling_amsl_m, -1e3, 1e5), "ceiling {}", r.ceiling_amsl_m);
        let a = &r.aircraft;
        prop_assert!(finite_in(a.turn_radius_m, 0.0, 1e5), "turn radius {}", a.turn_radius_m);
        prop_assert!(finite_in(a.cruise_speed_m_s, 0.5, 1e3), "speed {}", a.cruise_speed_m_s);
        prop_assert!(a.max_climb_deg > 0.0 && a.max_climb_deg <= 90.0, "climb {}", a.max_climb_deg);
        prop_assert!(a.max_descent_deg > 0.0 && a.max_descent_deg <= 90.0, "descent {}", a.max_descent_deg);
        prop_assert!(finite_in(a.takeoff_agl_m, 0.0, 1e5), "takeoff {}", a.takeoff_agl_m);
        prop_assert!(finite_in(a.acceptance_radius_m, 0.0, 1e5), "acceptance {}", a.acceptance_radius_m);
        prop_assert!(finite_in(r.lateral_margin_m, 0.0, 1e5), "margin {}", r.lateral_margin_m);
        prop_assert!(finite_in(r.max_deviation_m, 0.0, 1e6), "deviation {}", r.max_deviation_m);
        for v in [r.skeleton_alt_amsl_m, r.floor_amsl_m, r.loiter_radius_m].into_iter().flatten() {
            prop_assert!(v.is_finite(), "{v}");
        }
        if let Some(c) = r.planner.cell_m {
            prop_assert!(c > 0.0 && c <= 1e5, "cell {c}");
        }
        if let Some((w4, w5)) = r.planner.weights {
            prop_assert!(w4.is_finite() && w5.is_finite(), "weights {w4} {w5}");
        }
        if let Some(q) = r.planner.q {
            prop_assert!(finite_in(q, 0.0, 1.0), "q {q}");
        }
    }
}
