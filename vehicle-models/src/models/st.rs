//! CommonRoad single-track model (ST), reference point: centre of gravity,
//! exactly as `vehicle_dynamics_st` of commonroad-vehicle-models 3.0.2.
//!
//! State `x = [s_x, s_y, δ, v, ψ, ψ̇, β]` (m, m, rad, m/s, rad, rad/s, rad):
//! CoG position in the world frame, front steering angle, CoG speed, yaw
//! angle, yaw rate, slip angle at the CoG. Input `u = [v_δ, a_long]`
//! (rad/s, m/s²). Parameters: `m = mass`, `I = yaw_inertia`, `l_f`, `l_r`,
//! `h = cog_height` (CommonRoad's sprung-mass `h_s`), `mu`, `C_Sf = c_sf`,
//! `C_Sr = c_sr`, `g = 9.81`.
//!
//! For `|v| ≥ 0.1` m/s (with `F_f = g l_r − a h`, `F_r = g l_f + a h`,
//! `L = l_f + l_r`):
//!
//! ```text
//! ṡ_x = v cos(β + ψ),  ṡ_y = v sin(β + ψ),  δ̇ = v_δ,  v̇ = a,  ψ̇ = ψ̇
//! ψ̈ = −μm/(v I L) (l_f² C_Sf F_f + l_r² C_Sr F_r) ψ̇
//!      + μm/(I L) (l_r C_Sr F_r − l_f C_Sf F_f) β + μm/(I L) l_f C_Sf F_f δ
//! β̇ = (μ/(v² L) (C_Sr F_r l_r − C_Sf F_f l_f) − 1) ψ̇
//!      − μ/(v L) (C_Sr F_r + C_Sf F_f) β + μ/(v L) C_Sf F_f δ
//! ```
//!
//! For `|v| < 0.1` m/s ([`LOW_SPEED`]) CommonRoad switches to the kinematic
//! CoG model ([`super::KinematicBicycleCog`]) for the first five states and
//! uses, with `L` the wheelbase and `β` the *state* `x[6]`,
//!
//! ```text
//! β̇ = l_r v_δ / (L cos²δ (1 + (tan²δ l_r / L)²))
//! ψ̈ = 1/L (a cos β tan δ − v sin β β̇ tan δ + v cos β v_δ / cos²δ)
//! ```
//! (reproduced literally, including the `(tan²δ l_r/L)²` term of the 3.0.2
//! source). In both branches `(v_δ, a)` are first passed through CommonRoad's
//! input constraints.
//!
//! # Jacobians
//! [`Model::jacobians`] returns the analytic Jacobian of the unconstrained
//! dynamics ([`SingleTrack::derivatives_unconstrained`]) of the branch that
//! `|x[V]|` selects: the high-speed branch for `|v| ≥ 0.1`, the low-speed
//! (kinematic) branch below. The dynamics are discontinuous at `|v| = 0.1`,
//! so the Jacobian jumps there; it is finite everywhere for finite inputs
//! with `|δ| < π/2`.

use nalgebra::{SMatrix, SVector};

use super::ks::{U_ACCEL, U_STEER_RATE};
use super::{acceleration_constraint, steering_constraint, try_derivatives};
use crate::params::GRAVITY;
use crate::{Model, VehicleError, VehicleParams};

/// Index of the CoG x position `s_x` (m, world frame).
pub const SX: usize = 0;
/// Index of the CoG y position `s_y` (m, world frame).
pub const SY: usize = 1;
/// Index of the front-wheel steering angle `δ` (rad, left positive).
pub const DELTA: usize = 2;
/// Index of the CoG speed `v` (m/s).
pub const V: usize = 3;
/// Index of the yaw angle `ψ` (rad, counter-clockwise from world x).
pub const PSI: usize = 4;
/// Index of the yaw rate `ψ̇` (rad/s, counter-clockwise positive).
pub const YAW_RATE: usize = 5;
/// Index of the slip angle at the CoG `β` (rad, velocity left of heading positive).
pub const BETA: usize = 6;

