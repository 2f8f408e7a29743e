//! The lane tracker: an extended Kalman filter on a clothoid lane model,
//! predicted between frames from the car's odometry and updated from the
//! lane lines' pixels.
//!
//! # State
//!
//! [`LaneState`] `q = [e, θ, κ, κ', w]` relative to the REAR AXLE (the
//! vehicle origin: ISO frame, x forward, y left, on the ground): the car's
//! signed distance from the centre line `e` (m, car left of it +), the
//! centre line's direction `θ` at the foot of the perpendicular from the
//! rear axle (rad, vehicle frame, left +; the heading error is `−θ`), its
//! curvature `κ` there (1/m, left +), the curvature's rate of change along
//! the road `κ'` (1/m², a clothoid: the transition curves roads are built
//! with, so entering a bend changes `κ'` and the curvature far ahead, not
//! the estimate at the car), and the lane width `w` (m); with its 5×5
//! covariance `P` ([`clothoid`] has the geometry).
//!
//! # Prediction ([`LaneFilter::predict`])
//!
//! From [`Odometry`] (rear-axle speed `v`, lateral speed `v_y`, yaw rate `r`
//! over `dt`): the rear axle moves along the exact constant-rate arc to
//! `Δ = [A −B; B A]·(v, v_y)` with `A = sin(r dt)/r`, `B = (1 − cos(r dt))/r`,
//! and turns by `r dt`; the new state is the same clothoid seen from the new
//! pose: `e'` the signed distance of the new rear axle from the centre line,
//! `s'` its foot's arc length, `θ' = φ(s') − r dt`, `κ'' = κ + κ' s'`, `κ'`
//! and `w` unchanged. The Jacobian `F` is taken by central differences and
//! `P ← F P Fᵀ + G Σ_odo Gᵀ + Q`, with `G` the Jacobian with respect to
//! `(v, r)`, `Σ_odo` the odometry noise ([`FilterConfig::speed_noise_rel`],
//! [`FilterConfig::yaw_rate_noise`]) and `Q` the model's random walks
//! (offset and heading per second, curvature, curvature rate and width per
//! metre travelled). Without odometry (only a speed,
//! [`Motion::Speed`]) the car is assumed to drive straight at that speed
//! for [`FilterConfig::nominal_dt_s`] with a yaw-rate uncertainty of
//! [`FilterConfig::unknown_yaw_rate_std`].
//!
//! # Update ([`LaneFilter::update_step`])
//!
//! Each line gives one point per bird's-eye row ([`measure`]): the centroid
//! of its cross-section, whose signed distance from the predicted line
//! (`D − d`, `d = ±w/2`) is the measured residual, with its exact gradient
//! ([`Clothoid::distance_gradient`]). The rows are combined in information
//! form and the update is iterated (Gauss–Newton on the prior plus the rows:
//! an iterated EKF), so any number of rows costs a 5×5 solve. A row's
//! variance is its centroid noise across the line times `n/n_eff`, `n` the
//! line's rows and `n_eff = 1 + span/correlation_length` (adjacent rows of
//! one painted line share their errors, so `n` rows are not `n`
//! independent measurements; this keeps the covariance honest).
//!
//! Gating: a row whose prior residual is beyond
//! [`FilterConfig::row_gate_sigma`] standard deviations is dropped; a
//! whole line whose normalised innovation `bᵀ (A P A + A)⁺ b` (its rows'
//! information `A` and `b`) exceeds the χ² 99.9 % quantile for its rank is
//! rejected: a crossing road, a stop line, the next lane's line.

pub mod clothoid;
pub mod measure;
mod track;

use nalgebra::{SMatrix, SymmetricEigen};

pub use clothoid::{
    Clothoid, CurveSample, LaneState, StateMatrix, StateVector, CURVATURE, CURVATURE_RATE, HEADING,
    N_STATE, OFFSET, WIDTH,
};
pub use track::Tracker;

use crate::LaneError;

