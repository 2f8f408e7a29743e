//! Parameters and models: validation, analytic Jacobians against central
//! finite differences, cross-model consistency (linear bicycle = linearised
//! CommonRoad ST, lateral-error model = linear bicycle in path coordinates,
//! Frenet model = KS seen from a circular path) and bad input.
#![allow(clippy::unwrap_used)]

use nalgebra::{SMatrix, SVector};
use vehicle_models::models::{
    acceleration_constraint, frenet, st, steering_constraint, try_derivatives, FrenetKinematic,
    KinematicBicycle, KinematicBicycleCog, LateralErrorModel, LinearBicycle, SingleTrack,
};
use vehicle_models::params::GRAVITY;
use vehicle_models::{Model, VehicleError, VehicleParams};

/// Small deterministic xorshift generator (uniform in `[lo, hi)`).
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn all_presets() -> [VehicleParams; 4] {
    [
        VehicleParams::f1tenth(),
        VehicleParams::ford_escort(),
        VehicleParams::bmw_320i(),
        VehicleParams::vw_vanagon(),
    ]
}

fn invalid_name(r: Result<(), VehicleError>) -> &'static str {
    match r {
        Err(VehicleError::InvalidParameter { name, .. }) => name,
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

#[test]
fn presets_are_valid_and_default_is_f1tenth() {
    for p in all_presets() {
        assert_eq!(p.validate(), Ok(()));
    }
    assert_eq!(VehicleParams::default(), VehicleParams::f1tenth());
    let p = VehicleParams::f1tenth();
    assert!((p.wheelbase() - 0.3302).abs() < 1e-15);
}

#[test]
fn validate_names_the_offending_field() {
    type Mutation = (fn(&mut VehicleParams), &'static str);
    let cases: [Mutation; 16] = [
        (|p| p.mass = -1.0, "mass"),
        (|p| p.mass = 0.0, "mass"),
        (|p| p.yaw_inertia = 0.0, "yaw_inertia"),
        (|p| p.l_f = 0.0, "l_f"),
        (|p| p.l_r = -0.1, "l_r"),
        (|p| p.track_width = 0.0, "track_width"),
        (|p| p.mu = f64::NAN, "mu"),
        (|p| p.c_sf = 0.0, "c_sf"),
        (
            |p| p.cornering_stiffness_rear = -5.0,
            "cornering_stiffness_rear",
        ),
        (|p| p.steer_min = 0.1, "steer_min"),
        (|p| p.steer_max = 0.0, "steer_max"),
        (|p| p.steer_rate_min = 0.0, "steer_rate_min"),
        (|p| p.steer_rate_max = -1.0, "steer_rate_max"),
        (|p| p.v_min = p.v_max, "v_max"),
        (|p| p.accel_max = 0.0, "accel_max"),
        (|p| p.v_switch = f64::INFINITY, "v_switch"),
    ];
    for (mutate, name) in cases {
        let mut p = VehicleParams::bmw_320i();
        mutate(&mut p);
        assert_eq!(invalid_name(p.validate()), name);
    }
    // Zero wheelbase: both axle distances zero.
    let mut p = VehicleParams::f1tenth();
    p.l_f = 0.0;
    p.l_r = 0.0;
    assert_eq!(invalid_name(p.validate()), "l_f");
    assert!(SingleTrack::try_new(p).is_err());
    assert!(KinematicBicycle::try_new(p).is_err());
    assert!(LinearBicycle::new(p, 5.0).is_err());
    assert!(LateralErrorModel::new(p, 5.0).is_err());
}

/// The derived per-axle stiffnesses split the static weight `m g` between the
/// axles in the ratio `l_r : l_f`, scaled by `mu C_S`.
#[test]
fn derived_cornering_stiffness_uses_static_axle_loads() {
    for p in all_presets() {
        let fzf = p.cornering_stiffness_front / (p.mu * p.c_sf);
        let fzr = p.cornering_stiffness_rear / (p.mu * p.c_sr);
        assert!((fzf + fzr - p.mass * GRAVITY).abs() < 1e-9 * p.mass * GRAVITY);
        assert!((fzf * p.l_f - fzr * p.l_r).abs() < 1e-9 * p.mass * GRAVITY);
        assert_eq!(
            p.derived_cornering_stiffness(),
            (p.cornering_stiffness_front, p.cornering_stiffness_rear)
        );
    }
    // f1tenth: about 94.3 and 100.9 N/rad.
    let p = VehicleParams::f1tenth();
    assert!((p.cornering_stiffness_front - 94.27).abs() < 0.05);
    assert!((p.cornering_stiffness_rear - 100.9).abs() < 0.1);
}

#[test]
fn serde_round_trip() {
    let p = VehicleParams::vw_vanagon();
    let s = serde_json::to_string(&p).unwrap();
    let q: VehicleParams = serde_json::from_str(&s).unwrap();
    // serde_json's default float parser may be off by one ulp, so compare
    // field by field with a relative tolerance.
    let (vp, vq) = (
        serde_json::to_value(p).unwrap(),
        serde_json::to_value(q).unwrap(),
    );
    let (mp, mq) = (vp.as_object().unwrap(), vq.as_object().unwrap());
    assert_eq!(mp.len(), 21);
    for (k, a) in mp {
        let (a, b) = (a.as_f64().unwrap(), mq[k].as_f64().unwrap());
        assert!((a - b).abs() <= 1e-15 * a.abs(), "{k}: {a} vs {b}");
    }
}

/// The steady-state cornering of the linear bicycle satisfies
/// `δ = L κ + K_v a_y` with `κ = ψ̇ / v`, `a_y = v ψ̇`.
#[test]
fn understeer_gradient_matches_linear_bicycle_steady_state() {
    for p in all_presets() {
        for v in [3.0, 10.0, 25.0] {
            let lb = LinearBicycle::new(p, v).unwrap();
            let (a, b) = lb.matrices();
            let delta = 0.02;
            let x_ss = -(a.try_inverse().unwrap() * b * delta);
            let r = x_ss[1];
            let rhs = p.wheelbase() * r / v + p.understeer_gradient() * v * r;
            assert!(
                (rhs - delta).abs() < 1e-10,
                "v = {v}: {rhs} vs {delta} (K_v = {})",
                p.understeer_gradient()
            );
        }
    }
}

/// Central finite-difference Jacobians of `f`.
fn fd_jacobians<const NX: usize, const NU: usize>(
    f: impl Fn(&SVector<f64, NX>, &SVector<f64, NU>) -> SVector<f64, NX>,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
    let mut a = SMatrix::<f64, NX, NX>::zeros();
    let mut b = SMatrix::<f64, NX, NU>::zeros();
    for j in 0..NX {
        let h = 1e-6 * x[j].abs().max(1.0);
        let (mut xp, mut xm) = (*x, *x);
        xp[j] += h;
        xm[j] -= h;
        a.set_column(j, &((f(&xp, u) - f(&xm, u)) / (2.0 * h)));
    }
    for j in 0..NU {
        let h = 1e-6 * u[j].abs().max(1.0);
        let (mut up, mut um) = (*u, *u);
        up[j] += h;
        um[j] -= h;
        b.set_column(j, &((f(x, &up) - f(x, &um)) / (2.0 * h)));
    }
    (a, b)
}

fn assert_mat_close<const R: usize, const C: usize>(
    got: &SMatrix<f64, R, C>,
    want: &SMatrix<f64, R, C>,
    tol: f64,
    what: &str,
) {
    for i in 0..R {
        for j in 0..C {
            let (g, w) = (got[(i, j)], want[(i, j)]);
            assert!(
                (g - w).abs() <= tol * w.abs().max(1.0),
                "{what} ({i},{j}): analytic {g}, reference {w}"
            );
        }
    }
}

fn check_jacobians<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    m: &M,
    f: impl Fn(&SVector<f64, NX>, &SVector<f64, NU>) -> SVector<f64, NX>,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    what: &str,
) {
    let (a, b) = m.jacobians(x, u);
    let (fa, fb) = fd_jacobians(f, x, u);
    assert_mat_close(&a, &fa, 2e-6, &format!("{what} A"));
    assert_mat_close(&b, &fb, 2e-6, &format!("{what} B"));
}

#[test]
fn kinematic_jacobians_match_finite_differences() {
    let mut rng = Rng(0x1234_5678_9abc_def1);
    for p in all_presets() {
        let ks = KinematicBicycle::new(p);
        let cog = KinematicBicycleCog::new(p);
        for _ in 0..20 {
            let x = SVector::<f64, 5>::new(
                rng.uniform(-10.0, 10.0),
                rng.uniform(-10.0, 10.0),
                rng.uniform(p.steer_min, p.steer_max),
                rng.uniform(-5.0, 20.0),
                rng.uniform(-3.0, 3.0),
            );
            let u = SVector::<f64, 2>::new(rng.uniform(-2.0, 2.0), rng.uniform(-20.0, 20.0));
            check_jacobians(&ks, |x, u| ks.derivatives_unconstrained(x, u), &x, &u, "KS");
            check_jacobians(
                &cog,
                |x, u| cog.derivatives_unconstrained(x, u),
                &x,
                &u,
                "KS-CoG",
            );
        }
    }
}

#[test]
fn single_track_jacobians_match_finite_differences_both_branches() {
    let mut rng = Rng(0x0fed_cba9_8765_4321);
    for p in all_presets() {
        let m = SingleTrack::new(p);
        for k in 0..40 {
            // Half the points in the high-speed branch (both signs of v, away
            // from the switch), half below 0.1 m/s (away from the switch).
            let v = if k % 2 == 0 {
                rng.uniform(0.5, 30.0) * if k % 4 == 0 { 1.0 } else { -1.0 }
            } else {
                rng.uniform(-0.09, 0.09)
            };
            let x = SVector::<f64, 7>::from([
                rng.uniform(-10.0, 10.0),
                rng.uniform(-10.0, 10.0),
                rng.uniform(p.steer_min, p.steer_max) * 0.9,
                v,
                rng.uniform(-3.0, 3.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-0.3, 0.3),
            ]);
            let u = SVector::<f64, 2>::new(rng.uniform(-1.0, 1.0), rng.uniform(-10.0, 10.0));
            check_jacobians(&m, |x, u| m.derivatives_unconstrained(x, u), &x, &u, "ST");
        }
    }
}

#[test]
fn linear_and_frenet_jacobians_match_finite_differences() {
    let mut rng = Rng(0xdead_beef_cafe_f00d);
    for p in all_presets() {
        for _ in 0..10 {
            let v = rng.uniform(1.0, 30.0);
            let lb = LinearBicycle::new(p, v).unwrap();
            let x = SVector::<f64, 2>::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
            let u = SVector::<f64, 1>::new(rng.uniform(-0.3, 0.3));
            check_jacobians(&lb, |x, u| lb.derivatives(x, u), &x, &u, "linear");

            let le = LateralErrorModel::new(p, v).unwrap();
            let x = SVector::<f64, 4>::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-0.3, 0.3),
                rng.uniform(-0.5, 0.5),
            );
            let u = SVector::<f64, 2>::new(rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5));
            check_jacobians(&le, |x, u| le.derivatives(x, u), &x, &u, "lateral error");

            let fr = FrenetKinematic::new(p).with_curvature(rng.uniform(-0.2, 0.2));
            let x = SVector::<f64, 3>::new(
                rng.uniform(0.0, 100.0),
                rng.uniform(-2.0, 2.0),
                rng.uniform(-0.5, 0.5),
            );
            let u = SVector::<f64, 2>::new(rng.uniform(-0.3, 0.3), rng.uniform(-5.0, 20.0));
            check_jacobians(&fr, |x, u| fr.derivatives(x, u), &x, &u, "Frenet");
        }
    }
}

