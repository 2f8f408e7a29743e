//! What no controller can beat: a lower bound on the lateral RMSE of the
//! recovery from an initial offset on a straight road, for a given yaw
//! smoothness (RMS yaw acceleration, the seed's second metric).
//!
//! # The bound
//!
//! On a straight road at constant speed `v`, the CommonRoad single-track
//! plant linearised about straight driving is Rajamani's lateral-error
//! model (`vehicle_models::models::LateralErrorModel`; state
//! `x = [e_y, ė_y, e_ψ, ė_ψ]` at the CoG, input the steering angle `δ`).
//! Its yaw acceleration is a state-and-input function, `ψ̈ = a₃ᵀ x + b₃ δ`
//! (the model's last row). For every ρ > 0 and every steering history,
//!
//! ```text
//! ∫₀ᵀ e_y² dt + ρ ∫₀ᵀ ψ̈² dt ≥ J_T(ρ) = x₀ᵀ P_T(ρ) x₀,
//! ```
//!
//! the optimal cost of the linear-quadratic problem with that cost
//! (`P_T` from the Riccati differential equation over `[0, T]` with zero
//! terminal cost). So a run of duration `T` whose `∫ψ̈² ≤ Y` has
//! `∫e_y² ≥ J_T(ρ) − ρ Y` for every ρ, and `RMSE ≥ √((J_T(ρ) − ρY) / T)`.
//! The ρ used is the one whose infinite-horizon optimum (the stabilising
//! CARE solution, `mpc_core::care`) has `∫ψ̈² = Y`, the maximiser of the
//! dual as `T → ∞`; any ρ gives a valid bound.
//!
//! # What it assumes
//!
//! - The steering angle is free: the servo's lag, delay, rate and angle
//!   limits, the camera and its latency are relaxed away. A real loop can
//!   only do worse, so the bound holds for every controller of the testbed.
//! - The plant is the linearisation: small heading errors and slip angles
//!   (at the 1:10 straight's 0.16 m offset the heading stays below about
//!   0.15 rad, where `sin` differs from its argument by 0.4 %), constant
//!   speed.
//! - The testbed's metrics are sampled: RMS yaw acceleration by forward
//!   differences of the yaw rate at the control rate, which average `ψ̈`
//!   over each period and so can only lower it. A run can therefore sit a
//!   few per cent below the continuous bound; the tests allow 3 %.

use mpc_core::care::{care, lyapunov, ContinuousRiccati};
use nalgebra::{Matrix1, Matrix4, RowVector4, Vector4};
use vehicle_models::models::lateral_error::{LateralErrorModel, E_PSI, E_Y};
use vehicle_models::VehicleParams;

use crate::scenario::{Scenario, SpeedProfile};
use crate::TestbedError;

/// Range of `log10 ρ` searched (ρ: the weight of `ψ̈²` against `e_y²`,
/// m² s⁴/rad²).
const LOG_RHO_RANGE: (f64, f64) = (-14.0, 8.0);
/// Bisection steps on `log10 ρ` (the range to 1e-16 of a decade).
const BISECTION_STEPS: usize = 60;
/// Longest integration step of the Riccati differential equation, s.
const RDE_STEP_S: f64 = 5e-4;
/// Longest run the finite-horizon cost integrates, s (beyond it the
/// infinite-horizon `P` is used: the Riccati solution converges to it at
/// twice the closed loop's slowest rate).
const RDE_MAX_T_S: f64 = 600.0;

/// The recovery problem: the car at `speed_mps` on a straight road, starting
/// `e_y0_m` left of the centre line with heading error `e_psi0_rad`, moving
/// straight (`ė_y = ė_ψ = 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoveryProblem {
    /// The car.
    pub params: VehicleParams,
    /// Constant speed, m/s (≥ 0.1).
    pub speed_mps: f64,
    /// Initial lateral offset of the CoG, m (left positive).
    pub e_y0_m: f64,
    /// Initial heading error, rad (left positive).
    pub e_psi0_rad: f64,
}