/// How the car moved since the previous frame, measured at the REAR AXLE
/// (the vehicle origin): wheel odometry and a gyro.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Odometry {
    /// Longitudinal speed of the rear axle (m/s, forward +).
    pub speed_mps: f64,
    /// Yaw rate (rad/s, counter-clockwise / left +).
    pub yaw_rate_rps: f64,
    /// Time since the previous frame (s, ≥ 0).
    pub dt_s: f64,
    /// Lateral speed of the rear axle (m/s, left +): 0 for rear wheels that
    /// do not slide (the kinematic assumption; what wheel odometry gives).
    pub lateral_speed_mps: f64,
}

impl Odometry {
    /// Odometry without lateral slip.
    pub fn new(speed_mps: f64, yaw_rate_rps: f64, dt_s: f64) -> Self {
        Self {
            speed_mps,
            yaw_rate_rps,
            dt_s,
            lateral_speed_mps: 0.0,
        }
    }

    /// Finite values, `0 ≤ dt_s ≤ 10` s.
    pub fn validate(&self) -> Result<(), LaneError> {
        let finite = [
            self.speed_mps,
            self.yaw_rate_rps,
            self.dt_s,
            self.lateral_speed_mps,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite || !(0.0..=10.0).contains(&self.dt_s) {
            return Err(LaneError::InvalidConfig(format!(
                "Odometry: need finite values and 0 <= dt_s <= 10 s, got {self:?}"
            )));
        }
        Ok(())
    }

    /// Displacement `[Δx, Δy]` (m) of the rear axle in the previous frame's
    /// vehicle frame, and the yaw change (rad), along the exact
    /// constant-speed, constant-yaw-rate path.
    pub fn displacement(&self) -> ([f64; 2], f64) {
        let t = self.dt_s;
        let a = self.yaw_rate_rps * t;
        let sinc = |z: f64| {
            if z.abs() < 1e-4 {
                1.0 - z * z / 6.0
            } else {
                z.sin() / z
            }
        };
        let ca = t * sinc(a);
        let cb = t * 0.5 * a * sinc(0.5 * a).powi(2);
        let (vx, vy) = (self.speed_mps, self.lateral_speed_mps);
        ([ca * vx - cb * vy, cb * vx + ca * vy], a)
    }
}

/// What the tracker knows of the motion since the previous frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Motion {
    /// Only the current longitudinal speed (m/s): the prediction assumes
    /// straight driving for [`FilterConfig::nominal_dt_s`] with a wide
    /// yaw-rate uncertainty.
    Speed(f64),
    /// Measured odometry.
    Odometry(Odometry),
}

impl From<f64> for Motion {
    fn from(v: f64) -> Self {
        Self::Speed(v)
    }
}

impl From<Odometry> for Motion {
    fn from(o: Odometry) -> Self {
        Self::Odometry(o)
    }
}

impl Motion {
    /// The longitudinal speed (m/s).
    pub fn speed(&self) -> f64 {
        match self {
            Self::Speed(v) => *v,
            Self::Odometry(o) => o.speed_mps,
        }
    }

    /// Errors (`InvalidConfig`) on a non-finite speed or invalid odometry.
    pub fn validate(&self) -> Result<(), LaneError> {
        match self {
            Self::Speed(v) if v.is_finite() => Ok(()),
            Self::Speed(v) => Err(LaneError::InvalidConfig(format!(
                "speed must be finite, got {v}"
            ))),
            Self::Odometry(o) => o.validate(),
        }
    }
}