/// Speed (m/s) below which (in absolute value) CommonRoad switches to the
/// kinematic low-speed branch.
pub const LOW_SPEED: f64 = 0.1;

/// CommonRoad ST model, `Model<7, 2>`.
///
/// `new` does not validate: with invalid parameters the derivatives may be
/// non-finite (never a panic); [`Self::try_new`] validates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingleTrack {
    /// Vehicle parameters.
    pub params: VehicleParams,
}

impl SingleTrack {
    /// Builds the model (no validation).
    pub fn new(params: VehicleParams) -> Self {
        Self { params }
    }

    /// Builds the model after [`VehicleParams::validate`].
    ///
    /// # Errors
    /// The error of [`VehicleParams::validate`].
    pub fn try_new(params: VehicleParams) -> Result<Self, VehicleError> {
        params.validate()?;
        Ok(Self { params })
    }

    /// CommonRoad's input constraints: `[v_δ, a_long]` actually applied at
    /// state `x` (see [`steering_constraint`], [`acceleration_constraint`]).
    pub fn constrain_input(&self, x: &SVector<f64, 7>, u: &SVector<f64, 2>) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(
            steering_constraint(x[DELTA], u[U_STEER_RATE], &self.params),
            acceleration_constraint(x[V], u[U_ACCEL], &self.params),
        )
    }

    /// The ST dynamics (branch chosen by `|x[V]|`) with `u` used as is, no
    /// input constraints; [`Model::jacobians`] is its Jacobian.
    pub fn derivatives_unconstrained(
        &self,
        x: &SVector<f64, 7>,
        u: &SVector<f64, 2>,
    ) -> SVector<f64, 7> {
        if x[V].abs() < LOW_SPEED {
            self.low_speed(x, u)
        } else {
            self.high_speed(x, u)
        }
    }

    /// [`Model::derivatives`] with a finiteness check.
    ///
    /// # Errors
    /// [`VehicleError::NonFinite`] for a non-finite state, input or result.
    pub fn try_derivatives(
        &self,
        x: &SVector<f64, 7>,
        u: &SVector<f64, 2>,
    ) -> Result<SVector<f64, 7>, VehicleError> {
        try_derivatives(self, x, u)
    }

    fn high_speed(&self, x: &SVector<f64, 7>, u: &SVector<f64, 2>) -> SVector<f64, 7> {
        let p = &self.params;
        let (mu, m, i, lf, lr, h) = (p.mu, p.mass, p.yaw_inertia, p.l_f, p.l_r, p.cog_height);
        let (csf, csr) = (p.c_sf, p.c_sr);
        let g = GRAVITY;
        let a = u[U_ACCEL];
        let v = x[V];
        let ff = g * lr - a * h;
        let fr = g * lf + a * h;
        let ddpsi =
            -mu * m / (v * i * (lr + lf)) * (lf * lf * csf * ff + lr * lr * csr * fr) * x[YAW_RATE]
                + mu * m / (i * (lr + lf)) * (lr * csr * fr - lf * csf * ff) * x[BETA]
                + mu * m / (i * (lr + lf)) * lf * csf * ff * x[DELTA];
        let dbeta = (mu / (v * v * (lr + lf)) * (csr * fr * lr - csf * ff * lf) - 1.0)
            * x[YAW_RATE]
            - mu / (v * (lr + lf)) * (csr * fr + csf * ff) * x[BETA]
            + mu / (v * (lr + lf)) * (csf * ff) * x[DELTA];
        SVector::<f64, 7>::from([
            v * (x[BETA] + x[PSI]).cos(),
            v * (x[BETA] + x[PSI]).sin(),
            u[U_STEER_RATE],
            a,
            x[YAW_RATE],
            ddpsi,
            dbeta,
        ])
    }

    fn low_speed(&self, x: &SVector<f64, 7>, u: &SVector<f64, 2>) -> SVector<f64, 7> {
        let p = &self.params;
        let lwb = p.l_f + p.l_r;
        let (vd, a) = (u[U_STEER_RATE], u[U_ACCEL]);
        let (delta, v, beta) = (x[DELTA], x[V], x[BETA]);
        // Kinematic CoG model for the first five states.
        let beta_k = (delta.tan() * p.l_r / lwb).atan();
        let cd = delta.cos();
        let td = delta.tan();
        let d_beta = (p.l_r * vd) / (lwb * cd * cd * (1.0 + (td * td * p.l_r / lwb).powi(2)));
        let dd_psi = 1.0 / lwb
            * (a * beta.cos() * td - v * beta.sin() * d_beta * td
                + v * beta.cos() * vd / (cd * cd));
        SVector::<f64, 7>::from([
            v * (beta_k + x[PSI]).cos(),
            v * (beta_k + x[PSI]).sin(),
            vd,
            a,
            v * beta_k.cos() * td / lwb,
            dd_psi,
            d_beta,
        ])
    }

    fn high_speed_jacobians(
        &self,
        x: &SVector<f64, 7>,
        u: &SVector<f64, 2>,
    ) -> (SMatrix<f64, 7, 7>, SMatrix<f64, 7, 2>) {
        let p = &self.params;
        let (mu, m, i, lf, lr, h) = (p.mu, p.mass, p.yaw_inertia, p.l_f, p.l_r, p.cog_height);
        let (csf, csr) = (p.c_sf, p.c_sr);
        let g = GRAVITY;
        let l = lf + lr;
        let a = u[U_ACCEL];
        let (v, delta, r, beta) = (x[V], x[DELTA], x[YAW_RATE], x[BETA]);
        let ff = g * lr - a * h;
        let fr = g * lf + a * h;
        // ψ̈ = −k A1 r / v + k A2 β + k A3 δ,  k = μ m / (I L)
        let k = mu * m / (i * l);
        let a1 = lf * lf * csf * ff + lr * lr * csr * fr;
        let a2 = lr * csr * fr - lf * csf * ff;
        let a3 = lf * csf * ff;
        let da1 = -lf * lf * csf * h + lr * lr * csr * h;
        let da2 = lr * csr * h + lf * csf * h;
        let da3 = -lf * csf * h;
        // β̇ = (μ B1 / (v² L) − 1) r − μ B2 β / (v L) + μ B3 δ / (v L), B1 = A2
        let b1 = a2;
        let b2 = csr * fr + csf * ff;
        let b3 = csf * ff;
        let db1 = da2;
        let db2 = csr * h - csf * h;
        let db3 = -csf * h;
        let (s, c) = (beta + x[PSI]).sin_cos();

        let mut ja = SMatrix::<f64, 7, 7>::zeros();
        ja[(SX, V)] = c;
        ja[(SX, PSI)] = -v * s;
        ja[(SX, BETA)] = -v * s;
        ja[(SY, V)] = s;
        ja[(SY, PSI)] = v * c;
        ja[(SY, BETA)] = v * c;
        ja[(PSI, YAW_RATE)] = 1.0;
        ja[(YAW_RATE, V)] = k * a1 * r / (v * v);
        ja[(YAW_RATE, YAW_RATE)] = -k * a1 / v;
        ja[(YAW_RATE, BETA)] = k * a2;
        ja[(YAW_RATE, DELTA)] = k * a3;
        ja[(BETA, V)] = -2.0 * mu * b1 * r / (v * v * v * l) + mu * b2 * beta / (v * v * l)
            - mu * b3 * delta / (v * v * l);
        ja[(BETA, YAW_RATE)] = mu * b1 / (v * v * l) - 1.0;
        ja[(BETA, BETA)] = -mu * b2 / (v * l);
        ja[(BETA, DELTA)] = mu * b3 / (v * l);

        let mut jb = SMatrix::<f64, 7, 2>::zeros();
        jb[(DELTA, U_STEER_RATE)] = 1.0;
        jb[(V, U_ACCEL)] = 1.0;
        jb[(YAW_RATE, U_ACCEL)] = -k * da1 * r / v + k * da2 * beta + k * da3 * delta;
        jb[(BETA, U_ACCEL)] =
            mu * db1 * r / (v * v * l) - mu * db2 * beta / (v * l) + mu * db3 * delta / (v * l);
        (ja, jb)
    }

    fn low_speed_jacobians(
        &self,
        x: &SVector<f64, 7>,
        u: &SVector<f64, 2>,
    ) -> (SMatrix<f64, 7, 7>, SMatrix<f64, 7, 2>) {
        let p = &self.params;
        let l = p.l_f + p.l_r;
        let r = p.l_r / l;
        let (vd, a) = (u[U_STEER_RATE], u[U_ACCEL]);
        let (delta, v, beta) = (x[DELTA], x[V], x[BETA]);
        let t = delta.tan();
        let sec2 = 1.0 + t * t;
        let (sd, cd) = delta.sin_cos();
        // Kinematic part (as KinematicBicycleCog).
        let q = 1.0 + r * r * t * t;
        let beta_k = (r * t).atan();
        let dbeta_k = r * sec2 / q;
        let (s, c) = (beta_k + x[PSI]).sin_cos();
        // β̇ = r v_δ / D,  D = cos²δ (1 + r² t⁴)
        let w = 1.0 + r * r * t.powi(4);
        let d = cd * cd * w;
        let dd = -2.0 * sd * cd * w + 4.0 * r * r * t.powi(3);
        let d_beta = r * vd / d;
        let d_beta_dd = -r * vd * dd / (d * d);
        let d_beta_dvd = r / d;
        let (sb, cb) = beta.sin_cos();

        let mut ja = SMatrix::<f64, 7, 7>::zeros();
        ja[(SX, DELTA)] = -v * s * dbeta_k;
        ja[(SX, V)] = c;
        ja[(SX, PSI)] = -v * s;
        ja[(SY, DELTA)] = v * c * dbeta_k;
        ja[(SY, V)] = s;
        ja[(SY, PSI)] = v * c;
        ja[(PSI, DELTA)] = v * sec2 / (l * q * q.sqrt());
        ja[(PSI, V)] = beta_k.cos() * t / l;
        // ψ̈ = 1/L (a cβ t − v sβ β̇ t + v cβ v_δ sec²δ)
        ja[(YAW_RATE, DELTA)] = (a * cb * sec2 - v * sb * (d_beta_dd * t + d_beta * sec2)
            + v * cb * vd * 2.0 * sec2 * t)
            / l;
        ja[(YAW_RATE, V)] = (-sb * d_beta * t + cb * vd * sec2) / l;
        ja[(YAW_RATE, BETA)] = (-a * sb * t - v * cb * d_beta * t - v * sb * vd * sec2) / l;
        ja[(BETA, DELTA)] = d_beta_dd;

        let mut jb = SMatrix::<f64, 7, 2>::zeros();
        jb[(DELTA, U_STEER_RATE)] = 1.0;
        jb[(V, U_ACCEL)] = 1.0;
        jb[(YAW_RATE, U_STEER_RATE)] = (-v * sb * t * d_beta_dvd + v * cb * sec2) / l;
        jb[(YAW_RATE, U_ACCEL)] = cb * t / l;
        jb[(BETA, U_STEER_RATE)] = d_beta_dvd;
        (ja, jb)
    }
}

impl Model<7, 2> for SingleTrack {
    /// CommonRoad `vehicle_dynamics_st`: constrained input, then the branch
    /// selected by `|v| < 0.1`.
    fn derivatives(&self, x: &SVector<f64, 7>, u: &SVector<f64, 2>) -> SVector<f64, 7> {
        let uc = self.constrain_input(x, u);
        self.derivatives_unconstrained(x, &uc)
    }

    /// Analytic Jacobians of [`SingleTrack::derivatives_unconstrained`] (see
    /// the module docs for the low-speed switch and the input constraints).
    fn jacobians(
        &self,
        x: &SVector<f64, 7>,
        u: &SVector<f64, 2>,
    ) -> (SMatrix<f64, 7, 7>, SMatrix<f64, 7, 2>) {
        if x[V].abs() < LOW_SPEED {
            self.low_speed_jacobians(x, u)
        } else {
            self.high_speed_jacobians(x, u)
        }
    }
}
