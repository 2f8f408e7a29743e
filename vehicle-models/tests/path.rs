//! Reference path geometry and Frenet projection against analytic truth.
#![allow(clippy::unwrap_used)]

use std::f64::consts::PI;
use vehicle_models::path::wrap_angle;
use vehicle_models::{Path, PathPoint, VehicleError};

/// World pose at Frenet coordinates (s, e_y, e_psi) of `path` itself.
fn pose_at(path: &Path, s: f64, e_y: f64, e_psi: f64) -> (f64, f64, f64) {
    let p = path.sample(s);
    (
        p.x - e_y * p.heading.sin(),
        p.y + e_y * p.heading.cos(),
        p.heading + e_psi,
    )
}

fn ds_wrapped(path: &Path, a: f64, b: f64) -> f64 {
    let d = a - b;
    if path.is_closed() {
        let l = path.length();
        (d + 0.5 * l).rem_euclid(l) - 0.5 * l
    } else {
        d
    }
}

fn round_trip(path: &Path, cases: &[(f64, f64, f64)], tol: f64) {
    for &(s, e_y, e_psi) in cases {
        let (x, y, yaw) = pose_at(path, s, e_y, e_psi);
        for hint in [None, Some(s + 0.3), Some(s - 0.2)] {
            let f = path.project(x, y, yaw, hint).unwrap();
            let s_want = path.sample(s).s;
            assert!(
                ds_wrapped(path, f.s, s_want).abs() < tol,
                "s: got {} want {s_want} (hint {hint:?})",
                f.s
            );
            assert!((f.e_y - e_y).abs() < tol, "e_y: got {} want {e_y}", f.e_y);
            assert!(
                wrap_angle(f.e_psi - e_psi).abs() < tol,
                "e_psi: got {} want {e_psi}",
                f.e_psi
            );
        }
    }
}

#[test]
fn straight_path_is_exact_and_round_trips() {
    let p = Path::straight([1.0, -2.0], 0.7, 30.0).unwrap();
    assert_eq!(p.length(), 30.0);
    assert!(!p.is_closed());
    let q = p.sample(10.0);
    assert!((q.x - (1.0 + 10.0 * 0.7f64.cos())).abs() < 1e-12);
    assert!((q.y - (-2.0 + 10.0 * 0.7f64.sin())).abs() < 1e-12);
    assert_eq!(q.curvature, 0.0);
    round_trip(
        &p,
        &[
            (0.0, 0.0, 0.0),
            (5.0, 1.3, -0.4),
            (29.0, -2.0, 3.0),
            (-3.0, 0.5, 0.1),
            (35.0, -0.5, -3.1),
        ],
        1e-9,
    );
}

#[test]
fn analytic_circle_round_trips_and_wraps() {
    for ccw in [true, false] {
        let r = 12.0;
        let p = Path::circle([3.0, 4.0], r, 0.4, ccw).unwrap();
        assert!((p.length() - 2.0 * PI * r).abs() < 1e-12);
        let k = p.sample(1.0).curvature;
        assert_eq!(k, if ccw { 1.0 / r } else { -1.0 / r });
        round_trip(
            &p,
            &[
                (0.0, 0.5, 0.0),
                (10.0, -3.0, 0.3),
                (p.length() - 0.01, 2.0, -1.0),
                (40.0, 0.0, 3.0),
            ],
            1e-9,
        );
        // Wrap-around of s.
        let a = p.sample(p.length() + 2.5);
        let b = p.sample(2.5);
        assert!((a.x - b.x).abs() < 1e-9 && (a.y - b.y).abs() < 1e-9 && (a.s - 2.5).abs() < 1e-9);
        let c = p.sample(-1.0);
        assert!((c.s - (p.length() - 1.0)).abs() < 1e-9);
    }
}