/// Parameters of the lane filter (noise densities, priors, gates and the
/// lost bound). Units as stated per field; "per metre" means per metre the
/// car travels. A serialised config without a field (one saved before the
/// field existed) reads it from [`Default`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct FilterConfig {
    /// Use the filter (`false`: the per-frame detector with exponential
    /// smoothing of earlier versions, no covariance).
    pub enabled: bool,
    /// Random walk of the offset, m/√s (unmodelled lateral motion).
    pub offset_noise: f64,
    /// Random walk of the heading, rad/√s.
    pub heading_noise: f64,
    /// Random walk of the curvature, (1/m)/√m (curvature steps the clothoid
    /// does not model).
    pub curvature_noise: f64,
    /// Random walk of the curvature rate, (1/m²)/√m.
    pub curvature_rate_noise: f64,
    /// Random walk of the width, m/√m.
    pub width_noise: f64,
    /// Standard deviation of the odometry speed as a fraction of it.
    pub speed_noise_rel: f64,
    /// Standard deviation of the odometry yaw rate, rad/s.
    pub yaw_rate_noise: f64,
    /// Yaw-rate standard deviation assumed without odometry, rad/s.
    pub unknown_yaw_rate_std: f64,
    /// Frame period assumed without odometry, s.
    pub nominal_dt_s: f64,
    /// Standard deviation added to the curvature under the transition
    /// hypothesis (1/m): each tracked frame is updated under the smooth
    /// model and under a curvature transition (a bend entering or leaving
    /// the view), whichever explains the lines better (marginal likelihood).
    pub transition_curvature_std: f64,
    /// Standard deviation added to the curvature rate under the transition
    /// hypothesis (1/m²).
    pub transition_curvature_rate_std: f64,
    /// Prior standard deviation of the curvature rate when a lane is first
    /// found, 1/m² (the other components start from the detection with
    /// wide priors: a fraction of the lane width, 0.5 rad, the largest
    /// curvature, the width range).
    pub init_curvature_rate_std: f64,
    /// Centroid noise of one row along the row, bird's-eye px.
    pub row_noise_px: f64,
    /// Length over which a line's row errors are correlated, m.
    pub correlation_length_m: f64,
    /// Rows whose prior residual exceeds this many standard deviations are dropped.
    pub row_gate_sigma: f64,
    /// Multiplier of the χ² 99.9 % quantile gating a whole line.
    pub line_gate_scale: f64,
    /// Largest roughness of a line's row centroids (px, RMS about their own
    /// quadratic, see `measure::LineRows`).
    pub max_roughness_px: f64,
    /// Largest clutter in a line's search band per pixel of the line
    /// ([`measure::LineRows::clutter_ratio`]).
    pub max_clutter_ratio: f64,
    /// Fewest rows a line needs to be measured.
    pub min_rows: usize,
    /// Half width (px) of the band searched around a prediction beyond its
    /// 3σ (at least; the band grows with the covariance).
    pub gate_floor_px: f64,
    /// Largest half width (px) of that band. The band also stops a quarter
    /// of the lane width (plus half a painted line) from the prediction:
    /// markings beyond that are nearer the lane's middle than the line (a
    /// painted centre line, the next lane).
    pub gate_max_px: f64,
    /// The lane is lost when the offset's standard deviation exceeds this, m.
    pub max_offset_std: f64,
    /// The lane is lost when the heading's standard deviation exceeds this, rad.
    pub max_heading_std: f64,
    /// Longest distance the car may travel between two predictions, m. The
    /// lane model was seen over the view's few metres ahead; a larger step
    /// (a long gap between frames, or an absurd odometry speed) is not
    /// extrapolated: the prediction fails and the lane is found anew in
    /// the frame. Default 20 m for a 3.7 m lane (scaled with the lane
    /// width): 2.7 s at 7.5 m/s.
    pub max_step_m: f64,
}

impl Default for FilterConfig {
    /// Full-size defaults (3.7 m lane): lost beyond 0.5 m / 0.1 rad.
    fn default() -> Self {
        Self {
            enabled: true,
            offset_noise: 0.02,
            heading_noise: 0.005,
            curvature_noise: 2e-4,
            curvature_rate_noise: 2e-5,
            width_noise: 0.01,
            speed_noise_rel: 0.02,
            yaw_rate_noise: 0.01,
            unknown_yaw_rate_std: 0.3,
            nominal_dt_s: 1.0 / 30.0,
            transition_curvature_std: 0.005,
            transition_curvature_rate_std: 0.05,
            init_curvature_rate_std: 1e-4,
            row_noise_px: 0.7,
            correlation_length_m: 0.25,
            row_gate_sigma: 4.0,
            line_gate_scale: 1.0,
            max_roughness_px: 2.0,
            max_clutter_ratio: 0.5,
            min_rows: 8,
            gate_floor_px: 4.0,
            gate_max_px: 40.0,
            max_offset_std: 0.5,
            max_heading_std: 0.1,
            max_step_m: 20.0,
        }
    }
}

