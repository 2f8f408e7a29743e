//! The road generator against geometry computed here from the generated
//! polylines alone (three-point curvature, polygon turning number, segment
//! intersections) and the car's own parameters.
#![allow(clippy::unwrap_used)]

use std::f64::consts::{PI, TAU};

use testbed::roads::{generate, CurvatureProfile, RoadGenConfig, RoadKind, SpeedKind};
use testbed::scenario::{Scale, Scenario};
use vehicle_models::VehicleParams;

const SCALES: [Scale; 2] = [Scale::Tenth, Scale::Full];
const KINDS: [RoadKind; 3] = [RoadKind::Open, RoadKind::Loop, RoadKind::FigureEight];

/// Lane width (m) and the car's minimum turning radius L / tan(δmax) (m),
/// from the vehicle presets (f1tenth: 0.33 m / tan 0.4189; Ford Escort:
/// 2.39 m / tan 0.91).
fn lane_and_turn(scale: Scale) -> (f64, f64) {
    let (lw, p) = match scale {
        Scale::Tenth => (0.8, VehicleParams::f1tenth()),
        Scale::Full => (3.6, VehicleParams::ford_escort()),
    };
    (lw, (p.l_f + p.l_r) / p.steer_max.tan())
}

fn cfg(scale: Scale, kind: RoadKind) -> RoadGenConfig {
    RoadGenConfig {
        kind: Some(kind),
        ..RoadGenConfig::new(scale)
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Signed curvature of the circle through three points, 1/m.
fn menger(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    2.0 * cross / (dist(a, b) * dist(b, c) * dist(a, c))
}

/// Three-point curvature at every vertex (wrapping when closed; the two
/// end vertices of an open polyline are skipped).
fn vertex_curvature(p: &[[f64; 2]], closed: bool) -> Vec<(usize, f64)> {
    let n = p.len();
    if closed {
        (0..n)
            .map(|i| (i, menger(p[(i + n - 1) % n], p[i], p[(i + 1) % n])))
            .collect()
    } else {
        (1..n - 1)
            .map(|i| (i, menger(p[i - 1], p[i], p[i + 1])))
            .collect()
    }
}

/// Cumulative arc length of the vertices, m.
fn arc_lengths(p: &[[f64; 2]]) -> Vec<f64> {
    let mut s = vec![0.0];
    for w in p.windows(2) {
        s.push(s[s.len() - 1] + dist(w[0], w[1]));
    }
    s
}

/// Orientation of `c` against the line `a -> b`: +1 left, -1 right, 0 on
/// it (within 1e-9 of the segment's squared length).
fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> i32 {
    let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    let tol = 1e-9 * ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2));
    if cross > tol {
        1
    } else if cross < -tol {
        -1
    } else {
        0
    }
}

/// The proper crossings of non-adjacent segments of a polyline (each pair
/// of segments whose end points lie strictly on opposite sides of the
/// other), with the arc lengths of both branches and the point.
fn crossings(p: &[[f64; 2]], closed: bool) -> Vec<(f64, f64, [f64; 2])> {
    let n = p.len();
    let m = if closed { n } else { n - 1 };
    let seg = |i: usize| (p[i], p[(i + 1) % n]);
    let s = arc_lengths(p);
    let mut out = Vec::new();
    for i in 0..m {
        for j in i + 2..m {
            if closed && i == 0 && j == m - 1 {
                continue;
            }
            let ((a, b), (c, d)) = (seg(i), seg(j));
            if orient(a, b, c) * orient(a, b, d) >= 0 || orient(c, d, a) * orient(c, d, b) >= 0 {
                continue;
            }
            let r = [b[0] - a[0], b[1] - a[1]];
            let q = [d[0] - c[0], d[1] - c[1]];
            let w = [c[0] - a[0], c[1] - a[1]];
            let den = r[0] * q[1] - r[1] * q[0];
            let t = (w[0] * q[1] - w[1] * q[0]) / den;
            let u = (w[0] * r[1] - w[1] * r[0]) / den;
            let x = [a[0] + t * r[0], a[1] + t * r[1]];
            out.push((s[i] + t * dist(a, b), s[j] + u * dist(c, d), x));
        }
    }
    out
}

