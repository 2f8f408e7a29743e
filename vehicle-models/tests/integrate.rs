//! Integrators against analytic solutions: convergence orders, adaptive
//! accuracy and error handling.
#![allow(clippy::unwrap_used)]

use nalgebra::{SMatrix, SVector, Vector1, Vector2, Vector3};
use vehicle_models::integrate::{
    dopri5, dopri5_tv, euler_step, rk4_fixed, rk4_step, try_euler_step, try_rk4_step,
    AdaptiveOptions,
};
use vehicle_models::{Model, VehicleError};

/// Damped oscillator x'' + 2ζω x' + ω² x = ω² u.
struct Oscillator {
    omega: f64,
    zeta: f64,
}

impl Model<2, 1> for Oscillator {
    fn derivatives(&self, x: &Vector2<f64>, u: &Vector1<f64>) -> Vector2<f64> {
        let w = self.omega;
        Vector2::new(
            x[1],
            -w * w * x[0] - 2.0 * self.zeta * w * x[1] + w * w * u[0],
        )
    }
    fn jacobians(
        &self,
        _x: &Vector2<f64>,
        _u: &Vector1<f64>,
    ) -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
        let w = self.omega;
        (
            SMatrix::<f64, 2, 2>::new(0.0, 1.0, -w * w, -2.0 * self.zeta * w),
            SMatrix::<f64, 2, 1>::new(0.0, w * w),
        )
    }
}

/// Analytic underdamped solution from x(0) = 0, x'(0) = 0 with unit step input.
fn oscillator_exact(o: &Oscillator, t: f64) -> Vector2<f64> {
    let (w, z) = (o.omega, o.zeta);
    let wd = w * (1.0 - z * z).sqrt();
    let e = (-z * w * t).exp();
    let x = 1.0 - e * ((wd * t).cos() + z * w / wd * (wd * t).sin());
    let v = e * (w * w / wd) * (wd * t).sin();
    Vector2::new(x, v)
}

/// Unicycle at speed v and curvature κ: (x, y, ψ); input u = [v].
struct Unicycle {
    kappa: f64,
}

impl Model<3, 1> for Unicycle {
    fn derivatives(&self, x: &Vector3<f64>, u: &Vector1<f64>) -> Vector3<f64> {
        Vector3::new(u[0] * x[2].cos(), u[0] * x[2].sin(), u[0] * self.kappa)
    }
    fn jacobians(
        &self,
        x: &Vector3<f64>,
        u: &Vector1<f64>,
    ) -> (SMatrix<f64, 3, 3>, SMatrix<f64, 3, 1>) {
        let mut a = SMatrix::<f64, 3, 3>::zeros();
        a[(0, 2)] = -u[0] * x[2].sin();
        a[(1, 2)] = u[0] * x[2].cos();
        (
            a,
            SMatrix::<f64, 3, 1>::new(x[2].cos(), x[2].sin(), self.kappa),
        )
    }
}

/// Exact circle from the origin with heading 0.
fn unicycle_exact(k: f64, v: f64, t: f64) -> Vector3<f64> {
    let psi = v * k * t;
    Vector3::new(psi.sin() / k, (1.0 - psi.cos()) / k, psi)
}

fn integrate_fixed<const NX: usize, const NU: usize>(
    m: &impl Model<NX, NU>,
    x0: SVector<f64, NX>,
    u: SVector<f64, NU>,
    t_end: f64,
    n: usize,
    rk4: bool,
) -> SVector<f64, NX> {
    let dt = t_end / n as f64;
    let mut x = x0;
    for _ in 0..n {
        x = if rk4 {
            rk4_step(m, &x, &u, dt)
        } else {
            euler_step(m, &x, &u, dt)
        };
    }
    x
}

