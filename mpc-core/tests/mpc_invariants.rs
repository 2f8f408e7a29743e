//! Invariants of the lateral MPC that hold exactly, whatever the tuning.
//!
//! 1. On a straight road with no active constraint, the MPC's first input
//!    equals the infinite-horizon LQR law of its own prediction model and
//!    weights. With the steering-rate penalty this is the LQR of the
//!    input-augmented model `z = [x; u_prev]` (cross-term DARE, solved here
//!    by `mpc_core::riccati::dare`, which is checked against scipy in
//!    `tests/riccati.rs`, after the textbook cross-term transformation). It
//!    holds for both prediction models, time and distance stages, and every
//!    horizon length (the terminal cost is the exact cost-to-go).
//! 2. On a constant-radius bend, the MPC driving its own prediction model as
//!    the plant (the nonlinear kinematic CoG bicycle with steering lag, or
//!    the linear dynamic error model with lag), behind the input delay it
//!    compensates, settles at zero lateral error: the equilibrium reference
//!    is the curvature feedforward. Observer off, so this is the
//!    feedforward alone.
#![allow(clippy::unwrap_used)]

mod lqr_law;
use lqr_law::augmented_lqr;

use mpc_core::mpc::{
    Discretization, DynamicErrorModel, KinematicErrorModel, LateralMpc, MpcConfig, MpcWeights,
    PredictionModel,
};
use mpc_core::{Controller, SolveStatus, VehicleState};
use nalgebra::{SMatrix, SVector};
use vehicle_models::discretize::zoh;
use vehicle_models::{Path, VehicleParams};

fn base_config(model: PredictionModel, disc: Discretization, horizon: usize) -> MpcConfig {
    MpcConfig {
        model,
        discretization: disc,
        horizon,
        // Nothing may be active: wide limits, no time budget.
        steer_max: 1.0,
        steer_rate_max: 1e3,
        time_budget_s: f64::INFINITY,
        weights: MpcWeights {
            q_ey: 2.0,
            q_epsi: 0.7,
            q_ey_dot: 0.1,
            q_epsi_dot: 0.02,
            r_delta_ff: 0.2,
            r_ddelta: 1.5,
        },
        observer: None,
        v_ref: 2.0,
        ..MpcConfig::default()
    }
}

const TAU: f64 = 0.08;

fn discretizations() -> [Discretization; 2] {
    [
        Discretization::Time {
            dt: 0.05,
            min_lookahead: 0.0,
        },
        Discretization::Distance {
            ds: 0.12,
            v_min: 0.5,
        },
    ]
}

/// Stage time the MPC uses at speed `v` on a straight.
fn stage_dt(d: &Discretization, v: f64) -> f64 {
    match *d {
        Discretization::Time { dt, .. } => dt,
        Discretization::Distance { ds, .. } => ds / v,
    }
}

