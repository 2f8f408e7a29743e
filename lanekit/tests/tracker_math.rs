//! The lane filter's geometry and motion model against independent truth:
//! circles (closed form), the Fresnel integrals (their power series), finite
//! differences of the distance, and exact car motion on circular roads.
#![allow(clippy::unwrap_used)]

use lanekit::arc::LaneArc;
use lanekit::tracker::{
    Clothoid, FilterConfig, LaneFilter, LaneState, Motion, Odometry, StateMatrix, StateVector,
};

/// Fresnel integrals `∫₀ᵗ cos(π σ²/2) dσ`, `∫₀ᵗ sin(π σ²/2) dσ` by their
/// power series (converge for all t; accurate for |t| < 3 in f64).
fn fresnel(t: f64) -> (f64, f64) {
    let z = std::f64::consts::FRAC_PI_2 * t * t;
    let (mut c, mut s) = (0.0, 0.0);
    // cos z = Σ (−1)^n z^{2n}/(2n)!, integrated: t Σ (−1)^n z^{2n} / ((2n)! (4n+1))
    let mut term = 1.0; // z^k / k!
    for k in 0..80 {
        let sign = if (k / 2) % 2 == 0 { 1.0 } else { -1.0 };
        if k % 2 == 0 {
            c += sign * term / (2 * k + 1) as f64;
        } else {
            s += sign * term / (2 * k + 1) as f64;
        }
        term *= z / (k + 1) as f64;
    }
    (t * c, t * s)
}

#[test]
fn a_pure_clothoid_is_the_fresnel_spiral() {
    // θ = 0, κ = 0, κ' = a: φ(s) = a s²/2, so with s = t sqrt(π/a),
    // C(s) = sqrt(π/a) (C(t), S(t)).
    for a in [0.3, 1.0, 2.5] {
        let st = LaneState {
            curvature_rate: a,
            width: 1.0,
            ..LaneState::default()
        };
        let c = Clothoid::new(st, -0.5, 2.5, 0.01);
        let k = (std::f64::consts::PI / a).sqrt();
        for s in [0.1, 0.7, 1.3, 2.4] {
            let p = c.eval(s);
            let (fc, fs) = fresnel(s / k);
            assert!(
                (p.p[0] - k * fc).abs() < 1e-10,
                "a={a} s={s}: {} vs {}",
                p.p[0],
                k * fc
            );
            assert!((p.p[1] - k * fs).abs() < 1e-10, "a={a} s={s}");
            assert!((p.phi - 0.5 * a * s * s).abs() < 1e-14);
            // Without the cache (integrated from the foot) the same point.
            let q = st.point_at(s);
            assert!((q.p[0] - p.p[0]).abs() < 1e-10 && (q.p[1] - p.p[1]).abs() < 1e-10);
        }
        // Behind the foot the curvature does not change: the tangent line.
        let m = c.eval(-0.4);
        assert!((m.p[0] + 0.4).abs() < 1e-12 && m.p[1].abs() < 1e-12);
    }
}