/// Inside the input limits the CommonRoad constraints do nothing, so the
/// constrained and unconstrained dynamics coincide (and the Jacobians are
/// those of `derivatives`).
#[test]
fn constraints_inactive_inside_limits() {
    let p = VehicleParams::bmw_320i();
    let m = SingleTrack::new(p);
    let x = SVector::<f64, 7>::from([0.0, 0.0, 0.1, 5.0, 0.0, 0.1, 0.01]);
    let u = SVector::<f64, 2>::new(0.2, 3.0);
    assert_eq!(m.constrain_input(&x, &u), u);
    assert_eq!(m.derivatives(&x, &u), m.derivatives_unconstrained(&x, &u));
    check_jacobians(&m, |x, u| m.derivatives(x, u), &x, &u, "ST constrained");
}

#[test]
fn constraint_functions() {
    let p = VehicleParams::bmw_320i();
    // Steering: clipped rate, zero at the angle limit when pushing outward.
    assert_eq!(steering_constraint(0.0, 1.0, &p), 0.4);
    assert_eq!(steering_constraint(0.0, -1.0, &p), -0.4);
    assert_eq!(steering_constraint(1.066, 0.1, &p), 0.0);
    assert_eq!(steering_constraint(1.066, -0.1, &p), -0.1);
    assert_eq!(steering_constraint(-1.066, -0.1, &p), 0.0);
    // Acceleration: power limit a_max v_switch / v above v_switch.
    assert_eq!(acceleration_constraint(5.0, 20.0, &p), 11.5);
    let v = 2.0 * p.v_switch;
    assert!((acceleration_constraint(v, 20.0, &p) - 5.75).abs() < 1e-12);
    assert_eq!(acceleration_constraint(v, -20.0, &p), -11.5);
    assert_eq!(acceleration_constraint(p.v_max, 1.0, &p), 0.0);
    assert_eq!(acceleration_constraint(p.v_max, -1.0, &p), -1.0);
    assert_eq!(acceleration_constraint(p.v_min, -1.0, &p), 0.0);
}

