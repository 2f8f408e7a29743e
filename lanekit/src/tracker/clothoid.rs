//! The clothoid lane model: geometry of the centre line `(e, θ, κ, κ')`
//! and of the lines `w/2` to either side of it, in the vehicle frame.
//!
//! # Parameterisation
//!
//! Relative to the vehicle origin `O` (the rear-axle centre on the ground,
//! ISO frame: x forward, y left), as [`crate::arc::LaneArc`] with one more
//! curvature term:
//! - `offset` `e` (m): signed distance of `O` from the centre line, positive
//!   when `O` lies LEFT of it (the lateral error `e_y`);
//! - `heading` `θ` (rad): the centre line's tangent direction at the foot
//!   `F = (e sin θ, −e cos θ)` of the perpendicular from `O`, counter-clockwise
//!   (left) positive; the car's heading error is `e_ψ = −θ`;
//! - `curvature` `κ` (1/m, left +) at `F`, and `curvature_rate` `κ'` (1/m²):
//!   along the arc length `s` from `F` the curvature is `κ + κ' s` (a
//!   clothoid, the road-design transition curve);
//! - `width` `w` (m): the lane lines are the parallel curves `±w/2` to the
//!   left and right of the centre line;
//! - `transition` `s_t` and `transition_length` `L` (m, not state
//!   components): where along the centre line the curvature changes at the
//!   rate `κ'`, from `s_t` ahead (0 = at the car) for `L` m (∞ = on): a bend
//!   entering the view begins at `s_t`; a clothoid ending in an arc ends at
//!   `s_t + L`. The curvature is `κ(s) = κ + κ' clamp(s − s_t, 0, L)`.
//!
//! The tangent angle is `φ(s) = θ + κ s + κ' Q(s)`, `Q(s) = ∫₀ˢ clamp(σ − s_t, 0, L) dσ`, and the centre line
//! `C(s) = F + ∫₀ˢ (cos φ, sin φ) dσ` (a Fresnel integral; evaluated by
//! three-point Gauss–Legendre quadrature over steps short enough that the
//! tangent turns by at most [`MAX_STEP_TURN`] rad, exact to ~1e-12 m per
//! metre). A [`Clothoid`] caches samples of `C` and of the integrals the
//! Jacobians need, so evaluations anywhere are one short quadrature step
//! from a cached sample and nothing is allocated per evaluation once the
//! cache has grown.
//!
//! # Distances and their Jacobians
//!
//! The signed distance (left +) of a point `p` from the line at lateral
//! offset `d` is `D(p) − d`, with `D = (p − C(s*))·n(s*)` at the foot `s*`
//! of the perpendicular (`(p − C(s*))·t(s*) = 0`; `t`, `n` the unit tangent
//! and left normal). Because the foot condition makes `D` stationary in
//! `s`, its gradient with respect to the state `q` is
//! `∂D/∂q = −(∂C/∂q)(s*)·n(s*)` with `∂C/∂e = (sin θ, −cos θ)`,
//! `∂C/∂θ = e (cos θ, sin θ) + ∫₀ˢ n`, `∂C/∂κ = ∫₀ˢ σ n dσ`,
//! `∂C/∂κ' = ∫₀ˢ Q(σ) n dσ`, and `∂(D − d)/∂w = ∓1/2` for the left/right line.

use nalgebra::{SMatrix, SVector};

use crate::arc::LaneArc;

/// Number of state components.
pub const N_STATE: usize = 5;
/// State vector `[offset, heading, curvature, curvature_rate, width]`.
pub type StateVector = SVector<f64, N_STATE>;
/// State covariance (same order as [`StateVector`]).
pub type StateMatrix = SMatrix<f64, N_STATE, N_STATE>;

/// Index of the offset `e` (m) in the state.
pub const OFFSET: usize = 0;
/// Index of the heading `θ` (rad).
pub const HEADING: usize = 1;
/// Index of the curvature `κ` (1/m).
pub const CURVATURE: usize = 2;
/// Index of the curvature rate `κ'` (1/m²).
pub const CURVATURE_RATE: usize = 3;
/// Index of the width `w` (m).
pub const WIDTH: usize = 4;

/// Largest turn of the tangent over one quadrature step (rad).
pub const MAX_STEP_TURN: f64 = 0.05;