/// Sum of the exterior angles of a closed polygon / 2π (the turning number).
fn turning_number(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    let h = |i: usize| {
        let (a, b) = (p[i], p[(i + 1) % n]);
        (b[1] - a[1]).atan2(b[0] - a[0])
    };
    (0..n)
        .map(|i| vehicle_models::path::wrap_angle(h((i + 1) % n) - h(i)))
        .sum::<f64>()
        / TAU
}

fn knots(sc_file: &testbed::scenario::ScenarioFile) -> Vec<[f64; 2]> {
    match sc_file {
        testbed::scenario::ScenarioFile::Road(r) => r.curvature.clone().unwrap(),
        _ => panic!("a generated road is a road file"),
    }
}

#[test]
fn curvature_follows_the_clothoid_table_and_is_continuous() {
    for scale in SCALES {
        for kind in KINDS {
            for seed in 0..4 {
                let g = generate(seed, &cfg(scale, kind)).unwrap();
                let sc = &g.scenario;
                let prof = CurvatureProfile::new(knots(&g.file)).unwrap();
                let kmax = prof.max_abs_curvature();
                let p = &sc.centerline;
                let s = arc_lengths(p);
                let spacing = s[s.len() - 1] / (p.len() - 1) as f64;
                // Largest clothoid sharpness |dκ/ds| of the table.
                let sharp = prof
                    .knots()
                    .windows(2)
                    .map(|w| ((w[1][1] - w[0][1]) / (w[1][0] - w[0][0])).abs())
                    .fold(0.0, f64::max);
                let kv = vertex_curvature(p, sc.closed);
                for &(i, k) in &kv {
                    // Three-point curvature against the design at the same
                    // arc length (the vertices are uniform in arc length).
                    let want = prof.curvature_at(
                        i as f64 * prof.length()
                            / (p.len() as f64 - if sc.closed { 0.0 } else { 1.0 }),
                    );
                    let tol = 2.0 * sharp * spacing + 0.01 * kmax;
                    assert!(
                        (k - want).abs() <= tol,
                        "{}: vertex {i}: curvature {k} vs design {want} (tol {tol})",
                        sc.name
                    );
                }
                // Continuity: consecutive vertices differ by at most the
                // sharpest clothoid over one spacing (no curvature steps).
                for w in kv.windows(2) {
                    let jump = (w[1].1 - w[0].1).abs();
                    assert!(
                        jump <= 1.5 * sharp * spacing + 0.005 * kmax,
                        "{}: curvature jumps by {jump} 1/m at vertex {}",
                        sc.name,
                        w[1].0
                    );
                }
            }
        }
    }
}

#[test]
fn the_continuity_check_detects_a_curvature_step() {
    // The built-in curve joins its arc to the straights without clothoids:
    // the same check as above must see the step of 1/R.
    let sc = Scenario::builtin("curve", Scale::Tenth).unwrap();
    let kv = vertex_curvature(&sc.centerline, false);
    let worst = kv
        .windows(2)
        .map(|w| (w[1].1 - w[0].1).abs())
        .fold(0.0, f64::max);
    assert!(worst > 0.3 / 5.0, "step of 1/5 1/m not seen: {worst}");
}

