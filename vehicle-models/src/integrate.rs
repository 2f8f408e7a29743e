//! Numerical integration of [`Model`]s: explicit Euler, classic RK4 (fixed
//! step) and adaptive Dormand–Prince 5(4) with error control.
//!
//! Time is in seconds; states and inputs are in the units of the model.
//! The input `u` is held constant over a step (zero-order hold), except in
//! [`dopri5_tv`], which takes an input function of time.
//!
//! The fixed-step functions [`euler_step`] and [`rk4_step`] are the
//! allocation-free hot-path versions and do **not** validate their input:
//! a NaN in `x`, `u` or `dt` propagates into the result (never a panic).
//! [`try_euler_step`] and [`try_rk4_step`] check the input and the result and
//! return [`VehicleError`] instead. The adaptive integrators always validate.

use nalgebra::SVector;

use crate::{Model, VehicleError};

/// One explicit (forward) Euler step of length `dt` (s): `x + dt f(x, u)`.
///
/// No validation (see the module docs); use [`try_euler_step`] for checked input.
pub fn euler_step<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    m: &M,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    dt: f64,
) -> SVector<f64, NX> {
    x + m.derivatives(x, u) * dt
}

/// One classic fourth-order Runge–Kutta step of length `dt` (s) with `u`
/// held constant. Local error O(dt⁵), global error O(dt⁴).
///
/// No validation (see the module docs); use [`try_rk4_step`] for checked input.
pub fn rk4_step<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    m: &M,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    dt: f64,
) -> SVector<f64, NX> {
    let h2 = 0.5 * dt;
    let k1 = m.derivatives(x, u);
    let k2 = m.derivatives(&(x + k1 * h2), u);
    let k3 = m.derivatives(&(x + k2 * h2), u);
    let k4 = m.derivatives(&(x + k3 * dt), u);
    x + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0)
}

fn check_step_input<const NX: usize, const NU: usize>(
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    dt: f64,
) -> Result<(), VehicleError> {
    if !dt.is_finite() || dt <= 0.0 {
        return Err(VehicleError::InvalidParameter {
            name: "dt",
            value: dt,
            reason: "step must be finite and > 0 s",
        });
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(VehicleError::NonFinite { what: "state" });
    }
    if u.iter().any(|v| !v.is_finite()) {
        return Err(VehicleError::NonFinite { what: "input" });
    }
    Ok(())
}

fn check_result<const NX: usize>(x: SVector<f64, NX>) -> Result<SVector<f64, NX>, VehicleError> {
    if x.iter().any(|v| !v.is_finite()) {
        Err(VehicleError::NonFinite {
            what: "integrated state",
        })
    } else {
        Ok(x)
    }
}

/// Checked [`euler_step`]: errors on `dt` not finite and > 0
/// ([`VehicleError::InvalidParameter`]), non-finite `x`/`u` or a non-finite
/// result ([`VehicleError::NonFinite`]).
pub fn try_euler_step<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    m: &M,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    dt: f64,
) -> Result<SVector<f64, NX>, VehicleError> {
    check_step_input(x, u, dt)?;
    check_result(euler_step(m, x, u, dt))
}

/// Checked [`rk4_step`]: same errors as [`try_euler_step`].
pub fn try_rk4_step<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    m: &M,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    dt: f64,
) -> Result<SVector<f64, NX>, VehicleError> {
    check_step_input(x, u, dt)?;
    check_result(rk4_step(m, x, u, dt))
}

/// Integrates `n` fixed RK4 steps of `dt` (s) from `x0` with `u` held
/// constant, validating input and every intermediate state.
pub fn rk4_fixed<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    m: &M,
    x0: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    dt: f64,
    n: usize,
) -> Result<SVector<f64, NX>, VehicleError> {
    check_step_input(x0, u, dt)?;
    let mut x = *x0;
    for _ in 0..n {
        x = check_result(rk4_step(m, &x, u, dt))?;
    }
    Ok(x)
}