/// With the derived stiffnesses the linear bicycle equals the CommonRoad ST
/// model linearised at straight driving with zero acceleration, after the
/// change of variables `v_y = v β`.
#[test]
fn linear_bicycle_is_linearised_single_track() {
    for p in all_presets() {
        for v in [2.0, 8.0, 30.0] {
            let (a_lb, b_lb) = LinearBicycle::new(p, v).unwrap().matrices();
            let x = SVector::<f64, 7>::from([0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0]);
            let (a, b) = SingleTrack::new(p).jacobians(&x, &SVector::zeros());
            let (r, be, d) = (st::YAW_RATE, st::BETA, st::DELTA);
            let want =
                SMatrix::<f64, 2, 2>::new(a[(be, be)], v * a[(be, r)], a[(r, be)] / v, a[(r, r)]);
            assert_mat_close(&a_lb, &want, 1e-12, "A");
            let want_b = SMatrix::<f64, 2, 1>::new(v * a[(be, d)], a[(r, d)]);
            assert_mat_close(&b_lb, &want_b, 1e-12, "B");
            // Steering rate / acceleration do not enter the lateral dynamics at a = 0 with zero state.
            assert_eq!(b[(r, 0)], 0.0);
        }
    }
}

/// The lateral-error model is the linear bicycle in path coordinates:
/// `v_y = ė_y − v_x e_ψ`, `ψ̇ = ė_ψ + ψ̇_des`, `ë_y = v̇_y + v_x ė_ψ`,
/// `ë_ψ = ψ̈` (constant `ψ̇_des`).
#[test]
fn lateral_error_model_is_linear_bicycle_in_path_coordinates() {
    let mut rng = Rng(42);
    for p in all_presets() {
        for _ in 0..10 {
            let vx = rng.uniform(1.0, 30.0);
            let lb = LinearBicycle::new(p, vx).unwrap();
            let le = LateralErrorModel::new(p, vx).unwrap();
            let e = SVector::<f64, 4>::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-0.2, 0.2),
                rng.uniform(-0.3, 0.3),
            );
            let delta = rng.uniform(-0.2, 0.2);
            let r_des = rng.uniform(-0.5, 0.5);
            let de = le.derivatives(&e, &SVector::<f64, 2>::new(delta, r_des));
            let xb = SVector::<f64, 2>::new(e[1] - vx * e[2], e[3] + r_des);
            let dxb = lb.derivatives(&xb, &SVector::<f64, 1>::new(delta));
            let want = SVector::<f64, 4>::new(e[1], dxb[0] + vx * e[3], e[3], dxb[1]);
            for i in 0..4 {
                assert!(
                    (de[i] - want[i]).abs() < 1e-9 * want[i].abs().max(1.0),
                    "{i}: {} vs {}",
                    de[i],
                    want[i]
                );
            }
        }
    }
}