#[test]
fn radii_stay_within_the_bounds_of_the_car() {
    for scale in SCALES {
        let (lw, r_turn) = lane_and_turn(scale);
        let lo = 1.5 * r_turn;
        let mut tightest = f64::INFINITY;
        for seed in 0..30 {
            let g = generate(seed, &RoadGenConfig::new(scale)).unwrap();
            let sc = &g.scenario;
            let path = sc.path().unwrap();
            let n = (path.length() / (lw / 8.0)).ceil() as usize;
            let kmax = (0..=n)
                .map(|i| {
                    path.sample(path.length() * i as f64 / n as f64)
                        .curvature
                        .abs()
                })
                .fold(0.0, f64::max);
            assert!(
                1.0 / kmax >= 0.99 * lo,
                "{}: radius {} below 1.5 x the turning radius {r_turn}",
                sc.name,
                1.0 / kmax
            );
            // The gentlest arc is at most 40 lane widths (straights aside).
            let prof = CurvatureProfile::new(knots(&g.file)).unwrap();
            for k in prof.knots() {
                assert!(k[1] == 0.0 || 1.0 / k[1].abs() <= 40.0 * lw * 1.0001);
            }
            tightest = tightest.min(1.0 / kmax);
        }
        // The lower bound is actually used.
        assert!(tightest < 1.3 * lo, "{scale:?}: tightest radius {tightest}");
    }
}