/// The lane relative to the vehicle origin (rear axle centre on the ground;
/// see the [module docs](self) for the parameterisation).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LaneState {
    /// Signed distance of the rear axle from the centre line (m, positive =
    /// car LEFT of the centre line; `e_y`).
    pub offset: f64,
    /// Direction of the centre line at the foot of the perpendicular from
    /// the rear axle (rad, vehicle frame, left positive; the car's heading
    /// error is `−heading`).
    pub heading: f64,
    /// Curvature of the centre line at that foot (1/m, positive = bends left).
    pub curvature: f64,
    /// Change of the curvature per metre along the centre line (1/m²),
    /// from `transition` metres ahead of the foot on.
    pub curvature_rate: f64,
    /// Lane width between the two line centres (m).
    pub width: f64,
    /// Arc length from the foot where the curvature starts to change (m,
    /// ≥ 0; 0 = at the car): a bend entering the view begins there, and
    /// the curvature is `curvature` up to it. Not part of the state vector
    /// (the filter chooses it per frame, see [`crate::tracker`]).
    #[serde(default)]
    pub transition: f64,
    /// Length of the transition (m, > 0; `∞` = it does not end): beyond
    /// `transition + transition_length` the curvature is constant again
    /// (a clothoid between two arcs or straights, as roads are built).
    #[serde(default = "infinite")]
    pub transition_length: f64,
}

fn infinite() -> f64 {
    f64::INFINITY
}

impl Default for LaneState {
    /// Zeros, the transition at the car, unbounded.
    fn default() -> Self {
        Self {
            offset: 0.0,
            heading: 0.0,
            curvature: 0.0,
            curvature_rate: 0.0,
            width: 0.0,
            transition: 0.0,
            transition_length: f64::INFINITY,
        }
    }
}

impl LaneState {
    /// As a vector `[offset, heading, curvature, curvature_rate, width]`.
    pub fn to_vector(&self) -> StateVector {
        StateVector::new(
            self.offset,
            self.heading,
            self.curvature,
            self.curvature_rate,
            self.width,
        )
    }

    /// From a vector in the order of [`Self::to_vector`] (an unbounded
    /// transition at the car).
    pub fn from_vector(v: &StateVector) -> Self {
        Self::from_vector_at(v, 0.0, f64::INFINITY)
    }

    /// From a vector with the transition from `transition` m ahead over
    /// `length` m.
    pub fn from_vector_at(v: &StateVector, transition: f64, length: f64) -> Self {
        Self {
            offset: v[OFFSET],
            heading: v[HEADING],
            curvature: v[CURVATURE],
            curvature_rate: v[CURVATURE_RATE],
            width: v[WIDTH],
            transition,
            transition_length: length,
        }
    }

    /// True when every component is finite, the transition not behind the
    /// foot and its length positive (∞ allowed).
    pub fn is_finite(&self) -> bool {
        self.to_vector().iter().all(|v| v.is_finite())
            && self.transition.is_finite()
            && self.transition >= 0.0
            && self.transition_length > 0.0
    }

    /// Where the transition ends (m; ∞ when unbounded).
    #[inline]
    pub fn transition_end(&self) -> f64 {
        self.transition + self.transition_length
    }

    /// Arc length into the transition, `clamp(s − s_t, 0, L)` (m).
    #[inline]
    fn past(&self, s: f64) -> f64 {
        (s - self.transition).clamp(0.0, self.transition_length.max(0.0))
    }

    /// `Q(s) = ∫₀ˢ past(σ) dσ` (m², s ≥ 0; 0 behind the foot).
    #[inline]
    fn ramp_integral(&self, s: f64) -> f64 {
        let u = (s - self.transition).max(0.0);
        let l = self.transition_length.max(0.0);
        if u <= l {
            0.5 * u * u
        } else {
            l * (0.5 * l + (u - l))
        }
    }

    /// The osculating circle of the centre line at the foot (offset,
    /// heading and curvature; the curvature rate dropped).
    pub fn center_arc(&self) -> LaneArc {
        LaneArc {
            offset: self.offset,
            heading: self.heading,
            curvature: self.curvature,
        }
    }

    /// Tangent angle `φ(s) = θ + κ s + κ' Q(s)` of the centre line (rad),
    /// `Q(s) = ∫₀ˢ clamp(σ − s_t, 0, L) dσ` (`s_t` the transition, `L` its length).
    #[inline]
    pub fn angle_at(&self, s: f64) -> f64 {
        self.heading + s * self.curvature + self.curvature_rate * self.ramp_integral(s)
    }