impl Default for RecoveryProblem {
    /// The seed experiment's 1:10 `straight`: 1.5 m/s, 0.16 m left, heading 0.
    fn default() -> Self {
        Self {
            params: VehicleParams::f1tenth(),
            speed_mps: 1.5,
            e_y0_m: 0.16,
            e_psi0_rad: 0.0,
        }
    }
}

/// `(A, b, a₃ᵀ, b₃)` of [`RecoveryProblem::model`].
type Linear = (Matrix4<f64>, Vector4<f64>, RowVector4<f64>, f64);

/// One point of the infinite-horizon optimum for a weight ρ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontPoint {
    /// Weight of `ψ̈²` against `e_y²`, m² s⁴/rad².
    pub rho: f64,
    /// `∫₀^∞ e_y² dt` of the optimal trajectory, m² s.
    pub int_e_y_sq: f64,
    /// `∫₀^∞ ψ̈² dt` of the optimal trajectory, rad²/s³.
    pub int_yaw_accel_sq: f64,
    /// The optimal cost `x₀ᵀ P x₀ = int_e_y_sq + rho · int_yaw_accel_sq`.
    pub cost: f64,
    /// Slowest decay rate of the optimal closed loop, 1/s (the largest real
    /// part of its eigenvalues, negated).
    pub decay_rate: f64,
}

/// A lower bound on the lateral RMSE of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoveryBound {
    /// No run of this duration and yaw smoothness has a lower lateral RMSE, m.
    pub rmse_lateral_m: f64,
    /// The weight whose dual value it is, m² s⁴/rad².
    pub rho: f64,
}

impl RecoveryProblem {
    /// The recovery problem of a scenario on a straight road at a constant
    /// speed (its car, speed and initial offset); `Ok(None)` for any other
    /// road (a curve, a closed track, a speed profile that changes).
    ///
    /// Errors: those of [`Self::validate`].
    pub fn for_scenario(sc: &Scenario) -> Result<Option<Self>, TestbedError> {
        let speed = match &sc.speed {
            SpeedProfile::Constant(v) => *v,
            SpeedProfile::Table(t) => match t.first() {
                Some(&(_, v)) if t.iter().all(|p| p.1 == v) => v,
                _ => return Ok(None),
            },
        };
        if sc.closed || !is_straight(&sc.centerline) || sc.initial.v.is_some_and(|v| v != speed) {
            return Ok(None);
        }
        let p = Self {
            params: sc.vehicle(),
            speed_mps: speed,
            e_y0_m: sc.initial.e_y,
            e_psi0_rad: sc.initial.e_psi,
        };
        p.validate()?;
        Ok(Some(p))
    }

    /// Checks the car's parameters, a finite speed of at least 0.1 m/s and
    /// finite initial errors.
    ///
    /// Errors: [`TestbedError::InvalidConfig`] naming the field, or the
    /// car's own validation error.
    pub fn validate(&self) -> Result<(), TestbedError> {
        self.params.validate()?;
        if !(self.speed_mps.is_finite() && self.speed_mps >= 0.1) {
            return Err(TestbedError::config(format!(
                "bound: speed_mps must be finite and >= 0.1 m/s, got {}",
                self.speed_mps
            )));
        }
        if !(self.e_y0_m.is_finite() && self.e_psi0_rad.is_finite()) {
            return Err(TestbedError::config(
                "bound: e_y0_m and e_psi0_rad must be finite",
            ));
        }
        Ok(())
    }

    /// The model's `(A, b, a₃ᵀ, b₃)`: state matrix, steering input, and the
    /// yaw acceleration's state row and steering coefficient.
    fn model(&self) -> Result<Linear, TestbedError> {
        let (a, b, _) = LateralErrorModel::new(self.params, self.speed_mps)?.matrices();
        Ok((a, b, a.row(3).into_owned(), b[3]))
    }