/// Options of the adaptive Dormand–Prince integrator.
///
/// A step is accepted when the RMS over states of
/// `err_i / (atol + rtol · max(|x_i|, |x_new,i|))` is ≤ 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveOptions {
    /// Relative tolerance (dimensionless, > 0).
    pub rtol: f64,
    /// Absolute tolerance in state units (≥ 0).
    pub atol: f64,
    /// Initial step, s (> 0; clipped to `h_max` and to the interval).
    pub h_init: f64,
    /// Smallest step allowed, s (> 0); a step below it is an error (step-size underflow).
    pub h_min: f64,
    /// Largest step allowed, s (≥ `h_min`, may be +∞).
    pub h_max: f64,
    /// Maximum number of attempted steps (accepted + rejected, > 0).
    pub max_steps: usize,
}

impl Default for AdaptiveOptions {
    /// Tight tolerances for reference runs: rtol 1e-10, atol 1e-12,
    /// h_init 1 ms, h_min 1e-12 s, h_max 0.1 s, 10⁶ steps.
    fn default() -> Self {
        AdaptiveOptions {
            rtol: 1e-10,
            atol: 1e-12,
            h_init: 1e-3,
            h_min: 1e-12,
            h_max: 0.1,
            max_steps: 1_000_000,
        }
    }
}

impl AdaptiveOptions {
    /// Checks the ranges documented on the fields.
    pub fn validate(&self) -> Result<(), VehicleError> {
        let bad = |name, value, reason| {
            Err(VehicleError::InvalidParameter {
                name,
                value,
                reason,
            })
        };
        if !self.rtol.is_finite() || self.rtol <= 0.0 {
            return bad("rtol", self.rtol, "must be finite and > 0");
        }
        if !self.atol.is_finite() || self.atol < 0.0 {
            return bad("atol", self.atol, "must be finite and >= 0");
        }
        if !self.h_init.is_finite() || self.h_init <= 0.0 {
            return bad("h_init", self.h_init, "must be finite and > 0 s");
        }
        if !self.h_min.is_finite() || self.h_min <= 0.0 {
            return bad("h_min", self.h_min, "must be finite and > 0 s");
        }
        if self.h_max.is_nan() || self.h_max < self.h_min {
            return bad("h_max", self.h_max, "must be >= h_min");
        }
        if self.max_steps == 0 {
            return bad("max_steps", 0.0, "must be > 0");
        }
        Ok(())
    }
}

// Dormand–Prince 5(4) tableau (Hairer, Nørsett & Wanner, Table II.5.2).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error coefficients b5 − b4.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// Adaptive Dormand–Prince 5(4) integration of `ẋ = f(x, u)` from `t = 0`
/// to `t_end` (s) with `u` held constant; returns `x(t_end)`.
///
/// Local extrapolation (the 5th-order solution is propagated), FSAL, step
/// control `h ← h · clamp(0.9 err^{-1/5}, 0.2, 10)` (no growth right after a
/// rejection). Errors: invalid options or `t_end` < 0 / non-finite
/// ([`VehicleError::InvalidParameter`]), non-finite `x0`/`u`
/// ([`VehicleError::NonFinite`]), step-size underflow below `h_min` or more
/// than `max_steps` attempts ([`VehicleError::InvalidParameter`] naming
/// `h_min` / `max_steps`). Non-finite trial derivatives cause a rejection and
/// a smaller step, so a blow-up ends in the underflow error, never in NaN.
/// `t_end = 0` returns `x0`.
pub fn dopri5<M: Model<NX, NU>, const NX: usize, const NU: usize>(
    m: &M,
    x0: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    t_end: f64,
    opts: &AdaptiveOptions,
) -> Result<SVector<f64, NX>, VehicleError> {
    if u.iter().any(|v| !v.is_finite()) {
        return Err(VehicleError::NonFinite { what: "input" });
    }
    dopri5_tv(m, x0, |_| *u, t_end, opts)
}