#[test]
fn waypoint_circle_curvature_within_1e3() {
    let r = 7.5;
    for ccw in [true, false] {
        let sgn = if ccw { 1.0 } else { -1.0 };
        let pts: Vec<[f64; 2]> = (0..100)
            .map(|i| {
                let th = sgn * 2.0 * PI * i as f64 / 100.0;
                [1.0 + r * th.cos(), -2.0 + r * th.sin()]
            })
            .collect();
        let p = Path::from_waypoints(&pts, true).unwrap();
        assert!(p.is_closed());
        assert!(
            (p.length() - 2.0 * PI * r).abs() / (2.0 * PI * r) < 1e-5,
            "length {}",
            p.length()
        );
        for i in 0..997 {
            let s = p.length() * i as f64 / 997.0;
            let q = p.sample(s);
            let rel = (q.curvature - sgn / r).abs() * r;
            assert!(
                rel < 1e-3,
                "s={s}: curvature {} vs {}",
                q.curvature,
                sgn / r
            );
            // On the circle, and tangent perpendicular to the radius.
            let (dx, dy) = (q.x - 1.0, q.y + 2.0);
            assert!((dx.hypot(dy) - r).abs() < 1e-4 * r);
            let want_heading = dy.atan2(dx) + sgn * PI / 2.0;
            assert!(wrap_angle(q.heading - want_heading).abs() < 1e-4);
        }
        round_trip(
            &p,
            &[
                (0.0, 0.3, 0.1),
                (11.0, -1.0, -0.2),
                (p.length() - 0.02, 0.5, 2.0),
            ],
            1e-6,
        );
    }
}

/// Lane change of width `w` over `len` metres: y = w/2 (1 − cos(π x / len)).
fn lane_change(x: f64, w: f64, len: f64) -> f64 {
    let xc = x.clamp(0.0, len);
    0.5 * w * (1.0 - (PI * xc / len).cos())
}

#[test]
fn lane_change_waypoint_path_matches_truth() {
    let (w, len) = (3.5, 40.0);
    let p = Path::from_fn(|t| [t, lane_change(t, w, len)], -20.0, 60.0, 161, false).unwrap();
    // Self round trip (sample -> pose -> project), tight.
    round_trip(
        &p,
        &[
            (5.0, 0.5, 0.1),
            (40.0, -1.2, -0.3),
            (55.0, 1.75, 0.0),
            (80.0, 0.2, 0.05),
        ],
        1e-6,
    );
    // Against the analytic curve: a point at lateral offset d along the true
    // normal at x0 must project to e_y ≈ d.
    // (Away from x = 0 and x = len, where the true curvature jumps and the
    // C² spline cannot follow exactly.)
    for &(x0, d) in &[
        (-10.0, 0.4),
        (4.0, 0.3),
        (10.0, -0.8),
        (20.0, 1.0),
        (33.0, -0.3),
        (50.0, 0.6),
    ] {
        let y0 = lane_change(x0, w, len);
        let slope = if (0.0..=len).contains(&x0) {
            0.5 * w * PI / len * (PI * x0 / len).sin()
        } else {
            0.0
        };
        let h = slope.atan();
        let (x, y) = (x0 - d * h.sin(), y0 + d * h.cos());
        let f = p.project(x, y, h, None).unwrap();
        assert!((f.e_y - d).abs() < 1e-4, "x0={x0}: e_y {} vs {d}", f.e_y);
        assert!(f.e_psi.abs() < 1e-4, "x0={x0}: e_psi {}", f.e_psi);
    }
}

#[test]
fn sine_path_curvature_matches_analytic() {
    let (a, k) = (1.5, 0.4);
    let x_end = 4.0 * PI / k;
    let p = Path::from_fn(|t| [t, a * (k * t).sin()], 0.0, x_end, 400, false).unwrap();
    let mut checked = 0;
    for i in 0..=500 {
        let s = p.length() * i as f64 / 500.0;
        let q = p.sample(s);
        let x = q.x;
        let yp = a * k * (k * x).cos();
        let ypp = -a * k * k * (k * x).sin();
        let kappa = ypp / (1.0 + yp * yp).powf(1.5);
        assert!((q.y - a * (k * x).sin()).abs() < 1e-5, "position at x={x}");
        assert!(
            (q.curvature - kappa).abs() < 1e-3 * a * k * k,
            "x={x}: {} vs {kappa}",
            q.curvature
        );
        assert!(wrap_angle(q.heading - yp.atan()).abs() < 1e-5);
        checked += 1;
    }
    assert_eq!(checked, 501);
    // Arc length vs an independent fine polyline sum of the analytic curve.
    let n = 200_000;
    let mut len = 0.0;
    let mut prev = [0.0, 0.0];
    for i in 1..=n {
        let x = x_end * i as f64 / n as f64;
        let c = [x, a * (k * x).sin()];
        len += (c[0] - prev[0]).hypot(c[1] - prev[1]);
        prev = c;
    }
    assert!(
        (p.length() - len).abs() / len < 1e-6,
        "{} vs {len}",
        p.length()
    );
}