#[test]
fn rk4_is_fourth_order_on_oscillator() {
    let o = Oscillator {
        omega: 3.0,
        zeta: 0.2,
    };
    let t = 2.0;
    let exact = oscillator_exact(&o, t);
    let mut prev = None;
    for n in [20, 40, 80, 160] {
        let x = integrate_fixed(&o, Vector2::zeros(), Vector1::new(1.0), t, n, true);
        let e = (x - exact).norm();
        if let Some(p) = prev {
            let ratio: f64 = p / e;
            assert!((ratio - 16.0).abs() < 1.5, "n={n}: ratio {ratio}");
        }
        prev = Some(e);
    }
}

#[test]
fn rk4_is_fourth_order_on_unicycle_circle() {
    let m = Unicycle { kappa: 0.5 };
    let (v, t) = (2.0, 3.0);
    let exact = unicycle_exact(0.5, v, t);
    let e1 = (integrate_fixed(&m, Vector3::zeros(), Vector1::new(v), t, 30, true) - exact).norm();
    let e2 = (integrate_fixed(&m, Vector3::zeros(), Vector1::new(v), t, 60, true) - exact).norm();
    let ratio = e1 / e2;
    assert!((ratio - 16.0).abs() < 1.5, "ratio {ratio}");
    // rk4_fixed is the same loop with checks.
    let f = rk4_fixed(&m, &Vector3::zeros(), &Vector1::new(v), t / 60.0, 60).unwrap();
    assert!(
        (f - integrate_fixed(&m, Vector3::zeros(), Vector1::new(v), t, 60, true)).norm() < 1e-14
    );
}

#[test]
fn euler_is_first_order() {
    let o = Oscillator {
        omega: 3.0,
        zeta: 0.2,
    };
    let t = 1.0;
    let exact = oscillator_exact(&o, t);
    let e1 =
        (integrate_fixed(&o, Vector2::zeros(), Vector1::new(1.0), t, 2000, false) - exact).norm();
    let e2 =
        (integrate_fixed(&o, Vector2::zeros(), Vector1::new(1.0), t, 4000, false) - exact).norm();
    let ratio = e1 / e2;
    assert!((ratio - 2.0).abs() < 0.05, "ratio {ratio}");
}

#[test]
fn dopri5_reaches_tolerance_on_analytic_problems() {
    let o = Oscillator {
        omega: 3.0,
        zeta: 0.2,
    };
    let opts = AdaptiveOptions::default();
    for &t in &[0.37, 1.0, 5.0] {
        let x = dopri5(&o, &Vector2::zeros(), &Vector1::new(1.0), t, &opts).unwrap();
        assert!((x - oscillator_exact(&o, t)).norm() < 1e-9, "t={t}");
    }
    let m = Unicycle { kappa: -0.8 };
    let x = dopri5(&m, &Vector3::zeros(), &Vector1::new(3.0), 4.0, &opts).unwrap();
    assert!((x - unicycle_exact(-0.8, 3.0, 4.0)).norm() < 1e-9);
    // Looser tolerance -> larger (but still bounded) error: the control is real.
    let loose = AdaptiveOptions {
        rtol: 1e-4,
        atol: 1e-6,
        ..opts
    };
    let xl = dopri5(&o, &Vector2::zeros(), &Vector1::new(1.0), 5.0, &loose).unwrap();
    let el = (xl - oscillator_exact(&o, 5.0)).norm();
    assert!(el < 1e-3 && el > 1e-11, "loose error {el}");
    // t_end = 0 returns the initial state.
    let x0 = Vector2::new(0.3, -0.1);
    assert_eq!(dopri5(&o, &x0, &Vector1::new(1.0), 0.0, &opts).unwrap(), x0);
}

#[test]
fn dopri5_time_varying_input() {
    // ẋ = u(t) = cos t  ->  x(t) = sin t.
    struct Integrator;
    impl Model<1, 1> for Integrator {
        fn derivatives(&self, _x: &Vector1<f64>, u: &Vector1<f64>) -> Vector1<f64> {
            *u
        }
        fn jacobians(
            &self,
            _x: &Vector1<f64>,
            _u: &Vector1<f64>,
        ) -> (SMatrix<f64, 1, 1>, SMatrix<f64, 1, 1>) {
            (SMatrix::zeros(), SMatrix::identity())
        }
    }
    let x = dopri5_tv(
        &Integrator,
        &Vector1::zeros(),
        |t| Vector1::new(t.cos()),
        2.5,
        &AdaptiveOptions::default(),
    )
    .unwrap();
    assert!((x[0] - 2.5f64.sin()).abs() < 1e-10);
}