    /// Curvature `κ + κ' clamp(s − s_t, 0, L)` of the centre line at arc length `s` (1/m).
    #[inline]
    pub fn curvature_at(&self, s: f64) -> f64 {
        self.curvature + self.curvature_rate * self.past(s)
    }

    /// The foot of the perpendicular from the origin, `(e sin θ, −e cos θ)` (m).
    pub fn foot(&self) -> [f64; 2] {
        let (s, c) = self.heading.sin_cos();
        [self.offset * s, -self.offset * c]
    }

    /// The centre line at arc length `s` (m from the foot), integrated from
    /// the foot (cost grows with `|s|`; [`Clothoid`] caches samples).
    pub fn point_at(&self, s: f64) -> CurveSample {
        integrate(self, &origin_sample(self), s, SAMPLE_CAP)
    }

    /// Arc lengths `(s₋, s₊)` bounding the branch through the foot where the
    /// tangent stays within ±90° of the vehicle's x axis, i.e. where the
    /// centre line is a graph `y(x)` (±1e6 m when it does not leave it).
    pub fn branch(&self) -> (f64, f64) {
        let half = std::f64::consts::FRAC_PI_2;
        let s_t = self.transition.max(0.0);
        let s_e = self.transition_end();
        let (mut lo, mut hi) = (-1e6f64, 1e6f64);
        let (k0, k1) = (self.curvature, self.curvature_rate);
        for target in [half, -half] {
            let c = self.heading - target;
            // Up to the transition (and behind the foot): θ + κ s = target.
            if k0 != 0.0 {
                let r = -c / k0;
                if r < 0.0 {
                    lo = lo.max(r);
                } else if r > 0.0 && r <= s_t {
                    hi = hi.min(r);
                }
            }
            // In it, u = s − s_t in [0, L]: (c + κ s_t) + κ u + κ'/2 u² = 0.
            let (qa, qb, qc) = (0.5 * k1, k0, c + k0 * s_t);
            let mut roots = [f64::NAN; 2];
            if qa.abs() < 1e-300 {
                if qb != 0.0 {
                    roots[0] = -qc / qb;
                }
            } else {
                let disc = qb * qb - 4.0 * qa * qc;
                if disc >= 0.0 {
                    let sign = if qb >= 0.0 { 1.0 } else { -1.0 };
                    let q = -0.5 * (qb + sign * disc.sqrt());
                    roots = [q / qa, if q != 0.0 { qc / q } else { f64::NAN }];
                }
            }
            for u in roots {
                if u.is_finite() && u >= 0.0 && s_t + u <= s_e && s_t + u > 0.0 {
                    hi = hi.min(s_t + u);
                }
            }
            // Beyond its end: linear again with the end's angle and curvature.
            if s_e.is_finite() {
                let k_end = self.curvature_at(s_e);
                if k_end != 0.0 {
                    let r = s_e + (target - self.angle_at(s_e)) / k_end;
                    if r >= s_e && r > 0.0 {
                        hi = hi.min(r);
                    }
                }
            }
        }
        (lo, hi)
    }

    /// Samples the centre line at `x = x0 + i dx` for each `out[i]` as
    /// `[x, y, heading, curvature]` (m, m, rad, 1/m), on the branch through
    /// the foot where it is a graph `y(x)` ([`Self::branch`]); past that
    /// branch's extreme in `x` (the tangent at ±90° from the car's heading,
    /// e.g. in a hairpin) sampling continues ALONG the curve, `|x − x_e|`
    /// beyond the extreme `x_e` in arc length, so those samples' `x` differs
    /// from `x0 + i dx` (as [`LaneArc::sample_x`]). Marches along the curve
    /// from sample to sample: no allocation, cost linear in the sampled
    /// length. Returns the number of points written (`out.len()`), or 0
    /// (output untouched) when the inputs are not finite or the centre line
    /// does not head forward at its foot (`|θ| ≥ π/2`).
    pub fn sample_x(&self, x0: f64, dx: f64, out: &mut [[f64; 4]]) -> usize {
        if !(x0.is_finite() && dx.is_finite() && self.is_finite())
            || self.heading.abs() >= std::f64::consts::FRAC_PI_2
        {
            return 0;
        }
        let (s_lo, s_hi) = self.branch();
        let mut cur = origin_sample(self);
        for (i, o) in out.iter_mut().enumerate() {
            let x = x0 + i as f64 * dx;
            let c = self.solve_x(&mut cur, x, s_lo, s_hi);
            *o = [c.p[0], c.p[1], c.phi, self.curvature_at(c.s)];
        }
        out.len()
    }