/// [`dopri5`] with a time-varying input `u(t)` (t in s from 0). The input
/// function should be smooth within steps for the error control to be
/// meaningful; a non-finite `u(t)` is treated like a non-finite derivative
/// (step rejected).
pub fn dopri5_tv<M, F, const NX: usize, const NU: usize>(
    m: &M,
    x0: &SVector<f64, NX>,
    u_of_t: F,
    t_end: f64,
    opts: &AdaptiveOptions,
) -> Result<SVector<f64, NX>, VehicleError>
where
    M: Model<NX, NU>,
    F: Fn(f64) -> SVector<f64, NU>,
{
    opts.validate()?;
    if !t_end.is_finite() || t_end < 0.0 {
        return Err(VehicleError::InvalidParameter {
            name: "t_end",
            value: t_end,
            reason: "end time must be finite and >= 0 s",
        });
    }
    if x0.iter().any(|v| !v.is_finite()) {
        return Err(VehicleError::NonFinite {
            what: "initial state",
        });
    }
    if t_end == 0.0 {
        return Ok(*x0);
    }
    let f = |t: f64, x: &SVector<f64, NX>| m.derivatives(x, &u_of_t(t));
    let finite = |v: &SVector<f64, NX>| v.iter().all(|e| e.is_finite());

    let mut t = 0.0;
    let mut x = *x0;
    let mut k1 = f(t, &x);
    if !finite(&k1) {
        return Err(VehicleError::NonFinite {
            what: "derivative at the initial state",
        });
    }
    let mut h = opts.h_init.min(opts.h_max).min(t_end);
    let mut rejected_last = false;
    let mut steps = 0usize;
    while t < t_end {
        if steps >= opts.max_steps {
            return Err(VehicleError::InvalidParameter {
                name: "max_steps",
                value: opts.max_steps as f64,
                reason: "too many steps before reaching t_end",
            });
        }
        steps += 1;
        let remaining = t_end - t;
        // Hit t_end exactly; avoid a sliver last step.
        let last = h >= remaining * (1.0 - 1e-12);
        if last {
            h = remaining;
        } else if h < opts.h_min {
            return Err(VehicleError::InvalidParameter {
                name: "h_min",
                value: h,
                reason: "step-size underflow (stiff or singular dynamics?)",
            });
        }
        let k2 = f(t + C2 * h, &(x + k1 * (A21 * h)));
        let k3 = f(t + C3 * h, &(x + (k1 * A31 + k2 * A32) * h));
        let k4 = f(t + C4 * h, &(x + (k1 * A41 + k2 * A42 + k3 * A43) * h));
        let k5 = f(
            t + C5 * h,
            &(x + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * h),
        );
        let k6 = f(
            t + h,
            &(x + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * h),
        );
        let x_new = x + (k1 * A71 + k3 * A73 + k4 * A74 + k5 * A75 + k6 * A76) * h;
        let t_new = if last { t_end } else { t + h };
        let k7 = f(t_new, &x_new);
        let err_vec = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * h;
        let mut acc = 0.0;
        for i in 0..NX {
            let sc = opts.atol + opts.rtol * x[i].abs().max(x_new[i].abs());
            let r = if sc > 0.0 {
                err_vec[i] / sc
            } else if err_vec[i] == 0.0 {
                0.0
            } else {
                f64::INFINITY
            };
            acc += r * r;
        }
        let err = if NX > 0 {
            (acc / NX as f64).sqrt()
        } else {
            0.0
        };
        let ok = err.is_finite() && finite(&x_new) && finite(&k7);
        if ok && err <= 1.0 {
            t = t_new;
            x = x_new;
            k1 = k7;
            let fac = if err == 0.0 {
                10.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 10.0)
            };
            let fac = if rejected_last { fac.min(1.0) } else { fac };
            h = (h * fac).min(opts.h_max);
            rejected_last = false;
        } else {
            let fac = if ok {
                (0.9 * err.powf(-0.2)).clamp(0.2, 1.0)
            } else {
                0.2
            };
            h *= fac;
            rejected_last = true;
            if h < opts.h_min {
                return Err(VehicleError::InvalidParameter {
                    name: "h_min",
                    value: h,
                    reason: "step-size underflow (stiff, singular or non-finite dynamics?)",
                });
            }
        }
    }
    Ok(x)
}