impl FilterConfig {
    /// The defaults scaled to a lane of `lane_width` m (lengths by
    /// `lane_width / 3.7`, curvatures by its inverse, curvature rates by its
    /// inverse square).
    pub fn for_lane_width(lane_width: f64) -> Self {
        let d = Self::default();
        let k = lane_width / 3.7;
        Self {
            offset_noise: d.offset_noise * k,
            curvature_noise: d.curvature_noise / k / k.sqrt(),
            curvature_rate_noise: d.curvature_rate_noise / (k * k) / k.sqrt(),
            width_noise: d.width_noise * k.sqrt(),
            init_curvature_rate_std: d.init_curvature_rate_std / (k * k),
            transition_curvature_std: d.transition_curvature_std / k,
            transition_curvature_rate_std: d.transition_curvature_rate_std / (k * k),
            correlation_length_m: d.correlation_length_m * k,
            max_offset_std: d.max_offset_std * k,
            max_step_m: d.max_step_m * k,
            ..d
        }
    }

    /// Finite, non-negative noises, positive gates and bounds.
    pub fn validate(&self) -> Result<(), LaneError> {
        let nonneg = [
            self.offset_noise,
            self.heading_noise,
            self.curvature_noise,
            self.curvature_rate_noise,
            self.width_noise,
            self.speed_noise_rel,
            self.yaw_rate_noise,
            self.unknown_yaw_rate_std,
            self.init_curvature_rate_std,
            self.transition_curvature_std,
            self.transition_curvature_rate_std,
        ];
        let pos = [
            self.nominal_dt_s,
            self.row_noise_px,
            self.correlation_length_m,
            self.row_gate_sigma,
            self.line_gate_scale,
            self.max_roughness_px,
            self.max_clutter_ratio,
            self.gate_floor_px,
            self.gate_max_px,
            self.max_offset_std,
            self.max_heading_std,
            self.max_step_m,
        ];
        let ok = nonneg.iter().all(|v| v.is_finite() && *v >= 0.0)
            && pos.iter().all(|v| v.is_finite() && *v > 0.0)
            && self.gate_floor_px <= self.gate_max_px
            && self.min_rows >= 4;
        if !ok {
            return Err(LaneError::InvalidConfig(format!(
                "FilterConfig: need finite non-negative noises, positive gates and bounds, gate_floor_px <= gate_max_px and min_rows >= 4, got {self:?}"
            )));
        }
        Ok(())
    }
}

/// χ² 99.9 % quantiles for 1..=5 degrees of freedom.
const CHI2_999: [f64; 5] = [10.828, 13.816, 16.266, 18.467, 20.515];

/// The χ² 99.9 % quantile for `dof` degrees of freedom (1..=5; clamped).
pub fn chi2_999(dof: usize) -> f64 {
    CHI2_999[dof.clamp(1, 5) - 1]
}

/// One measured row in information form: the gradient `h` of the predicted
/// signed distance, the residual `ν` (measured minus predicted, m) and its
/// variance `r` (m²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowInfo {
    /// Gradient of the signed distance with respect to the state.
    pub h: StateVector,
    /// Residual (m).
    pub nu: f64,
    /// Variance (m²).
    pub r: f64,
}

/// Accumulated information `A = Σ h hᵀ / r`, `b = Σ h ν / r` of a set of rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Information {
    /// `Σ h hᵀ / r`.
    pub a: StateMatrix,
    /// `Σ h ν / r`.
    pub b: StateVector,
    /// Rows added.
    pub rows: usize,
}

impl Default for Information {
    fn default() -> Self {
        Self {
            a: StateMatrix::zeros(),
            b: StateVector::zeros(),
            rows: 0,
        }
    }
}

impl Information {
    /// Adds one row.
    pub fn add(&mut self, row: &RowInfo) {
        let w = 1.0 / row.r;
        self.a += row.h * row.h.transpose() * w;
        self.b += row.h * (row.nu * w);
        self.rows += 1;
    }