/// Hairpin: leg 1 along +x at y = 0 (x from 0 to 10), a semicircle of radius
/// 0.5 turning left, leg 2 back along −x at y = 1.
fn hairpin() -> Path {
    let mut pts = Vec::new();
    for i in 0..=100 {
        pts.push([0.1 * i as f64, 0.0]);
    }
    for i in 1..20 {
        let th = -PI / 2.0 + PI * i as f64 / 20.0;
        pts.push([10.0 + 0.5 * th.cos(), 0.5 + 0.5 * th.sin()]);
    }
    for i in 0..=100 {
        pts.push([10.0 - 0.1 * i as f64, 1.0]);
    }
    Path::from_waypoints(&pts, false).unwrap()
}

#[test]
fn hairpin_hint_keeps_the_current_branch() {
    let p = hairpin();
    let s_turn = 10.0 + 0.5 * PI;
    assert!(
        (p.length() - (20.0 + 0.5 * PI)).abs() < 2e-3,
        "length {}",
        p.length()
    );
    // Point 0.55 m left of leg 1 at x = 5: leg 2 (0.45 m away) is closer in space.
    let (x, y) = (5.0, 0.55);
    let g = p.project(x, y, PI, None).unwrap();
    assert!((g.s - (s_turn + 5.0)).abs() < 5e-3, "global s {}", g.s);
    assert!((g.e_y - 0.45).abs() < 1e-6, "global e_y {}", g.e_y);
    assert!(g.e_psi.abs() < 1e-6);
    // With a hint on leg 1 the projection stays on leg 1.
    let h = p.project(x, y, 0.0, Some(4.9)).unwrap();
    assert!((h.s - 5.0).abs() < 1e-6, "hinted s {}", h.s);
    assert!((h.e_y - 0.55).abs() < 1e-6, "hinted e_y {}", h.e_y);
    assert!(h.e_psi.abs() < 1e-6);
    // And a hint on leg 2 keeps leg 2.
    let h2 = p.project(x, y, PI, Some(s_turn + 5.5)).unwrap();
    assert!((h2.s - g.s).abs() < 1e-9);
    // A stale hint (vehicle moved 3 m beyond the window) still tracks leg 1.
    let h3 = p.project(x, y, 0.0, Some(1.0)).unwrap();
    assert!((h3.s - 5.0).abs() < 1e-6, "stale hint s {}", h3.s);
    // A vehicle driving along leg 1 with hints never jumps to leg 2.
    let mut s = 0.5;
    for i in 0..90 {
        let xi = 0.5 + 0.1 * i as f64;
        let f = p.project(xi, 0.6, 0.0, Some(s)).unwrap();
        // Waypoint path vs the true line: ~1e-4 (the spline rings slightly
        // near the line/arc junction, where the true curvature jumps).
        assert!(
            (f.s - xi).abs() < 1e-4 && (f.e_y - 0.6).abs() < 1e-4,
            "x={xi}: {f:?}"
        );
        s = f.s;
    }
}

#[test]
fn closed_loop_projection_wraps_s() {
    // A closed rounded-rectangle loop from waypoints.
    let p = Path::from_fn(
        |t| {
            let (c, s) = (t.cos(), t.sin());
            [
                20.0 * c.signum() * c.abs().powf(0.5),
                8.0 * s.signum() * s.abs().powf(0.5),
            ]
        },
        0.0,
        2.0 * PI,
        240,
        true,
    )
    .unwrap();
    let l = p.length();
    // Just before the seam, with a hint just after it (and vice versa).
    let (x, y, yaw) = pose_at(&p, l - 0.05, 0.3, 0.1);
    let f = p.project(x, y, yaw, Some(0.02)).unwrap();
    assert!((f.s - (l - 0.05)).abs() < 1e-6, "s {} (L {l})", f.s);
    assert!((f.e_y - 0.3).abs() < 1e-6);
    let (x, y, yaw) = pose_at(&p, 0.04, -0.2, 0.0);
    let f = p.project(x, y, yaw, Some(l - 0.03)).unwrap();
    assert!((f.s - 0.04).abs() < 1e-6, "s {}", f.s);
    // A hint beyond one lap is wrapped.
    let f2 = p.project(x, y, yaw, Some(3.0 * l + 0.01)).unwrap();
    assert!((f2.s - 0.04).abs() < 1e-6);
    // The periodic spline is smooth across the seam.
    let a = p.sample(l - 1e-7);
    let b = p.sample(1e-7);
    assert!((a.x - b.x).hypot(a.y - b.y) < 1e-6);
    assert!(wrap_angle(a.heading - b.heading).abs() < 1e-6);
    assert!((a.curvature - b.curvature).abs() < 1e-4);
    round_trip(
        &p,
        &[
            (1.0, 0.4, 0.2),
            (l * 0.5, -0.7, -0.1),
            (l - 0.001, 0.0, 0.0),
        ],
        1e-6,
    );
}