/// ẋ = x², finite-time blow-up at t = 1/x0.
struct BlowUp;
impl Model<1, 1> for BlowUp {
    fn derivatives(&self, x: &Vector1<f64>, _u: &Vector1<f64>) -> Vector1<f64> {
        Vector1::new(x[0] * x[0])
    }
    fn jacobians(
        &self,
        x: &Vector1<f64>,
        _u: &Vector1<f64>,
    ) -> (SMatrix<f64, 1, 1>, SMatrix<f64, 1, 1>) {
        (
            SMatrix::<f64, 1, 1>::from_element(2.0 * x[0]),
            SMatrix::zeros(),
        )
    }
}

#[test]
fn bad_input_is_error_never_nan() {
    let o = Oscillator {
        omega: 1.0,
        zeta: 0.1,
    };
    let opts = AdaptiveOptions::default();
    let nan2 = Vector2::new(f64::NAN, 0.0);
    let u = Vector1::new(0.0);
    assert!(matches!(
        dopri5(&o, &nan2, &u, 1.0, &opts),
        Err(VehicleError::NonFinite { .. })
    ));
    assert!(dopri5(&o, &Vector2::zeros(), &Vector1::new(f64::NAN), 1.0, &opts).is_err());
    assert!(dopri5(&o, &Vector2::zeros(), &u, -1.0, &opts).is_err());
    assert!(dopri5(&o, &Vector2::zeros(), &u, f64::INFINITY, &opts).is_err());
    // Too many steps.
    let few = AdaptiveOptions {
        max_steps: 3,
        ..opts
    };
    assert!(matches!(
        dopri5(&o, &Vector2::new(1.0, 0.0), &u, 100.0, &few),
        Err(VehicleError::InvalidParameter {
            name: "max_steps",
            ..
        })
    ));
    // Blow-up: step-size underflow (or step limit), not NaN or infinity.
    let r = dopri5(&BlowUp, &Vector1::new(1.0), &Vector1::zeros(), 2.0, &opts);
    assert!(
        matches!(r, Err(VehicleError::InvalidParameter { .. })),
        "{r:?}"
    );
    // Invalid options.
    for bad in [
        AdaptiveOptions { rtol: 0.0, ..opts },
        AdaptiveOptions { atol: -1.0, ..opts },
        AdaptiveOptions {
            h_init: 0.0,
            ..opts
        },
        AdaptiveOptions { h_min: 0.0, ..opts },
        AdaptiveOptions {
            h_max: 1e-20,
            ..opts
        },
        AdaptiveOptions {
            max_steps: 0,
            ..opts
        },
    ] {
        assert!(bad.validate().is_err(), "{bad:?}");
        assert!(dopri5(&o, &Vector2::zeros(), &u, 1.0, &bad).is_err());
    }
    assert!(AdaptiveOptions::default().validate().is_ok());
    // Checked fixed steps.
    assert!(try_rk4_step(&o, &nan2, &u, 0.1).is_err());
    assert!(try_rk4_step(&o, &Vector2::zeros(), &u, 0.0).is_err());
    assert!(try_euler_step(&o, &Vector2::zeros(), &u, -0.1).is_err());
    assert!(try_euler_step(&o, &Vector2::zeros(), &Vector1::new(f64::INFINITY), 0.1).is_err());
    assert!(try_rk4_step(&BlowUp, &Vector1::new(1e200), &Vector1::zeros(), 1.0).is_err());
    let ok = try_rk4_step(&o, &Vector2::new(1.0, 0.0), &u, 0.01).unwrap();
    assert_eq!(ok, rk4_step(&o, &Vector2::new(1.0, 0.0), &u, 0.01));
    assert!(rk4_fixed(&BlowUp, &Vector1::new(1.0), &Vector1::zeros(), 0.5, 10).is_err());
}