    /// The point of the branch `(s_lo, s_hi)` at distance ahead `x`, or the
    /// continuation past the branch's extreme; `cur` (a sample of this
    /// curve) is moved along to the last point on the branch.
    fn solve_x(&self, cur: &mut CurveSample, x: f64, s_lo: f64, s_hi: f64) -> CurveSample {
        let reach = 10.0 * (1.0 + (x - cur.p[0]).abs());
        let (mut a, mut b) = ((cur.s - reach).max(s_lo), (cur.s + reach).min(s_hi));
        for _ in 0..80 {
            let f = cur.p[0] - x;
            if f.abs() <= 1e-12 * (1.0 + x.abs()) {
                break;
            }
            if f > 0.0 {
                b = b.min(cur.s);
            } else {
                a = a.max(cur.s);
            }
            let c = cur.phi.cos();
            let newton = cur.s - f / c;
            let next = if c > 1e-9 && newton > a && newton < b {
                newton
            } else if f < 0.0 && b >= s_hi {
                // Towards the forward extreme.
                let e = integrate(self, cur, s_hi, SAMPLE_CAP);
                if e.p[0] <= x {
                    *cur = e;
                    return integrate(self, &e, s_hi + (x - e.p[0]), SAMPLE_CAP);
                }
                0.5 * (a + b)
            } else if f > 0.0 && a <= s_lo {
                let e = integrate(self, cur, s_lo, SAMPLE_CAP);
                if e.p[0] >= x {
                    *cur = e;
                    return integrate(self, &e, s_lo - (e.p[0] - x), SAMPLE_CAP);
                }
                0.5 * (a + b)
            } else {
                0.5 * (a + b)
            };
            *cur = integrate(self, cur, next, SAMPLE_CAP);
            if (b - a).abs() < 1e-13 {
                break;
            }
        }
        *cur
    }
}

/// Longest quadrature step when sampling without a cache (m).
const SAMPLE_CAP: f64 = 0.5;

/// A point of the centre line with the integrals its Jacobians need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveSample {
    /// Arc length from the foot (m, forward positive).
    pub s: f64,
    /// Position `C(s)` (m, vehicle frame).
    pub p: [f64; 2],
    /// Tangent angle `φ(s)` (rad).
    pub phi: f64,
    /// `(cos φ, sin φ)`, kept with `φ` (the quadrature steps rotate it by
    /// the small angle of each step instead of calling `sin_cos`).
    pub dir: [f64; 2],
    /// `∫₀ˢ σ n(σ) dσ` (m²).
    pub i1: [f64; 2],
    /// `∫₀ˢ Q(σ) n(σ) dσ` (m³), `Q` as in [`LaneState::angle_at`].
    pub i2: [f64; 2],
}

impl Default for CurveSample {
    fn default() -> Self {
        Self {
            s: 0.0,
            p: [0.0; 2],
            phi: 0.0,
            dir: [1.0, 0.0],
            i1: [0.0; 2],
            i2: [0.0; 2],
        }
    }
}

impl CurveSample {
    /// Unit tangent `(cos φ, sin φ)`.
    #[inline]
    pub fn tangent(&self) -> [f64; 2] {
        self.dir
    }

    /// Unit left normal `(−sin φ, cos φ)`.
    #[inline]
    pub fn normal(&self) -> [f64; 2] {
        [-self.dir[1], self.dir[0]]
    }

    /// `(cos, sin)` of `φ + δ` from this sample's `(cos φ, sin φ)`.
    #[inline]
    fn rotated(&self, delta: f64) -> [f64; 2] {
        let (sd, cd) = small_sin_cos(delta);
        let [c, s] = self.dir;
        [c * cd - s * sd, s * cd + c * sd]
    }
}