    /// The normalised innovation squared of these rows against the prior
    /// covariance `p`, `bᵀ (A P A + A)⁺ b` (the covariance of `b` is
    /// `A P A + A`), and its degrees of freedom (the rank of `A`).
    pub fn nis(&self, p: &StateMatrix) -> (f64, usize) {
        let m = self.a * p * self.a + self.a;
        let m = 0.5 * (m + m.transpose());
        let eig = SymmetricEigen::new(m);
        let top = eig.eigenvalues.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
        if top.is_nan() || top <= 0.0 || !top.is_finite() {
            return (0.0, 0);
        }
        let mut nis = 0.0;
        let mut dof = 0;
        for (i, &l) in eig.eigenvalues.iter().enumerate() {
            if l > 1e-9 * top {
                let c = eig.eigenvectors.column(i).dot(&self.b);
                nis += c * c / l;
                dof += 1;
            }
        }
        (nis, dof)
    }

    /// Log-likelihood of these rows under the prior covariance `p`, up to a
    /// term common to every `p`: `−(NIS + ln det(I + A P))/2` (the marginal
    /// likelihood of the compressed measurement, by the matrix determinant
    /// lemma). Compares two priors for the same rows.
    pub fn log_likelihood(&self, p: &StateMatrix) -> f64 {
        let (nis, _) = self.nis(p);
        let m = StateMatrix::identity() + self.a * p;
        let det = m.determinant();
        if det.is_nan() || det <= 0.0 || !det.is_finite() {
            return f64::NEG_INFINITY;
        }
        -0.5 * (nis + det.ln())
    }
}

/// The filter proper: state, covariance and the prediction and update steps.
#[derive(Debug, Clone)]
pub struct LaneFilter {
    cfg: FilterConfig,
    x: StateVector,
    p: StateMatrix,
    transition: (f64, f64),
    scratch: Clothoid,
}

/// Symmetrises a covariance.
fn sym(p: &StateMatrix) -> StateMatrix {
    0.5 * (p + p.transpose())
}

impl LaneFilter {
    /// A filter at `state` with covariance `p`. Errors on an invalid config.
    pub fn new(cfg: FilterConfig, state: LaneState, p: StateMatrix) -> Result<Self, LaneError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            x: state.to_vector(),
            p: sym(&p),
            transition: (state.transition.max(0.0), state.transition_length),
            scratch: Clothoid::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &FilterConfig {
        &self.cfg
    }

    /// The state estimate (with its transition).
    pub fn state(&self) -> LaneState {
        LaneState::from_vector_at(&self.x, self.transition.0, self.transition.1)
    }

    /// The state as a vector.
    pub fn vector(&self) -> &StateVector {
        &self.x
    }

    /// The covariance (order of [`LaneState::to_vector`]).
    pub fn covariance(&self) -> &StateMatrix {
        &self.p
    }

    /// Replaces state (with its transition) and covariance.
    pub fn set(&mut self, state: LaneState, p: StateMatrix) {
        self.x = state.to_vector();
        self.transition = (state.transition.max(0.0), state.transition_length);
        self.p = sym(&p);
    }

    /// True while the offset and heading standard deviations are within
    /// [`FilterConfig::max_offset_std`] and [`FilterConfig::max_heading_std`]
    /// and everything is finite.
    pub fn within_bounds(&self) -> bool {
        let (se, sh) = (
            self.p[(OFFSET, OFFSET)].sqrt(),
            self.p[(HEADING, HEADING)].sqrt(),
        );
        self.x.iter().all(|v| v.is_finite())
            && self.p.iter().all(|v| v.is_finite())
            && se <= self.cfg.max_offset_std
            && sh <= self.cfg.max_heading_std
            && self.x[WIDTH] > 0.0
    }