#[test]
fn a_transition_ahead_is_an_arc_then_a_spiral() {
    // κ = 0.2 up to s_t = 0.7, rising at 0.8 /m² for 1.1 m, then constant:
    // an arc, a clothoid, an arc; checked against a fine midpoint rule.
    let (k0, a, s_t, len) = (0.2, 0.8, 0.7, 1.1);
    let st = LaneState {
        curvature: k0,
        curvature_rate: a,
        width: 1.0,
        transition: s_t,
        transition_length: len,
        ..LaneState::default()
    };
    let arc = LaneArc {
        offset: 0.0,
        heading: 0.0,
        curvature: k0,
    };
    let c = Clothoid::new(st, -0.5, 3.0, 0.01);
    // Up to the transition: the arc.
    for s in [0.2, 0.69] {
        let (p, q) = (c.eval(s), arc.point_at(s));
        assert!((p.p[0] - q[0]).abs() < 1e-12 && (p.p[1] - q[1]).abs() < 1e-12);
    }
    // Beyond: integrate the tangent angle by a fine independent midpoint rule.
    let s_end = 2.4;
    let n = 400_000;
    let h = s_end / n as f64;
    let (mut x, mut y) = (0.0, 0.0);
    for i in 0..n {
        let s = (i as f64 + 0.5) * h;
        let u = (s - s_t).clamp(0.0, len);
        let past_end = (s - s_t - len).max(0.0);
        let phi = k0 * s + a * (0.5 * u * u + len * past_end);
        x += h * phi.cos();
        y += h * phi.sin();
    }
    let p = c.eval(s_end);
    assert!(
        (p.p[0] - x).abs() < 1e-9 && (p.p[1] - y).abs() < 1e-9,
        "{:?} vs {x} {y}",
        p.p
    );
    assert!((st.curvature_at(s_end) - (k0 + a * len)).abs() < 1e-15);
    assert!((st.curvature_at(1.2) - (k0 + a * 0.5)).abs() < 1e-15);
}

#[test]
fn without_curvature_rate_the_centre_line_is_the_arc() {
    let cases = [
        (0.1, 0.05, 0.25),
        (-0.3, -0.2, -1.1),
        (0.02, 0.3, 0.0),
        (0.4, -0.1, 0.8),
    ];
    for (e, th, k) in cases {
        let st = LaneState {
            offset: e,
            heading: th,
            curvature: k,
            curvature_rate: 0.0,
            width: 0.8,
            ..LaneState::default()
        };
        let arc = LaneArc {
            offset: e,
            heading: th,
            curvature: k,
        };
        let c = Clothoid::new(st, -1.0, 3.0, 0.02);
        for s in [-0.8, 0.0, 0.5, 1.7, 2.9] {
            let p = c.eval(s);
            let q = arc.point_at(s);
            assert!(
                (p.p[0] - q[0]).abs() < 1e-11 && (p.p[1] - q[1]).abs() < 1e-11,
                "{s}"
            );
        }
        // Signed distances and feet of points near the arc.
        for p in [[0.5, 0.2], [1.5, -0.3], [0.0, 0.0], [2.0, 0.6]] {
            let d_arc = arc.signed_distance(p);
            if k * d_arc >= 0.9 {
                continue;
            }
            let (_, d) = c.project(p, None).unwrap();
            assert!((d - d_arc).abs() < 1e-10, "{p:?}: {d} vs {d_arc}");
        }
        // The origin's distance is the offset.
        let (foot, d0) = c.project([0.0, 0.0], None).unwrap();
        assert!((d0 - e).abs() < 1e-12 && foot.s.abs() < 1e-9);
    }
}

#[test]
fn distance_gradient_matches_finite_differences() {
    for (transition, transition_length) in [(0.0, f64::INFINITY), (0.9, f64::INFINITY), (0.3, 0.7)]
    {
        let base = LaneState {
            offset: 0.12,
            heading: -0.15,
            curvature: 0.6,
            curvature_rate: -0.3,
            width: 0.8,
            transition,
            transition_length,
        };
        let points = [[0.6, 0.5], [1.4, -0.2], [2.1, 0.9], [0.9, -0.55]];
        for side in [1.0, -1.0, 0.0] {
            for p in points {
                let c = Clothoid::new(base, -1.0, 4.0, 0.01);
                let (foot, _) = c.project(p, None).unwrap();
                let g = c.distance_gradient(&foot, side);
                let dist = |x: &StateVector| {
                    let st = LaneState::from_vector_at(x, base.transition, base.transition_length);
                    let c = Clothoid::new(st, -1.0, 4.0, 0.01);
                    let (_, d) = c.project(p, None).unwrap();
                    d - 0.5 * side * st.width
                };
                let x0 = base.to_vector();
                for j in 0..5 {
                    let h = 1e-6;
                    let (mut a, mut b) = (x0, x0);
                    a[j] += h;
                    b[j] -= h;
                    let fd = (dist(&a) - dist(&b)) / (2.0 * h);
                    assert!(
                        (fd - g[j]).abs() < 1e-6 * (1.0 + fd.abs()),
                        "side {side} point {p:?} component {j}: analytic {} vs fd {fd}",
                        g[j]
                    );
                }
            }
        }
    }
}