#[test]
fn open_path_extends_straight_beyond_ends() {
    let p = Path::from_fn(|t| [t, 0.1 * t * t], 0.0, 5.0, 30, false).unwrap();
    let end = p.sample(p.length());
    let beyond = p.sample(p.length() + 2.0);
    assert!((beyond.x - (end.x + 2.0 * end.heading.cos())).abs() < 1e-12);
    assert_eq!(beyond.curvature, 0.0);
    let (x, y, yaw) = pose_at(&p, p.length() + 2.0, 0.5, 0.0);
    let f = p.project(x, y, yaw, None).unwrap();
    assert!((f.s - (p.length() + 2.0)).abs() < 1e-9 && (f.e_y - 0.5).abs() < 1e-9);
    let (x, y, yaw) = pose_at(&p, -1.5, -0.5, 0.0);
    let f = p.project(x, y, yaw, Some(0.0)).unwrap();
    assert!((f.s + 1.5).abs() < 1e-9 && (f.e_y + 0.5).abs() < 1e-9);
}

#[test]
fn sample_ahead_matches_sample() {
    let p = hairpin();
    let mut out = [PathPoint::default(); 25];
    p.sample_ahead(3.0, 0.4, &mut out);
    for (k, o) in out.iter().enumerate() {
        assert_eq!(*o, p.sample(3.0 + 0.4 * k as f64));
    }
    // Curvature preview sees the hairpin turn (+2 1/m) and the straights (0).
    assert!(out[0].curvature.abs() < 1e-2);
    let max_k = out.iter().map(|o| o.curvature).fold(f64::MIN, f64::max);
    assert!(max_k > 1.5 && max_k < 2.5, "max curvature {max_k}");
}

#[test]
fn duplicates_removed_and_rebuild_in_place() {
    let a = Path::from_waypoints(&[[0.0, 0.0], [1.0, 0.5], [2.0, 0.0], [3.0, 1.0]], false).unwrap();
    let b = Path::from_waypoints(
        &[
            [0.0, 0.0],
            [0.0, 0.0],
            [1.0, 0.5],
            [1.0, 0.5],
            [1.0, 0.5],
            [2.0, 0.0],
            [3.0, 1.0],
            [3.0, 1.0],
        ],
        false,
    )
    .unwrap();
    assert_eq!(a.length(), b.length());
    assert_eq!(a.sample(1.7), b.sample(1.7));
    // Closed: a repeated first point at the end is dropped.
    let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let c1 = Path::from_waypoints(&sq, true).unwrap();
    let mut sq2 = sq.to_vec();
    sq2.push([0.0, 0.0]);
    let c2 = Path::from_waypoints(&sq2, true).unwrap();
    assert_eq!(c1.length(), c2.length());
    // set_waypoints rebuilds to the same path.
    let mut r = Path::straight([0.0, 0.0], 0.0, 1.0).unwrap();
    r.set_waypoints(&[[0.0, 0.0], [1.0, 0.5], [2.0, 0.0], [3.0, 1.0]], false)
        .unwrap();
    assert_eq!(r.length(), a.length());
    assert_eq!(r.sample(2.2), a.sample(2.2));
    // Two points give an exact straight segment.
    let two = Path::from_waypoints(&[[0.0, 0.0], [3.0, 4.0]], false).unwrap();
    assert!((two.length() - 5.0).abs() < 1e-12);
    assert!(two.sample(2.0).curvature.abs() < 1e-12);
}

fn is_geometry(r: Result<Path, VehicleError>) -> bool {
    matches!(r, Err(VehicleError::Geometry(_)))
}