    /// The state seen from the rear axle after `odo` (see the [module
    /// docs](self)), or `None` when the new rear axle has no unique foot on
    /// the centre line (beyond its centre of curvature).
    pub fn propagate(
        scratch: &mut Clothoid,
        x: &StateVector,
        transition: (f64, f64),
        odo: &Odometry,
    ) -> Option<StateVector> {
        let st = LaneState::from_vector_at(x, transition.0, transition.1);
        let (d, dpsi) = odo.displacement();
        let dist = d[0].hypot(d[1]);
        scratch.set(st, -dist - 0.1, dist + 0.1, (dist + 0.1) / 4.0);
        let (sn, cs) = st.heading.sin_cos();
        let guess = d[0] * cs + d[1] * sn;
        let (c, e) = scratch.project(d, Some(guess))?;
        let s = c.s;
        Some(StateVector::new(
            e,
            c.phi - dpsi,
            st.curvature_at(s),
            st.curvature_rate,
            st.width,
        ))
    }

    /// The transition after the car's foot moved by `ds` m along the
    /// centre line: its start moves closer (0 once reached, the length then
    /// shrinking); once its end is passed the curvature is constant again,
    /// so the curvature rate becomes 0 with its variance reset to
    /// [`FilterConfig::init_curvature_rate_std`] (uncorrelated).
    fn advance_transition(&mut self, ds: f64) {
        let (mut s_t, mut l) = self.transition;
        s_t -= ds;
        if s_t < 0.0 {
            l += s_t;
            s_t = 0.0;
        }
        if l <= 0.0 {
            l = f64::INFINITY;
            self.x[CURVATURE_RATE] = 0.0;
            for i in 0..N_STATE {
                self.p[(CURVATURE_RATE, i)] = 0.0;
                self.p[(i, CURVATURE_RATE)] = 0.0;
            }
            self.p[(CURVATURE_RATE, CURVATURE_RATE)] = self.cfg.init_curvature_rate_std.powi(2);
        }
        self.transition = (s_t, l);
    }

    /// The odometry used for a motion: measured, or the nominal straight
    /// step of [`Motion::Speed`]; and the yaw-rate standard deviation.
    fn odometry_of(&self, motion: &Motion) -> (Odometry, f64) {
        match motion {
            Motion::Odometry(o) => (*o, self.cfg.yaw_rate_noise),
            Motion::Speed(v) => (
                Odometry::new(*v, 0.0, self.cfg.nominal_dt_s),
                self.cfg.unknown_yaw_rate_std,
            ),
        }
    }