    fn x0(&self) -> Vector4<f64> {
        let mut x = Vector4::zeros();
        x[E_Y] = self.e_y0_m;
        x[E_PSI] = self.e_psi0_rad;
        x
    }

    /// The weights of the cost `e_y² + ρ ψ̈²` on the model `lin`: `(Q, R, S)`.
    fn weights(lin: &Linear, rho: f64) -> (Matrix4<f64>, f64, Vector4<f64>) {
        let (_, _, c, d) = *lin;
        let mut q = c.transpose() * c * rho;
        q[(E_Y, E_Y)] += 1.0;
        (q, rho * d * d, c.transpose() * (rho * d))
    }

    /// The infinite-horizon optimum of weight `rho` on the model `lin`: the
    /// CARE solution, its closed loop and the yaw acceleration's row
    /// `a₃ᵀ − b₃K` along it.
    fn optimum(
        lin: &Linear,
        rho: f64,
    ) -> Result<(ContinuousRiccati<4, 1>, Matrix4<f64>, RowVector4<f64>), TestbedError> {
        let (a, b, c, d) = *lin;
        let (q, r, s) = Self::weights(lin, rho);
        let sol = care(&a, &b, &q, &Matrix1::new(r), &s)?;
        Ok((sol, a - b * sol.k, c - sol.k * d))
    }

    /// `∫₀^∞ (c x)² dt` from `x₀` along `ẋ = acl x` (Hurwitz).
    fn integral(&self, acl: &Matrix4<f64>, c: &RowVector4<f64>) -> Result<f64, TestbedError> {
        let x0 = self.x0();
        Ok((x0.transpose() * lyapunov(acl, &(c.transpose() * c))? * x0)[0])
    }

    /// The infinite-horizon optimum for weight `rho` (> 0, finite).
    ///
    /// Errors: [`TestbedError::InvalidConfig`] for a bad `rho` or problem;
    /// the Riccati or Lyapunov solver's error.
    pub fn front_point(&self, rho: f64) -> Result<FrontPoint, TestbedError> {
        self.validate()?;
        if !(rho.is_finite() && rho > 0.0) {
            return Err(TestbedError::config(format!(
                "bound: rho must be positive and finite, got {rho}"
            )));
        }
        let (sol, acl, ya) = Self::optimum(&self.model()?, rho)?;
        let x0 = self.x0();
        let mut e = RowVector4::zeros();
        e[E_Y] = 1.0;
        let int_e = self.integral(&acl, &e)?;
        let int_ya = self.integral(&acl, &ya)?;
        let slowest = nalgebra::DMatrix::from_iterator(4, 4, acl.iter().copied())
            .try_schur(f64::EPSILON, 10_000)
            .ok_or_else(|| TestbedError::config("bound: Schur decomposition failed"))?
            .complex_eigenvalues()
            .iter()
            .map(|z| z.re)
            .fold(f64::NEG_INFINITY, f64::max);
        Ok(FrontPoint {
            rho,
            int_e_y_sq: int_e,
            int_yaw_accel_sq: int_ya,
            cost: (x0.transpose() * sol.p * x0)[0],
            decay_rate: -slowest,
        })
    }