#[test]
fn straight_road_first_input_is_the_augmented_lqr_law() {
    let params = VehicleParams::f1tenth();
    let path = Path::straight([-10.0, 0.0], 0.0, 200.0).unwrap();
    let v = 2.0;
    let state = VehicleState {
        x: 0.0,
        y: 0.05,
        yaw: 0.03,
        v,
        v_y: 0.01,
        yaw_rate: 0.05,
        steer: 0.02,
    };
    let dt = 1.0 / 30.0;
    let mut checked = 0;
    for disc in discretizations() {
        for horizon in [1, 4, 20, 35] {
            // Kinematic.
            let cfg = base_config(
                PredictionModel::Kinematic {
                    steer_time_constant: TAU,
                },
                disc,
                horizon,
            );
            let w = cfg.weights;
            let mut mpc = LateralMpc::new(cfg).unwrap();
            let u = mpc.step(&state, &path, dt).unwrap().steer;
            assert_eq!(mpc.diagnostics().status, SolveStatus::Unconstrained);
            let m = KinematicErrorModel {
                wheelbase: params.wheelbase(),
                l_r: params.l_r,
                tau: TAU,
            };
            let st = m.stage(v, 0.0, stage_dt(&disc, v)).unwrap();
            let x = SVector::<f64, 3>::from_column_slice(mpc.initial_state());
            assert_eq!(x, SVector::from([0.05, 0.03, 0.02]));
            let q = SVector::from([w.q_ey, w.q_epsi, 0.0]);
            let u_lqr = augmented_lqr::<3, 4>(&st.a, &st.b, &q, &w, &x, state.steer);
            assert!(
                (u - u_lqr).abs() < 1e-6,
                "kinematic {disc:?} N={horizon}: mpc {u} lqr {u_lqr}"
            );
            // Dynamic.
            let cfg = base_config(
                PredictionModel::Dynamic {
                    steer_time_constant: TAU,
                },
                disc,
                horizon,
            );
            let mut mpc = LateralMpc::new(cfg).unwrap();
            let u = mpc.step(&state, &path, dt).unwrap().steer;
            assert_eq!(mpc.diagnostics().status, SolveStatus::Unconstrained);
            let mut m = DynamicErrorModel::new(params, TAU).unwrap();
            let st = m.stage(v, 0.0, stage_dt(&disc, v)).unwrap();
            let x = SVector::<f64, 5>::from_column_slice(mpc.initial_state());
            let expect = SVector::from([
                0.05,
                0.01 * 0.03f64.cos() + v * 0.03f64.sin(),
                0.03,
                0.05,
                0.02,
            ]);
            assert!((x - expect).norm() < 1e-12);
            let q = SVector::from([w.q_ey, w.q_ey_dot, w.q_epsi, w.q_epsi_dot, 0.0]);
            let u_lqr = augmented_lqr::<5, 6>(&st.a, &st.b, &q, &w, &x, state.steer);
            assert!(
                (u - u_lqr).abs() < 1e-6,
                "dynamic {disc:?} N={horizon}: mpc {u} lqr {u_lqr}"
            );
            assert!(u_lqr.abs() > 1e-3, "the test state must ask for steering");
            checked += 2;
        }
    }
    assert_eq!(checked, 16);
}

/// The plant of the bend test: the MPC's own model (before linearisation
/// for the kinematic one), simulated with `SUB` substeps per control period
/// and a pure input delay of `DELAY` substeps.
const SUB: usize = 12;
const DELAY: usize = 9;

/// Exact discrete plant `(A, [B c], e, s)` of the dynamic error model.
type DynamicPlant = (SMatrix<f64, 5, 5>, SMatrix<f64, 5, 2>, SVector<f64, 5>, f64);

struct OwnPlant {
    path: Path,
    kappa: f64,
    v: f64,
    /// Kinematic: [X, Y, ψ, δ] of the CoG; dynamic: [e_y, ė_y, e_ψ, ė_ψ, δ] and s.
    kin: Option<(KinematicErrorModel, [f64; 4])>,
    dynamic: Option<DynamicPlant>,
    queue: std::collections::VecDeque<f64>,
}

impl OwnPlant {
    fn state(&self) -> VehicleState {
        if let Some((m, [x, y, psi, delta])) = &self.kin {
            let beta = (m.l_r * delta.tan() / m.wheelbase).atan();
            VehicleState {
                x: *x,
                y: *y,
                yaw: *psi,
                v: self.v * beta.cos(),
                v_y: self.v * beta.sin(),
                yaw_rate: self.v * beta.cos() * delta.tan() / m.wheelbase,
                steer: *delta,
            }
        } else {
            let (_, _, e, s) = self.dynamic.as_ref().unwrap();
            let p = self.path.sample(*s);
            let (sn, cn) = p.heading.sin_cos();
            let v = self.v;
            VehicleState {
                x: p.x - sn * e[0],
                y: p.y + cn * e[0],
                yaw: p.heading + e[2],
                v,
                v_y: (e[1] - v * e[2].sin()) / e[2].cos(),
                yaw_rate: e[3] + v * self.kappa,
                steer: e[4],
            }
        }
    }