    /// Prediction to the next frame (see the [module docs](self)). Returns
    /// `false` (state unchanged) when the propagation fails, or when the
    /// step is longer than [`FilterConfig::max_step_m`] or turns by more
    /// than a quarter circle.
    pub fn predict(&mut self, motion: &Motion) -> bool {
        let (odo, sigma_r) = self.odometry_of(motion);
        // A step beyond what the lane model covers, or a turn of more than a
        // quarter circle, is not extrapolated (FilterConfig::max_step_m).
        let (d, dpsi) = odo.displacement();
        if !(d[0].hypot(d[1]) <= self.cfg.max_step_m && dpsi.abs() <= std::f64::consts::FRAC_PI_2) {
            return false;
        }
        let tr = self.transition;
        let Some(x1) = Self::propagate(&mut self.scratch, &self.x, tr, &odo) else {
            return false;
        };
        // The foot's advance along the centre line (for the transition).
        let (sn, cs) = self.x[HEADING].sin_cos();
        let foot_ds = d[0] * cs + d[1] * sn;
        // Jacobians by central differences.
        let steps = [1e-5, 1e-6, 1e-6, 1e-6, 1e-5];
        let mut f = StateMatrix::zeros();
        for j in 0..N_STATE {
            let h = steps[j] * (1.0 + self.x[j].abs());
            let mut xp = self.x;
            let mut xm = self.x;
            xp[j] += h;
            xm[j] -= h;
            let (Some(a), Some(b)) = (
                Self::propagate(&mut self.scratch, &xp, tr, &odo),
                Self::propagate(&mut self.scratch, &xm, tr, &odo),
            ) else {
                return false;
            };
            f.set_column(j, &((a - b) / (2.0 * h)));
        }
        let mut g = SMatrix::<f64, N_STATE, 2>::zeros();
        for j in 0..2 {
            let h = 1e-6 * (1.0 + [odo.speed_mps, odo.yaw_rate_rps][j].abs());
            let mut op = odo;
            let mut om = odo;
            if j == 0 {
                op.speed_mps += h;
                om.speed_mps -= h;
            } else {
                op.yaw_rate_rps += h;
                om.yaw_rate_rps -= h;
            }
            let (Some(a), Some(b)) = (
                Self::propagate(&mut self.scratch, &self.x, tr, &op),
                Self::propagate(&mut self.scratch, &self.x, tr, &om),
            ) else {
                return false;
            };
            g.set_column(j, &((a - b) / (2.0 * h)));
        }
        let c = &self.cfg;
        let sv = c.speed_noise_rel * odo.speed_mps.abs();
        let sodo = SMatrix::<f64, 2, 2>::new(sv * sv, 0.0, 0.0, sigma_r * sigma_r);
        let t = odo.dt_s;
        let ds = odo.speed_mps.hypot(odo.lateral_speed_mps) * t;
        let q = StateVector::new(
            c.offset_noise.powi(2) * t,
            c.heading_noise.powi(2) * t,
            c.curvature_noise.powi(2) * ds,
            c.curvature_rate_noise.powi(2) * ds,
            c.width_noise.powi(2) * ds,
        );
        let p =
            f * self.p * f.transpose() + g * sodo * g.transpose() + StateMatrix::from_diagonal(&q);
        if !(x1.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite())) {
            return false;
        }
        self.x = x1;
        self.p = sym(&p);
        self.advance_transition(foot_ds);
        true
    }

    /// One Gauss–Newton step of the iterated update: with the prior
    /// `(x̄, P̄)` (`prior_x`, `prior_info = P̄⁻¹`), the current iterate
    /// `self.x` and the rows' information `info` linearised there, solves
    /// `(P̄⁻¹ + A) δ = b − P̄⁻¹ (x − x̄)`, moves `x` by `δ` and sets the
    /// covariance to `(P̄⁻¹ + A)⁻¹`. Returns `|δ|` (∞ when singular: then nothing changes).
    pub fn update_step(
        &mut self,
        prior_x: &StateVector,
        prior_info: &StateMatrix,
        info: &Information,
    ) -> f64 {
        let a = sym(&(prior_info + info.a));
        let rhs = info.b - prior_info * (self.x - prior_x);
        let Some(ch) = a.cholesky() else {
            return f64::INFINITY;
        };
        let delta = ch.solve(&rhs);
        let p = ch.inverse();
        if !(delta.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite())) {
            return f64::INFINITY;
        }
        self.x += delta;
        self.p = sym(&p);
        delta.norm()
    }

    /// Conditions the covariance on the rows' information without moving the
    /// state: `P = (P̄⁻¹ + A)⁻¹` (the state is taken as given, e.g. from a
    /// separate single-frame fit). Returns `false` (nothing changed) when
    /// singular.
    pub fn condition(&mut self, prior_info: &StateMatrix, info: &Information) -> bool {
        let a = sym(&(prior_info + info.a));
        let Some(ch) = a.cholesky() else {
            return false;
        };
        let p = ch.inverse();
        if !p.iter().all(|v| v.is_finite()) {
            return false;
        }
        self.p = sym(&p);
        true
    }

    /// `P⁻¹` of the current covariance (`None` when not positive definite).
    pub fn information(&self) -> Option<StateMatrix> {
        self.p.cholesky().map(|c| sym(&c.inverse()))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn chi2_table_is_monotone() {
        for k in 1..5 {
            assert!(chi2_999(k) < chi2_999(k + 1));
        }
    }

    #[test]
    fn displacement_of_a_quarter_circle() {
        // r = 1 rad/s, v = 1 m/s for π/2 s: a quarter of the unit circle.
        let o = Odometry::new(1.0, 1.0, std::f64::consts::FRAC_PI_2);
        let (d, a) = o.displacement();
        assert!(
            (d[0] - 1.0).abs() < 1e-12 && (d[1] - 1.0).abs() < 1e-12,
            "{d:?}"
        );
        assert!((a - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }
}