/// Frenet coordinates `(s, e_y, e_ψ)` of a rear-axle pose with respect to a
/// circle of curvature `kappa` through the origin with heading +x.
fn circle_frenet(kappa: f64, pose: [f64; 3]) -> [f64; 3] {
    let sigma = kappa.signum();
    let r = 1.0 / kappa.abs();
    let (dx, dy) = (pose[0], pose[1] - sigma * r);
    let phi = dy.atan2(dx);
    let phi0 = -sigma * std::f64::consts::FRAC_PI_2;
    let s = sigma * r * (phi - phi0);
    let e_y = sigma * (r - dx.hypot(dy));
    let e_psi = pose[2] - (phi + sigma * std::f64::consts::FRAC_PI_2);
    [s, e_y, e_psi]
}

/// The Frenet model equals the rear-axle kinematic bicycle seen from a
/// circular path: d/dt of the exact Frenet coordinates along the KS flow.
#[test]
fn frenet_model_matches_kinematic_bicycle_on_circle() {
    let mut rng = Rng(7);
    let p = VehicleParams::bmw_320i();
    let ks = KinematicBicycle::new(p);
    for kappa in [0.05, -0.05, 0.2, -0.01] {
        let fr = FrenetKinematic::new(p).with_curvature(kappa);
        for _ in 0..10 {
            let pose = [
                rng.uniform(-1.0, 1.0),
                rng.uniform(-0.8, 0.8),
                rng.uniform(-0.4, 0.4),
            ];
            let delta = rng.uniform(-0.3, 0.3);
            let v = rng.uniform(-5.0, 20.0);
            let x = SVector::<f64, 5>::new(pose[0], pose[1], delta, v, pose[2]);
            let f = ks.derivatives(&x, &SVector::zeros());
            let h = 1e-6;
            let plus = circle_frenet(
                kappa,
                [pose[0] + h * f[0], pose[1] + h * f[1], pose[2] + h * f[4]],
            );
            let minus = circle_frenet(
                kappa,
                [pose[0] - h * f[0], pose[1] - h * f[1], pose[2] - h * f[4]],
            );
            let q = circle_frenet(kappa, pose);
            let d = fr.derivatives(
                &SVector::<f64, 3>::new(q[0], q[1], q[2]),
                &SVector::<f64, 2>::new(delta, v),
            );
            for i in 0..3 {
                let want = (plus[i] - minus[i]) / (2.0 * h);
                assert!(
                    (d[i] - want).abs() < 1e-6 * want.abs().max(1.0),
                    "kappa {kappa}, {i}: {} vs {want}",
                    d[i]
                );
            }
        }
    }
}