/// `(sin δ, cos δ)`: Taylor series through δ⁹ / δ⁸ for `|δ| ≤ 0.1` (the
/// turn of a quadrature step; truncation below 1e-21), else `sin_cos`.
#[inline]
fn small_sin_cos(d: f64) -> (f64, f64) {
    if d.abs() > 0.1 {
        return d.sin_cos();
    }
    // Horner in δ² with the Taylor coefficients as constants: products
    // only (a division by a constant is not turned into a product).
    const S: [f64; 4] = [-1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362_880.0];
    const C: [f64; 4] = [-1.0 / 2.0, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40_320.0];
    let d2 = d * d;
    let sin = d + d * d2 * (S[0] + d2 * (S[1] + d2 * (S[2] + d2 * S[3])));
    let cos = 1.0 + d2 * (C[0] + d2 * (C[1] + d2 * (C[2] + d2 * C[3])));
    (sin, cos)
}

/// Gauss–Legendre 3-point nodes on [0, 1] and weights.
const GL_X: [f64; 3] = [
    0.5 - 0.387_298_334_620_741_7,
    0.5,
    0.5 + 0.387_298_334_620_741_7,
];
const GL_W: [f64; 3] = [5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0];

/// One quadrature step of length `h` from `a` (any sign of `h`).
fn step(st: &LaneState, a: &CurveSample, h: f64) -> CurveSample {
    let mut out = *a;
    for (&x, &w) in GL_X.iter().zip(&GL_W) {
        let s = a.s + x * h;
        let [cs, sn] = a.rotated(st.angle_at(s) - a.phi);
        let wh = w * h;
        out.p[0] += wh * cs;
        out.p[1] += wh * sn;
        // n = (−sin, cos)
        out.i1[0] -= wh * s * sn;
        out.i1[1] += wh * s * cs;
        let q = st.ramp_integral(s);
        out.i2[0] -= wh * q * sn;
        out.i2[1] += wh * q * cs;
    }
    out.s = a.s + h;
    out.phi = st.angle_at(out.s);
    out.dir = a.rotated(out.phi - a.phi);
    out
}

/// Longest step (m) keeping the tangent's turn within [`MAX_STEP_TURN`]
/// around arc length `s` (and at most `cap`).
fn max_step(st: &LaneState, s: f64, cap: f64) -> f64 {
    let k = st
        .curvature_at(s)
        .abs()
        .max(st.curvature_at(s + cap.copysign(1.0)).abs())
        + st.curvature_rate.abs() * cap;
    if k > 0.0 {
        (MAX_STEP_TURN / k).min(cap)
    } else {
        cap
    }
}

/// Integrates from `a` to arc length `s_to` in steps of at most `cap` m
/// (and [`MAX_STEP_TURN`] rad).
fn integrate(st: &LaneState, a: &CurveSample, s_to: f64, cap: f64) -> CurveSample {
    let mut cur = *a;
    let mut guard = 0;
    while (s_to - cur.s).abs() > 0.0 && guard < 100_000 {
        let left = s_to - cur.s;
        let mut h = max_step(st, cur.s, cap).min(left.abs());
        // Never step across the transition's ends (the curvature has kinks there).
        for t in [st.transition, st.transition_end()] {
            if t > 0.0 && t.is_finite() && (cur.s - t) * (cur.s + h.copysign(left) - t) < 0.0 {
                h = (t - cur.s).abs();
            }
        }
        cur = step(st, &cur, h.copysign(left));
        for t in [st.transition, st.transition_end()] {
            if (cur.s - t).abs() < 1e-12 {
                cur.s = t;
            }
        }
        guard += 1;
    }
    cur.s = s_to;
    cur
}

/// The foot sample (arc length 0).
fn origin_sample(st: &LaneState) -> CurveSample {
    let (sn, cs) = st.heading.sin_cos();
    CurveSample {
        s: 0.0,
        p: st.foot(),
        phi: st.heading,
        dir: [cs, sn],
        i1: [0.0; 2],
        i2: [0.0; 2],
    }
}

/// The centre line of a [`LaneState`] with cached samples over an arc-length
/// range (see the [module docs](self)). Reuse one value across frames:
/// [`Clothoid::set`] refills the cache without allocating once it has grown.
#[derive(Debug, Clone, Default)]
pub struct Clothoid {
    state: LaneState,
    samples: Vec<CurveSample>,
    s_lo: f64,
    h: f64,
}

/// Largest number of cached samples (the range is sampled more coarsely
/// beyond it).
pub const MAX_SAMPLES: usize = 4096;

impl Clothoid {
    /// The centre line of `state`, cached over arc lengths `s_lo..=s_hi` (m)
    /// at a spacing of at most `h_max` m.
    pub fn new(state: LaneState, s_lo: f64, s_hi: f64, h_max: f64) -> Self {
        let mut c = Self::default();
        c.set(state, s_lo, s_hi, h_max);
        c
    }