#[test]
fn bad_input_is_geometry_error() {
    assert!(is_geometry(Path::from_waypoints(&[], false)));
    assert!(is_geometry(Path::from_waypoints(&[[1.0, 1.0]], false)));
    assert!(is_geometry(Path::from_waypoints(
        &[[1.0, 1.0], [1.0, 1.0]],
        false
    )));
    assert!(is_geometry(Path::from_waypoints(
        &[[0.0, 0.0], [1.0, f64::NAN]],
        false
    )));
    assert!(is_geometry(Path::from_waypoints(
        &[[0.0, 0.0], [f64::INFINITY, 1.0]],
        false
    )));
    assert!(is_geometry(Path::from_waypoints(
        &[[0.0, 0.0], [1.0, 0.0]],
        true
    )));
    assert!(is_geometry(Path::from_waypoints(
        &[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]],
        true
    )));
    assert!(is_geometry(Path::from_waypoints(
        &[[0.0, 0.0], [1e200, 0.0]],
        false
    )));
    assert!(is_geometry(Path::straight([0.0, 0.0], 0.0, 0.0)));
    assert!(is_geometry(Path::straight([0.0, f64::NAN], 0.0, 1.0)));
    assert!(is_geometry(Path::circle([0.0, 0.0], -1.0, 0.0, true)));
    assert!(is_geometry(Path::from_fn(|t| [t, 0.0], 0.0, 1.0, 1, false)));
    // A failed rebuild leaves the path intact.
    let mut p = Path::from_waypoints(&[[0.0, 0.0], [2.0, 0.0]], false).unwrap();
    assert!(p.set_waypoints(&[[f64::NAN, 0.0]], false).is_err());
    assert!((p.length() - 2.0).abs() < 1e-12);
    // Projection with non-finite input errors.
    assert!(p.project(f64::NAN, 0.0, 0.0, None).is_err());
    assert!(p.project(0.0, 0.0, f64::INFINITY, None).is_err());
    assert!(p.project(0.0, 0.0, 0.0, Some(f64::NAN)).is_err());
    assert!(p.set_search_window(0.0).is_err());
    assert!(p.sample(f64::NAN).x.is_nan());
}

mod prop {
    use super::*;
    use proptest::prelude::*;
    use std::sync::OnceLock;

    /// Closed ellipse (a = 20 m, b = 8 m) from 400 waypoints; smallest radius
    /// of curvature b²/a = 3.2 m, so offsets below 1.5 m have a unique foot point.
    fn ellipse() -> &'static Path {
        static P: OnceLock<Path> = OnceLock::new();
        P.get_or_init(|| {
            Path::from_fn(
                |t| [20.0 * t.cos(), 8.0 * t.sin()],
                0.0,
                2.0 * PI,
                400,
                true,
            )
            .unwrap()
        })
    }

    proptest! {
        #[test]
        fn ellipse_round_trip(u in 0.0f64..1.0, e_y in -1.5f64..1.5, e_psi in -3.0f64..3.0, dh in -1.0f64..1.0) {
            let p = ellipse();
            let s = u * p.length();
            let (x, y, yaw) = pose_at(p, s, e_y, e_psi);
            for hint in [None, Some(s + dh)] {
                let f = p.project(x, y, yaw, hint).unwrap();
                prop_assert!(ds_wrapped(p, f.s, s).abs() < 1e-6, "s {} vs {s}", f.s);
                prop_assert!((f.e_y - e_y).abs() < 1e-6);
                prop_assert!(wrap_angle(f.e_psi - e_psi).abs() < 1e-6);
                prop_assert!((0.0..p.length()).contains(&f.s));
            }
        }

        #[test]
        fn ellipse_matches_analytic_curvature(t in 0.0f64..(2.0 * PI)) {
            // Independent truth: point at parameter t and its curvature ab/(a²sin²+b²cos²)^{3/2}.
            let p = ellipse();
            let (a, b) = (20.0, 8.0);
            let (x, y) = (a * t.cos(), b * t.sin());
            let f = p.project(x, y, 0.0, None).unwrap();
            prop_assert!(f.e_y.abs() < 1e-4, "e_y {}", f.e_y);
            let k = a * b / (a * a * t.sin().powi(2) + b * b * t.cos().powi(2)).powf(1.5);
            prop_assert!((f.curvature - k).abs() < 1e-3 * k, "{} vs {k}", f.curvature);
        }
    }
}

#[test]
fn waypoint_count_is_bounded() {
    // Issue 16: every size a user controls has a documented limit.
    use vehicle_models::path::MAX_WAYPOINTS;
    let pts: Vec<[f64; 2]> = (0..=MAX_WAYPOINTS).map(|i| [i as f64, 0.0]).collect();
    match Path::from_waypoints(&pts, false) {
        Err(vehicle_models::VehicleError::Geometry(m)) => {
            assert!(m.contains(&MAX_WAYPOINTS.to_string()), "{m}")
        }
        other => panic!(
            "expected a Geometry error, got {:?}",
            other.map(|p| p.length())
        ),
    }
    assert!(Path::from_waypoints(&pts[..1000], false).is_ok());
}