#[test]
fn closed_tracks_close_with_one_turn_and_figure_eights_cross_once() {
    for scale in SCALES {
        for seed in 0..5 {
            for kind in KINDS {
                let g = generate(seed, &cfg(scale, kind)).unwrap();
                let sc = &g.scenario;
                let p = &sc.centerline;
                let x = crossings(p, sc.closed);
                match kind {
                    RoadKind::Open => {
                        assert!(!sc.closed);
                        assert!(x.is_empty(), "{}: open road crosses itself", sc.name);
                    }
                    RoadKind::Loop | RoadKind::FigureEight => {
                        assert!(sc.closed);
                        // The closing segment is one spacing long, and the
                        // heading turns across the seam as at its neighbours.
                        let s = arc_lengths(p);
                        let spacing = s[s.len() - 1] / (p.len() - 1) as f64;
                        let gap = dist(p[p.len() - 1], p[0]);
                        assert!(
                            (gap - spacing).abs() <= 0.01 * spacing,
                            "{}: closing segment {gap} vs spacing {spacing}",
                            sc.name
                        );
                        let tn = turning_number(p);
                        if kind == RoadKind::Loop {
                            assert!((tn.abs() - 1.0).abs() < 1e-9, "{}: {tn}", sc.name);
                            assert!(x.is_empty(), "{}: loop crosses itself", sc.name);
                        } else {
                            assert!(tn.abs() < 1e-9, "{}: turning number {tn}", sc.name);
                            assert_eq!(x.len(), 1, "{}: {} crossings", sc.name, x.len());
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn roads_are_reproducible_by_seed_and_differ_between_seeds() {
    for scale in SCALES {
        let c = RoadGenConfig::new(scale);
        let roads: Vec<_> = (100..112).map(|s| generate(s, &c).unwrap()).collect();
        for (i, r) in roads.iter().enumerate() {
            let again = generate(100 + i as u64, &c).unwrap();
            assert_eq!(&again, r);
            assert_eq!(
                again.file.to_toml_string().unwrap(),
                r.file.to_toml_string().unwrap()
            );
            for q in &roads[..i] {
                assert_ne!(q.scenario.centerline, r.scenario.centerline);
            }
        }
        // Every kind and speed profile shows up in a few dozen seeds.
        let many: Vec<_> = (0..40).map(|s| generate(s, &c).unwrap()).collect();
        for k in KINDS {
            assert!(many.iter().any(|r| r.kind == k), "{k} never drawn");
        }
        for k in SpeedKind::ALL {
            assert!(many.iter().any(|r| r.speed_kind == *k), "{k} never drawn");
        }
    }
}

#[test]
fn the_toml_file_rebuilds_the_same_scenario() {
    for kind in KINDS {
        let g = generate(3, &cfg(Scale::Full, kind)).unwrap();
        let text = g.file.to_toml_string().unwrap();
        let back = testbed::scenario::ScenarioFile::from_toml_str(&text).unwrap();
        assert_eq!(back, g.file);
        assert_eq!(back.build(Scale::Tenth).unwrap(), g.scenario); // its own scale
    }
}

#[test]
fn projection_with_a_hint_keeps_the_branch_at_the_crossing() {
    for scale in SCALES {
        let g = generate(11, &cfg(scale, RoadKind::FigureEight)).unwrap();
        let sc = &g.scenario;
        let x = crossings(&sc.centerline, true);
        assert_eq!(x.len(), 1);
        let (s1, s2, at) = x[0];
        let path = sc.path().unwrap();
        for s in [s1, s2] {
            let heading = path.sample(s).heading;
            // Coming along this branch, 0.3 lane widths before the crossing.
            let hint = s - 0.3 * sc.road.lane_width;
            let f = path.project(at[0], at[1], heading, Some(hint)).unwrap();
            let ds = (f.s - s).abs();
            assert!(
                ds < 0.02 * sc.road.lane_width,
                "{}: projected to s = {} instead of {s} (other branch {})",
                sc.name,
                f.s,
                if s == s1 { s2 } else { s1 }
            );
            assert!(
                f.e_psi.abs() < 0.05,
                "{}: heading error {}",
                sc.name,
                f.e_psi
            );
        }
        // The branches cross at an angle (not tangent).
        let a = path.sample(s1).heading - path.sample(s2).heading;
        assert!(vehicle_models::path::wrap_angle(a).abs() > PI / 4.0);
    }
}

/// A constant-speed road never asks for more steering rate than the plan
/// allows the planned profiles (`steer_rate_use` of the car's limit): on
/// every clothoid piece `v L |κ'| ≤ use δ̇_max (1 + L² κ²)` at the piece's
/// smaller |κ|. At full size the Ford Escort steers at 0.4 rad/s, so
/// clothoids into tight bends bind (seeds 1127 and 1191 asked for the full
/// limit at 3.4 m/s before this bound, and no controller could follow).
#[test]
fn constant_speeds_respect_the_steering_rate_in_clothoids() {
    use testbed::scenario::{ScenarioFile, SpeedSpec};
    for scale in SCALES {
        let car = match scale {
            Scale::Tenth => VehicleParams::f1tenth(),
            Scale::Full => VehicleParams::ford_escort(),
        };
        let cfg = RoadGenConfig {
            speed: Some(SpeedKind::Constant),
            ..RoadGenConfig::new(scale)
        };
        let l = car.l_f + car.l_r;
        let budget = cfg.plan.steer_rate_use * car.steer_rate_max;
        let mut binding = 0;
        for seed in (0..40).chain([1127, 1191]) {
            let g = generate(seed, &cfg).unwrap();
            let ScenarioFile::Road(spec) = &g.file else {
                panic!("a generated road is a road file")
            };
            let Some(SpeedSpec::Constant(v)) = spec.speed else {
                panic!("seed {seed}: not a constant speed")
            };
            let mut worst: f64 = 0.0;
            for w in knots(&g.file).windows(2) {
                let ds = w[1][0] - w[0][0];
                if ds <= 0.0 || w[1][1] == w[0][1] {
                    continue;
                }
                let dk = ((w[1][1] - w[0][1]) / ds).abs();
                let k = if w[0][1] * w[1][1] <= 0.0 {
                    0.0
                } else {
                    w[0][1].abs().min(w[1][1].abs())
                };
                worst = worst.max(v * l * dk / (budget * (1.0 + (l * k).powi(2))));
            }
            assert!(
                worst <= 1.0 + 1e-9,
                "{scale:?} seed {seed}: {worst:.3} of the rate budget at {v} m/s"
            );
            if worst > 0.9 {
                binding += 1;
            }
        }
        if scale == Scale::Full {
            assert!(
                binding > 0,
                "the bound never binds at full size: the test checks nothing"
            );
        }
    }
}