#[test]
fn frenet_safe_branch_beyond_centre_of_curvature() {
    let fr = FrenetKinematic::new(VehicleParams::f1tenth()).with_curvature(0.5);
    // e_y = 2 m is the centre of curvature, 3 m lies beyond it.
    for e_y in [2.0, 3.0] {
        let x = SVector::<f64, 3>::new(0.0, e_y, 0.1);
        let u = SVector::<f64, 2>::new(0.1, 2.0);
        let f = fr.try_derivatives(&x, &u).unwrap();
        let expected_s_dot = 2.0 * 0.1f64.cos() / frenet::MIN_DENOMINATOR;
        assert!((f[frenet::S] - expected_s_dot).abs() < 1e-9 * expected_s_dot);
        let (a, b) = fr.jacobians(&x, &u);
        assert!(a.iter().chain(b.iter()).all(|v| v.is_finite()));
        assert_eq!(a[(frenet::S, frenet::E_Y)], 0.0);
    }
    let bad = FrenetKinematic::new(VehicleParams::f1tenth()).with_curvature(f64::NAN);
    assert_eq!(
        bad.try_derivatives(&SVector::zeros(), &SVector::zeros()),
        Err(VehicleError::NonFinite { what: "curvature" })
    );
}

#[test]
fn speed_dependent_constructors_reject_tiny_speed() {
    let p = VehicleParams::f1tenth();
    for v in [0.0, 5e-4, -5e-4, f64::NAN, f64::INFINITY] {
        for r in [
            LinearBicycle::new(p, v).map(|_| ()),
            LateralErrorModel::new(p, v).map(|_| ()),
        ] {
            assert_eq!(invalid_name(r), "v_x");
        }
    }
    assert!(LinearBicycle::new(p, -2.0).is_ok());
    let mut lb = LinearBicycle::new(p, 2.0).unwrap();
    let before = lb;
    assert!(lb.set_speed(0.0).is_err());
    assert_eq!(lb, before);
    let mut le = LateralErrorModel::new(p, 2.0).unwrap();
    le.set_speed(4.0).unwrap();
    assert_eq!(
        le.matrices(),
        LateralErrorModel::new(p, 4.0).unwrap().matrices()
    );
}