    /// One control period `dt` with command `u`.
    fn advance(&mut self, u: f64, dt: f64) {
        let h = dt / SUB as f64;
        for _ in 0..SUB {
            self.queue.push_back(u);
            let ua = self.queue.pop_front().unwrap();
            if let Some((m, st)) = &mut self.kin {
                // RK4 of the kinematic CoG bicycle with steering lag.
                let (v, l, lr, tau) = (self.v, m.wheelbase, m.l_r, m.tau);
                let f = |s: [f64; 4]| {
                    let beta = (lr * s[3].tan() / l).atan();
                    [
                        v * (s[2] + beta).cos(),
                        v * (s[2] + beta).sin(),
                        v * beta.cos() * s[3].tan() / l,
                        (ua - s[3]) / tau,
                    ]
                };
                let add = |a: [f64; 4], b: [f64; 4], c: f64| {
                    [
                        a[0] + c * b[0],
                        a[1] + c * b[1],
                        a[2] + c * b[2],
                        a[3] + c * b[3],
                    ]
                };
                let k1 = f(*st);
                let k2 = f(add(*st, k1, h / 2.0));
                let k3 = f(add(*st, k2, h / 2.0));
                let k4 = f(add(*st, k3, h));
                for i in 0..4 {
                    st[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            } else {
                let (ad, bd, e, s) = self.dynamic.as_mut().unwrap();
                *e = *ad * *e + bd.column(0) * ua + bd.column(1);
                *s += self.v * h;
            }
        }
    }
}

/// Drives `cfg`'s MPC around a circle of radius `radius` at speed `v` with
/// its own model as the plant; returns the tail of |e_y| (m).
fn own_model_on_bend(cfg: MpcConfig, radius: f64, v: f64, seconds: f64) -> f64 {
    let dt = 1.0 / 30.0;
    let path = Path::circle([0.0, 0.0], radius, 0.0, true).unwrap();
    let kappa = 1.0 / radius;
    let p = cfg.params;
    let tau = cfg.model.steer_time_constant();
    let (kin, dynamic) = match cfg.model {
        PredictionModel::Kinematic { .. } => {
            let m = KinematicErrorModel {
                wheelbase: p.wheelbase(),
                l_r: p.l_r,
                tau,
            };
            // Start on the circle, heading along it, straight wheels.
            (
                Some((m, [radius, 0.0, std::f64::consts::FRAC_PI_2, 0.0])),
                None,
            )
        }
        _ => {
            let mut m = DynamicErrorModel::new(p, tau).unwrap();
            let c = m.continuous(v, kappa).unwrap();
            let bw = SMatrix::<f64, 5, 2>::from_columns(&[c.b, c.c]);
            let (ad, bd) = zoh::<5, 2, 7>(&c.a, &bw, dt / SUB as f64).unwrap();
            (None, Some((ad, bd, SVector::zeros(), 0.0)))
        }
    };
    let mut plant = OwnPlant {
        path: path.clone(),
        kappa,
        v,
        kin,
        dynamic,
        queue: std::iter::repeat_n(0.0, DELAY).collect(),
    };
    let mut mpc = LateralMpc::new(MpcConfig {
        delay_s: DELAY as f64 * dt / SUB as f64,
        ..cfg
    })
    .unwrap();
    let steps = (seconds / dt) as usize;
    let mut tail: f64 = 0.0;
    for k in 0..steps {
        let st = plant.state();
        let cmd = mpc.step(&st, &path, dt).unwrap();
        if k >= steps - 30 {
            tail = tail.max(mpc.diagnostics().e_y.abs());
        }
        plant.advance(cmd.steer, dt);
    }
    tail
}

#[test]
fn own_model_on_a_bend_settles_at_zero_lateral_error() {
    let cases = [
        ("1:10", VehicleParams::f1tenth(), 5.0, 1.5, 0.15),
        ("full", VehicleParams::ford_escort(), 60.0, 15.0, 1.1),
    ];
    for (name, params, radius, v, ds) in cases {
        for model in [
            PredictionModel::Kinematic {
                steer_time_constant: TAU,
            },
            PredictionModel::Dynamic {
                steer_time_constant: TAU,
            },
        ] {
            for disc in [
                Discretization::Time {
                    dt: 0.05,
                    min_lookahead: 0.0,
                },
                Discretization::Distance { ds, v_min: 0.5 },
            ] {
                let cfg = MpcConfig {
                    model,
                    discretization: disc,
                    params,
                    steer_max: params.steer_max,
                    steer_rate_max: params.steer_rate_max,
                    observer: None,
                    time_budget_s: f64::INFINITY,
                    v_ref: v,
                    speed: mpc_core::speed::SpeedConfig {
                        v_max: 2.0 * v,
                        lat_accel_max: 20.0,
                        ..Default::default()
                    },
                    ..MpcConfig::default()
                };
                let tail = own_model_on_bend(cfg, radius, v, 20.0);
                assert!(
                    tail < 1e-6,
                    "{name} {model:?} {disc:?}: steady |e_y| = {tail:e} m"
                );
            }
        }
    }
}