    /// Refills the cache for `state` over `s_lo..=s_hi` (m; swapped if
    /// reversed, widened to contain 0) at a spacing of at most `h_max` m
    /// (at least `(s_hi − s_lo)/MAX_SAMPLES`). Non-finite inputs give an
    /// empty cache (every evaluation then integrates from the foot).
    pub fn set(&mut self, state: LaneState, s_lo: f64, s_hi: f64, h_max: f64) {
        self.state = state;
        self.samples.clear();
        let (mut lo, mut hi) = if s_lo <= s_hi {
            (s_lo, s_hi)
        } else {
            (s_hi, s_lo)
        };
        lo = lo.min(0.0);
        hi = hi.max(0.0);
        if !(state.is_finite() && lo.is_finite() && hi.is_finite() && h_max > 0.0) {
            self.s_lo = 0.0;
            self.h = 1.0;
            return;
        }
        let span = hi - lo;
        let h = h_max.max(span / (MAX_SAMPLES - 1) as f64).max(1e-9);
        let n_back = (-lo / h).ceil() as usize;
        let n_fwd = (hi / h).ceil() as usize;
        self.s_lo = -(n_back as f64) * h;
        self.h = h;
        let o = origin_sample(&state);
        self.samples.resize(n_back + n_fwd + 1, o);
        // Each cached direction exact (no drift of the rotations along the
        // chain): one `sin_cos` a sample; evaluations step from these.
        let exact = |mut c: CurveSample| {
            let (sn, cs) = c.phi.sin_cos();
            c.dir = [cs, sn];
            c
        };
        let mut cur = o;
        for i in (0..n_back).rev() {
            cur = exact(integrate(&state, &cur, self.s_lo + i as f64 * h, h));
            self.samples[i] = cur;
        }
        cur = o;
        for i in 1..=n_fwd {
            cur = exact(integrate(&state, &cur, i as f64 * h, h));
            self.samples[n_back + i] = cur;
        }
    }

    /// The lane state of this centre line.
    pub fn state(&self) -> &LaneState {
        &self.state
    }

    /// The cached samples (arc lengths `s_lo + i h`).
    pub fn samples(&self) -> &[CurveSample] {
        &self.samples
    }

    /// Arc-length range of the cache (m).
    pub fn range(&self) -> (f64, f64) {
        match self.samples.last() {
            Some(l) => (self.s_lo, l.s),
            None => (0.0, 0.0),
        }
    }

    /// The centre line at arc length `s` (m): one short quadrature step from
    /// the nearest cached sample (integrated from the cache's end beyond it).
    pub fn eval(&self, s: f64) -> CurveSample {
        if self.samples.is_empty() || !s.is_finite() {
            let o = origin_sample(&self.state);
            return if s.is_finite() {
                integrate(&self.state, &o, s, 0.5)
            } else {
                o
            };
        }
        let n = self.samples.len();
        let i = ((s - self.s_lo) / self.h).round();
        let i = if i.is_nan() {
            0
        } else {
            i.clamp(0.0, (n - 1) as f64) as usize
        };
        integrate(&self.state, &self.samples[i], s, self.h)
    }

    /// The cached sample nearest to `p` (squared distance; linear scan).
    fn nearest_sample(&self, p: [f64; 2]) -> f64 {
        let mut best = (f64::INFINITY, 0.0);
        for c in &self.samples {
            let d = (p[0] - c.p[0]).powi(2) + (p[1] - c.p[1]).powi(2);
            if d < best.0 {
                best = (d, c.s);
            }
        }
        best.1
    }