#[test]
fn non_finite_state_or_input_is_an_error_not_a_panic() {
    let p = VehicleParams::bmw_320i();
    let st = SingleTrack::new(p);
    let mut x = SVector::<f64, 7>::from([0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0]);
    let u = SVector::<f64, 2>::new(0.0, 0.0);
    assert!(st.try_derivatives(&x, &u).is_ok());
    x[st::BETA] = f64::NAN;
    assert_eq!(
        st.try_derivatives(&x, &u),
        Err(VehicleError::NonFinite { what: "state" })
    );
    // Unchecked derivatives propagate NaN without panicking.
    assert!(st.derivatives(&x, &u).iter().any(|v| v.is_nan()));
    x[st::V] = f64::NAN;
    let _ = st.derivatives(&x, &u);
    let _ = st.jacobians(&x, &u);

    let x = SVector::<f64, 5>::new(0.0, 0.0, 0.0, 10.0, 0.0);
    let u_bad = SVector::<f64, 2>::new(f64::INFINITY, 0.0);
    let ks = KinematicBicycle::new(p);
    assert_eq!(
        ks.try_derivatives(&x, &u_bad),
        Err(VehicleError::NonFinite { what: "input" })
    );
    assert_eq!(
        KinematicBicycleCog::new(p).try_derivatives(&x, &u_bad),
        Err(VehicleError::NonFinite { what: "input" })
    );
    let lb = LinearBicycle::new(p, 10.0).unwrap();
    assert_eq!(
        lb.try_derivatives(&SVector::<f64, 2>::new(f64::NAN, 0.0), &SVector::zeros()),
        Err(VehicleError::NonFinite { what: "state" })
    );
    let le = LateralErrorModel::new(p, 10.0).unwrap();
    assert_eq!(
        try_derivatives(
            &le,
            &SVector::zeros(),
            &SVector::<f64, 2>::new(0.0, f64::NAN)
        ),
        Err(VehicleError::NonFinite { what: "input" })
    );
    // A finite state that makes the unvalidated model divide by zero is
    // reported as a non-finite derivative.
    let mut bad = p;
    bad.yaw_inertia = 0.0;
    let st_bad = SingleTrack::new(bad);
    let x = SVector::<f64, 7>::from([0.0, 0.0, 0.1, 10.0, 0.0, 0.1, 0.0]);
    assert_eq!(
        st_bad.try_derivatives(&x, &u),
        Err(VehicleError::NonFinite { what: "derivative" })
    );
}

/// Below 0.1 m/s the ST model's first five derivatives are those of the
/// kinematic CoG model; at and above it they are not.
#[test]
fn single_track_low_speed_uses_kinematic_cog_model() {
    let p = VehicleParams::ford_escort();
    let st_m = SingleTrack::new(p);
    let cog = KinematicBicycleCog::try_new(p).unwrap();
    let u = SVector::<f64, 2>::new(0.1, 1.0);
    for (v, low) in [(0.05, true), (-0.099, true), (0.1, false), (3.0, false)] {
        let x = SVector::<f64, 7>::from([1.0, 2.0, 0.3, v, 0.4, 0.2, 0.1]);
        let f = st_m.derivatives(&x, &u);
        let g = cog.derivatives(&x.fixed_rows::<5>(0).into_owned(), &u);
        let same = (0..5).all(|i| (f[i] - g[i]).abs() < 1e-15);
        assert_eq!(same, low, "v = {v}");
    }
}