/// The exact lane state of a circular centre line (centre `c`, radius `r`,
/// counter-clockwise for `r > 0`) seen from a car at `pose` (world x, y, yaw).
fn circle_state(c: [f64; 2], r: f64, pose: [f64; 3], width: f64) -> LaneState {
    let (dx, dy) = (pose[0] - c[0], pose[1] - c[1]);
    let rho = dx.hypot(dy);
    // Signed distance, left of the direction of travel positive: for a
    // left (ccw) circle the left side is the inside.
    let e = if r > 0.0 { r - rho } else { rho - r.abs() };
    // Direction of travel at the foot (ccw tangent for r > 0).
    let ang = dy.atan2(dx);
    let dir = if r > 0.0 {
        ang + std::f64::consts::FRAC_PI_2
    } else {
        ang - std::f64::consts::FRAC_PI_2
    };
    let th = (dir - pose[2] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    LaneState {
        offset: e,
        heading: th,
        curvature: 1.0 / r,
        curvature_rate: 0.0,
        width,
        ..LaneState::default()
    }
}

#[test]
fn prediction_on_a_circle_is_exact() {
    // Car driving an arbitrary constant-rate arc relative to a circular lane.
    for (r, v, yr, dt, vy) in [
        (2.0, 1.5, 0.6, 0.05, 0.0),
        (-1.2, 1.0, -0.9, 0.1, 0.0),
        (5.0, 2.0, 0.0, 0.2, 0.05),
        (1e5, 3.0, 0.1, 0.1, 0.0),
    ] {
        let c = [0.3, r];
        let pose0 = [0.0, 0.05, 0.08];
        let st0 = circle_state(c, r, pose0, 0.8);
        let odo = Odometry {
            speed_mps: v,
            yaw_rate_rps: yr,
            dt_s: dt,
            lateral_speed_mps: vy,
        };
        let (d, dpsi) = odo.displacement();
        let (sn, cs) = pose0[2].sin_cos();
        let pose1 = [
            pose0[0] + cs * d[0] - sn * d[1],
            pose0[1] + sn * d[0] + cs * d[1],
            pose0[2] + dpsi,
        ];
        let truth = circle_state(c, r, pose1, 0.8);
        let mut scratch = Clothoid::default();
        let got = LaneFilter::propagate(&mut scratch, &st0.to_vector(), (0.0, f64::INFINITY), &odo)
            .unwrap();
        let got = LaneState::from_vector(&got);
        let tol = if r.abs() > 1e4 { 1e-8 } else { 1e-10 };
        assert!((got.offset - truth.offset).abs() < tol, "{got:?} {truth:?}");
        assert!(
            (got.heading - truth.heading).abs() < tol,
            "{got:?} {truth:?}"
        );
        assert!((got.curvature - truth.curvature).abs() < 1e-12);
    }
}

#[test]
fn odometry_displacement_integrates_the_motion() {
    // Against a fine Euler integration of the body velocity.
    let o = Odometry {
        speed_mps: 2.0,
        yaw_rate_rps: 1.3,
        dt_s: 0.4,
        lateral_speed_mps: -0.2,
    };
    let (d, a) = o.displacement();
    let n = 200_000;
    let h = o.dt_s / n as f64;
    let (mut x, mut y, mut psi) = (0.0, 0.0, 0.0);
    for _ in 0..n {
        let pm = psi + 0.5 * o.yaw_rate_rps * h;
        x += h * (o.speed_mps * pm.cos() - o.lateral_speed_mps * pm.sin());
        y += h * (o.speed_mps * pm.sin() + o.lateral_speed_mps * pm.cos());
        psi += o.yaw_rate_rps * h;
    }
    assert!(
        (d[0] - x).abs() < 1e-9 && (d[1] - y).abs() < 1e-9,
        "{d:?} {x} {y}"
    );
    assert!((a - psi).abs() < 1e-10);
}

#[test]
fn sample_x_follows_a_hairpin_past_its_extreme() {
    // R = 1.2 m left hairpin, car on the centre line: samples beyond x = 1.2
    // continue along the circle.
    let st = LaneState {
        curvature: 1.0 / 1.2,
        width: 0.8,
        ..LaneState::default()
    };
    let mut out = [[0.0; 4]; 40];
    assert_eq!(st.sample_x(-0.5, 0.1, &mut out), 40);
    for p in &out {
        let dist = p[0].hypot(p[1] - 1.2);
        assert!((dist - 1.2).abs() < 1e-9, "{p:?}");
    }
    // Monotone along the curve.
    for w in out.windows(2) {
        assert!(w[1][2] > w[0][2] - 1e-12);
    }
}

#[test]
fn a_step_beyond_the_lane_model_is_not_extrapolated() {
    // A 1:10 lane (0.8 m): max_step_m = 20 m · 0.8 / 3.7 = 4.3 m. A step
    // inside it predicts; a longer one (a 10 s gap, or an absurd speed) or a
    // turn of more than a quarter circle fails and leaves the state as it was.
    let cfg = FilterConfig::for_lane_width(0.8);
    assert!((cfg.max_step_m - 20.0 * 0.8 / 3.7).abs() < 1e-12);
    let st = circle_state([0.3, 5.0], 5.0, [0.0, 0.05, 0.08], 0.8);
    let p = StateMatrix::from_diagonal(&StateVector::new(1e-4, 1e-4, 1e-6, 1e-8, 1e-4));
    let new = || LaneFilter::new(cfg, st, p).unwrap();
    let mut f = new();
    assert!(f.predict(&Motion::Odometry(Odometry::new(1.5, 0.0, 0.1))));
    assert!(f.predict(&Motion::Odometry(Odometry::new(4.0, 0.0, 1.0))));
    for odo in [
        Odometry::new(1.5, 0.0, 3.0),
        Odometry::new(1e300, 0.0, 0.1),
        Odometry::new(-1e300, 0.0, 0.1),
        Odometry::new(0.1, 20.0, 0.1),
    ] {
        let mut f = new();
        let before = *f.vector();
        assert!(!f.predict(&Motion::Odometry(odo)), "{odo:?}");
        assert_eq!(*f.vector(), before);
    }
    let mut f = new();
    assert!(!f.predict(&Motion::Speed(1e300)));
    let mut bad = cfg;
    bad.max_step_m = 0.0;
    assert!(bad.validate().is_err());
}

/// A `FilterConfig` saved before `max_step_m` existed (the field missing
/// from its JSON) loads with that field's default and keeps the others;
/// an empty object is the default config, and a full one round-trips.
#[test]
fn a_filter_config_saved_without_a_field_loads_its_default() {
    let d = FilterConfig::default();
    let mut old: serde_json::Value = serde_json::to_value(d).unwrap();
    let obj = old.as_object_mut().unwrap();
    assert!(obj.remove("max_step_m").is_some());
    obj.insert("offset_noise".into(), serde_json::json!(0.123));
    let back: FilterConfig = serde_json::from_value(old).unwrap();
    assert_eq!(back.max_step_m, d.max_step_m);
    assert_eq!(back.offset_noise, 0.123);
    let empty: FilterConfig = serde_json::from_str("{}").unwrap();
    assert_eq!(empty, d);
    let round: FilterConfig = serde_json::from_str(&serde_json::to_string(&back).unwrap()).unwrap();
    assert_eq!(round, back);
}