    /// The optimal cost over `[0, duration_s]`, `x₀ᵀ P_T(ρ) x₀`: the Riccati
    /// differential equation `−Ṗ = AᵀP + PA − (PB + S)R⁻¹(BᵀP + Sᵀ) + Q`,
    /// `P(T) = 0`, integrated backwards by RK4 with steps of at most 0.5 ms.
    /// It is at most the infinite-horizon cost and tends to it as `T` grows.
    ///
    /// Errors: as [`Self::front_point`]; a non-positive or non-finite duration.
    pub fn finite_horizon_cost(&self, rho: f64, duration_s: f64) -> Result<f64, TestbedError> {
        self.validate()?;
        if !(duration_s.is_finite() && duration_s > 0.0) {
            return Err(TestbedError::config(format!(
                "bound: duration_s must be positive and finite, got {duration_s}"
            )));
        }
        if duration_s > RDE_MAX_T_S {
            return self.front_point(rho).map(|f| f.cost);
        }
        let lin = self.model()?;
        let (a, b, _, _) = lin;
        let (q, r, s) = Self::weights(&lin, rho);
        let rhs = |p: &Matrix4<f64>| {
            let pbs = p * b + s;
            a.transpose() * p + p * a - pbs * pbs.transpose() / r + q
        };
        let steps = (duration_s / RDE_STEP_S).ceil() as usize;
        let h = duration_s / steps as f64;
        let mut p = Matrix4::zeros();
        for _ in 0..steps {
            let k1 = rhs(&p);
            let k2 = rhs(&(p + k1 * (0.5 * h)));
            let k3 = rhs(&(p + k2 * (0.5 * h)));
            let k4 = rhs(&(p + k3 * h));
            p += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        }
        let x0 = self.x0();
        let cost = (x0.transpose() * p * x0)[0];
        if cost.is_finite() {
            Ok(cost)
        } else {
            Err(TestbedError::config(
                "bound: the Riccati integration diverged",
            ))
        }
    }