    /// The foot of the perpendicular from `p` to the centre line, by Newton
    /// iterations on `(p − C(s))·t(s) = 0` from `s_guess` (or from the nearest
    /// cached sample when `None`). Returns the foot sample and the signed
    /// distance `D = (p − C)·n` (m, `p` left of the centre line +), or `None`
    /// when the iteration does not converge or `p` lies beyond the centre of
    /// curvature (`κ(s*) D ≥ 1`, where the perpendicular foot is not unique).
    pub fn project(&self, p: [f64; 2], s_guess: Option<f64>) -> Option<(CurveSample, f64)> {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return None;
        }
        let mut s = s_guess
            .filter(|s| s.is_finite())
            .unwrap_or_else(|| self.nearest_sample(p));
        let scale = 1.0 + p[0].abs() + p[1].abs();
        for _ in 0..30 {
            let c = self.eval(s);
            let t = c.tangent();
            let n = c.normal();
            let r = [p[0] - c.p[0], p[1] - c.p[1]];
            let f = r[0] * t[0] + r[1] * t[1];
            let dist = r[0] * n[0] + r[1] * n[1];
            let k = self.state.curvature_at(s);
            let fp = -1.0 + k * dist;
            if fp >= -1e-6 {
                return None;
            }
            let ds = -f / fp;
            // Keep steps within a quarter turn of the tangent.
            let lim = if k.abs() > 0.0 {
                (0.5 / k.abs()).max(1e-3)
            } else {
                f64::INFINITY
            };
            s += ds.clamp(-lim, lim);
            // Newton converges quadratically: after a step of 1e-7 (scaled)
            // the foot is within about κ·1e-14 m, so that step is the last
            // (dropping the verifying iteration took a sixth off a tracked
            // frame in criterion).
            if ds.abs() <= 1e-7 * scale {
                let c = self.eval(s);
                let n = c.normal();
                let d = (p[0] - c.p[0]) * n[0] + (p[1] - c.p[1]) * n[1];
                return (self.state.curvature_at(s) * d < 1.0).then_some((c, d));
            }
        }
        None
    }

    /// Gradient of the signed distance `D − d` of a point from the line at
    /// lateral offset `d = side · w/2` (`side` +1 left line, −1 right line,
    /// 0 centre line) with respect to the state, at the foot sample `c`
    /// (from [`Self::project`]); see the [module docs](self).
    pub fn distance_gradient(&self, c: &CurveSample, side: f64) -> StateVector {
        let st = &self.state;
        let n = c.normal();
        let (sth, cth) = st.heading.sin_cos();
        // ∫₀ˢ n = rot90(C(s) − F)
        let f = st.foot();
        let i0 = [-(c.p[1] - f[1]), c.p[0] - f[0]];
        let dot = |a: [f64; 2]| a[0] * n[0] + a[1] * n[1];
        StateVector::new(
            -dot([sth, -cth]),
            -dot([st.offset * cth + i0[0], st.offset * sth + i0[1]]),
            -dot(c.i1),
            -dot(c.i2),
            -0.5 * side,
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn branch_of_a_straight_line_is_unbounded_and_of_a_circle_is_a_quarter_turn() {
        let st = LaneState {
            width: 1.0,
            ..LaneState::default()
        };
        assert_eq!(st.branch(), (-1e6, 1e6));
        let st = LaneState {
            curvature: 0.5,
            ..st
        };
        let (lo, hi) = st.branch();
        let q = std::f64::consts::FRAC_PI_2 / 0.5;
        assert!(
            (hi - q).abs() < 1e-12 && (lo + q).abs() < 1e-12,
            "{lo} {hi}"
        );
    }

    /// The series agrees with `sin_cos` to round-off on its whole range.
    #[test]
    fn small_sin_cos_is_sin_cos_to_round_off() {
        for i in -1000..=1000 {
            let d = 0.1 * i as f64 / 1000.0;
            let (s, c) = small_sin_cos(d);
            let (s0, c0) = d.sin_cos();
            assert!(
                (s - s0).abs() <= 2e-17 && (c - c0).abs() <= 2.3e-16,
                "δ = {d}"
            );
        }
    }

    /// Evaluations step from the cached samples by rotating their exact
    /// directions: `dir` is `(cos φ, sin φ)` to round-off everywhere, in a
    /// tight clothoid bend, inside the cache and far beyond it (many chained
    /// steps).
    #[test]
    fn the_rotated_directions_are_the_cosine_and_sine_of_the_angle() {
        let st = LaneState {
            heading: 0.3,
            curvature: 0.8,
            curvature_rate: -0.4,
            width: 0.8,
            transition: 0.5,
            transition_length: 1.5,
            ..LaneState::default()
        };
        let c = Clothoid::new(st, -1.0, 3.0, 0.02);
        let mut worst: f64 = 0.0;
        for i in 0..=800 {
            let e = c.eval(-2.0 + 8.0 * i as f64 / 800.0);
            let (sn, cs) = e.phi.sin_cos();
            worst = worst.max((e.dir[0] - cs).abs()).max((e.dir[1] - sn).abs());
        }
        assert!(worst <= 1e-13, "worst direction error {worst}");
    }
}