    /// The lowest lateral RMSE (over `duration_s`) of any run whose RMS yaw
    /// acceleration is at most `rms_yaw_accel` (rad/s², ≥ 0): module docs.
    ///
    /// Errors: as [`Self::finite_horizon_cost`]; a negative or non-finite
    /// `rms_yaw_accel`.
    pub fn min_rmse(
        &self,
        duration_s: f64,
        rms_yaw_accel: f64,
    ) -> Result<RecoveryBound, TestbedError> {
        if !(rms_yaw_accel.is_finite() && rms_yaw_accel >= 0.0) {
            return Err(TestbedError::config(format!(
                "bound: rms_yaw_accel must be finite and >= 0, got {rms_yaw_accel}"
            )));
        }
        self.validate()?;
        let lin = self.model()?;
        let budget = rms_yaw_accel * rms_yaw_accel * duration_s;
        // ∫ψ̈² of the optimum falls as ρ grows: bisection on log10 ρ.
        let (mut lo, mut hi) = LOG_RHO_RANGE;
        for _ in 0..BISECTION_STEPS {
            let mid = 0.5 * (lo + hi);
            let (_, acl, ya) = Self::optimum(&lin, 10f64.powf(mid))?;
            if self.integral(&acl, &ya)? > budget {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let rho = 10f64.powf(0.5 * (lo + hi));
        let dual = self.finite_horizon_cost(rho, duration_s)? - rho * budget;
        Ok(RecoveryBound {
            rmse_lateral_m: (dual.max(0.0) / duration_s).sqrt(),
            rho,
        })
    }
}

/// Whether a polyline is straight: every vertex within 1e-9 of its length
/// from the line through its end points.
fn is_straight(pts: &[[f64; 2]]) -> bool {
    let (Some(a), Some(b)) = (pts.first(), pts.last()) else {
        return false;
    };
    let d = [b[0] - a[0], b[1] - a[1]];
    let len = d[0].hypot(d[1]);
    if len.is_nan() || len <= 0.0 {
        return false;
    }
    pts.iter()
        .all(|p| ((p[0] - a[0]) * d[1] - (p[1] - a[1]) * d[0]).abs() / len <= 1e-9 * len)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The finite-horizon cost (Riccati differential equation, RK4) and the
    /// infinite-horizon one (sign-function CARE) are two independent
    /// computations; they agree once the horizon outlasts the closed loop.
    #[test]
    fn riccati_integration_tends_to_the_care_cost() {
        let p = RecoveryProblem::default();
        for rho in [1e-4, 1e-2, 1.0] {
            let f = p.front_point(rho).unwrap();
            let long = p.finite_horizon_cost(rho, 40.0 / f.decay_rate).unwrap();
            assert!(
                (long - f.cost).abs() <= 1e-7 * f.cost,
                "rho {rho}: {long} vs {}",
                f.cost
            );
            let short = p.finite_horizon_cost(rho, 0.5 / f.decay_rate).unwrap();
            assert!(short < f.cost * 0.999, "a short horizon must cost less");
            assert!((f.cost - (f.int_e_y_sq + rho * f.int_yaw_accel_sq)).abs() <= 1e-9 * f.cost);
        }
    }

    /// The optimal closed loop, simulated (RK4 on the linear model with the
    /// CARE gain), accumulates the integrals the Lyapunov equations give.
    #[test]
    fn simulated_optimum_has_the_lyapunov_integrals() {
        let p = RecoveryProblem::default();
        let rho = 3e-3;
        let f = p.front_point(rho).unwrap();
        let (a, b, c, d) = p.model().unwrap();
        let (q, r, s) = RecoveryProblem::weights(&(a, b, c, d), rho);
        let k = care(&a, &b, &q, &Matrix1::new(r), &s).unwrap().k;
        let acl = a - b * k;
        let ya = c - k * d;
        let (mut x, h) = (p.x0(), 1e-4);
        let (mut ie, mut iy) = (0.0, 0.0);
        let g = |x: &Vector4<f64>| (x[E_Y].powi(2), (ya * x)[0].powi(2));
        for _ in 0..(20.0 / f.decay_rate / h) as usize {
            let (e0, y0) = g(&x);
            let k1 = acl * x;
            let k2 = acl * (x + k1 * (0.5 * h));
            let k3 = acl * (x + k2 * (0.5 * h));
            let k4 = acl * (x + k3 * h);
            x += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
            let (e1, y1) = g(&x);
            ie += 0.5 * h * (e0 + e1);
            iy += 0.5 * h * (y0 + y1);
        }
        assert!(
            (ie - f.int_e_y_sq).abs() <= 1e-5 * f.int_e_y_sq,
            "{ie} vs {}",
            f.int_e_y_sq
        );
        assert!((iy - f.int_yaw_accel_sq).abs() <= 1e-4 * f.int_yaw_accel_sq);
    }

    #[test]
    fn smoother_runs_have_a_higher_bound() {
        let p = RecoveryProblem::default();
        let mut last = 0.0;
        for ya in [1.0, 0.5, 0.25, 0.1] {
            let b = p.min_rmse(16.8, ya).unwrap().rmse_lateral_m;
            assert!(b > last && b < p.e_y0_m, "ya {ya}: {b}");
            last = b;
        }
        // The bound scales with the offset (a linear problem).
        let double = RecoveryProblem {
            e_y0_m: 2.0 * p.e_y0_m,
            ..p
        };
        let b1 = p.min_rmse(16.8, 0.2).unwrap().rmse_lateral_m;
        let b2 = double.min_rmse(16.8, 0.4).unwrap().rmse_lateral_m;
        assert!((b2 - 2.0 * b1).abs() <= 1e-6 * b2, "{b1} {b2}");
    }

    #[test]
    fn bad_inputs_are_errors() {
        let p = RecoveryProblem::default();
        assert!(p.min_rmse(16.8, f64::NAN).is_err());
        assert!(p.min_rmse(-1.0, 0.2).is_err());
        assert!(p.front_point(0.0).is_err());
        let slow = RecoveryProblem {
            speed_mps: 0.0,
            ..p
        };
        assert!(slow.min_rmse(16.8, 0.2).is_err());
    }

    #[test]
    fn only_straight_constant_speed_scenarios_have_a_problem() {
        use crate::scenario::Scale;
        let s = Scenario::straight(Scale::Tenth);
        let p = RecoveryProblem::for_scenario(&s).unwrap().unwrap();
        assert_eq!((p.e_y0_m, p.speed_mps), (s.initial.e_y, 1.5));
        for name in ["curve", "lane-change", "s-curve"] {
            let sc = Scenario::resolve(name, Scale::Tenth).unwrap();
            assert!(
                RecoveryProblem::for_scenario(&sc).unwrap().is_none(),
                "{name}"
            );
        }
    }
}
