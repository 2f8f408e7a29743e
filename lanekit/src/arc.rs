//! Circular-arc lane model: two concentric circles (or parallel straight
//! lines, the zero-curvature limit) fitted to the left and right line points
//! in the vehicle frame.
//!
//! # Parameterisation
//!
//! A [`LaneArc`] is described relative to the vehicle origin `O` (the rear
//! axle centre on the ground) by three numbers, in the manner of Karimäki's
//! circle parameterisation (Nucl. Instr. Meth. A305, 1991), which has no
//! singularity at zero curvature:
//! - `offset` `e` (m): signed distance of `O` from the arc, positive when
//!   `O` lies LEFT of the arc (looking along its direction of travel);
//! - `heading` `θ` (rad): direction of the arc's tangent at the foot `F` of
//!   the perpendicular from `O`, in the vehicle frame (counter-clockwise
//!   positive, `|θ| < π/2` for a lane roughly aligned with the car);
//! - `curvature` `κ` (1/m): positive when the arc bends left.
//!
//! With the unit tangent `t = (cos θ, sin θ)` and left normal
//! `n = (−sin θ, cos θ)` the foot is `F = −e n = (e sin θ, −e cos θ)`. For
//! a point `p`, let `u = p·t` and `v = p·n + e` (its coordinates along the
//! tangent and the left normal at `F`) and `A = κ(u² + v²) − 2v`. Its signed
//! distance from the arc (left positive) is
//!
//! `d(p) = −A / (1 + √(1 + κA))`,
//!
//! which is `1/κ − |p − C|` for `κ > 0` (centre `C = F + n/κ`), `|p − C| − 1/|κ|`
//! for `κ < 0`, and `v` for `κ = 0`: exact, and smooth through the straight
//! limit.
//!
//! A lane is the centre arc and its width `w`: the left line is the
//! concentric arc `w/2` to its left (offset `e − w/2`, curvature
//! `κ/(1 − κw/2)`), the right line the one `w/2` to its right.
//!
//! # Fit
//!
//! [`fit_concentric`] minimises the sum of squared GEOMETRIC distances
//! `Σ (d(p_i) ∓ w/2)²` over `(e, θ, κ, w)` (`w` fixed when only one line is
//! seen) by Gauss–Newton with step halving, every linear step solved by
//! Givens-rotation QR of the Jacobian (never the normal equations). It
//! starts from a linear algebraic fit of the concentric conic family
//! `a(x² + y²) + b x + y + c_side = 0` (common `a`, `b`, one `c` per line;
//! normalising the `y` coefficient to 1 keeps the straight limit `a → 0`
//! regular for lanes within ±90° of the car's heading), solved by QR on data
//! centred at its centroid. For noise-free circles the algebraic start is
//! already exact; with noise the geometric refinement removes its bias. An
//! optional trimming pass drops points further than `trim_sigma` RMS from
//! the first fit and refits. Fixed-size state: no allocation.

#![allow(clippy::needless_range_loop)] // small fixed-size triangular algebra reads best with indices

use crate::LaneError;

/// A circular arc (straight line when `curvature == 0`) in the vehicle frame,
/// described relative to the vehicle origin (see the [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct LaneArc {
    /// Signed distance of the vehicle origin from the arc (m, positive =
    /// origin LEFT of the arc). For a lane centre line this is the lateral
    /// offset `e_y` of the car.
    pub offset: f64,
    /// Tangent direction of the arc at the foot of the perpendicular from the
    /// origin (rad, vehicle frame, counter-clockwise positive). The car's
    /// heading error relative to the lane is `−heading`.
    pub heading: f64,
    /// Signed curvature (1/m, positive = bends left).
    pub curvature: f64,
}

/// `sin(z)/z`, accurate near 0.
fn sinc(z: f64) -> f64 {
    if z.abs() < 1e-4 {
        1.0 - z * z / 6.0
    } else {
        z.sin() / z
    }
}

impl LaneArc {
    /// True when every parameter is finite.
    pub fn is_finite(&self) -> bool {
        self.offset.is_finite() && self.heading.is_finite() && self.curvature.is_finite()
    }

    /// The foot of the perpendicular from the origin, `(e sin θ, −e cos θ)` (m).
    pub fn foot(&self) -> [f64; 2] {
        let (s, c) = self.heading.sin_cos();
        [self.offset * s, -self.offset * c]
    }

    /// Local coordinates `(u, v)` of `p` along the tangent and the left
    /// normal at the foot (m).
    fn local(&self, p: [f64; 2]) -> (f64, f64) {
        self.local_sc(p, self.heading.sin_cos())
    }

    /// [`Self::local`] with the heading's `(sin, cos)` precomputed.
    #[inline]
    fn local_sc(&self, p: [f64; 2], (s, c): (f64, f64)) -> (f64, f64) {
        (p[0] * c + p[1] * s, -p[0] * s + p[1] * c + self.offset)
    }

    /// [`Self::signed_distance`] with the heading's `(sin, cos)` precomputed.
    #[inline]
    fn distance_sc(&self, p: [f64; 2], sc: (f64, f64)) -> f64 {
        let (u, v) = self.local_sc(p, sc);
        let k = self.curvature;
        let a = k * (u * u + v * v) - 2.0 * v;
        let s = (1.0 + k * a).max(0.0).sqrt();
        -a / (1.0 + s)
    }

    /// Signed distance of the point `p = [x, y]` (m, vehicle frame) from the
    /// arc, positive when `p` is LEFT of it:
    /// `−A / (1 + √(1 + κA))`, `A = κ(u² + v²) − 2v`. Points beyond the
    /// circle's centre (where the nearest point is on the far side) give the
    /// distance to the full circle.
    pub fn signed_distance(&self, p: [f64; 2]) -> f64 {
        self.distance_sc(p, self.heading.sin_cos())
    }

    /// Signed distance of `p` from the arc (m, left +) and the arc's tangent
    /// direction at the foot of the perpendicular from `p` (rad):
    /// `θ + atan2(κu, 1 − κv)`. For the origin this is `(offset, heading)`.
    pub fn frenet(&self, p: [f64; 2]) -> (f64, f64) {
        let (u, v) = self.local(p);
        let k = self.curvature;
        (
            self.signed_distance(p),
            self.heading + (k * u).atan2(1.0 - k * v),
        )
    }

    /// The concentric arc `delta` metres to the LEFT of this one (negative =
    /// right): offset `e − δ`, curvature `κ / (1 − κδ)`, same heading.
    /// `None` when `κδ >= 1` (the offset would pass the centre).
    pub fn shifted(&self, delta: f64) -> Option<LaneArc> {
        let g = 1.0 - self.curvature * delta;
        (g > 0.0).then_some(LaneArc {
            offset: self.offset - delta,
            heading: self.heading,
            curvature: self.curvature / g,
        })
    }

    /// `[x, y, heading, curvature]` (m, m, rad, 1/m) at arc length `s` (m)
    /// from the foot, positive forward along the tangent.
    pub fn point_at(&self, s: f64) -> [f64; 4] {
        let f = self.foot();
        let k = self.curvature;
        let half = 0.5 * k * s;
        let m = self.heading + half;
        let chord = s * sinc(half);
        [
            f[0] + chord * m.cos(),
            f[1] + chord * m.sin(),
            self.heading + k * s,
            k,
        ]
    }

    /// `(y, heading)` of the arc at the distance ahead `x` (m), on the branch
    /// through the foot where the arc is the graph of a function `y(x)`:
    /// with `Δx = x − F_x`, the tangent angle there is
    /// `φ = asin(sin θ + κ Δx)` and `y = F_y + Δx tan((θ + φ)/2)` (the chord
    /// of a circle bisects its end tangents; no division by `κ`). `None`
    /// beyond the arc's extreme in `x` (`|sin θ + κΔx| > 1`) or when the
    /// arc is not heading forward (`|θ| >= π/2`).
    pub fn y_at(&self, x: f64) -> Option<(f64, f64)> {
        if self.heading.is_nan() || self.heading.abs() >= std::f64::consts::FRAC_PI_2 {
            return None;
        }
        let f = self.foot();
        let dx = x - f[0];
        let sphi = self.heading.sin() + self.curvature * dx;
        if !(-1.0..=1.0).contains(&sphi) {
            return None;
        }
        let phi = sphi.asin();
        let y = f[1] + dx * (0.5 * (self.heading + phi)).tan();
        y.is_finite().then_some((y, phi))
    }

    /// Samples the arc at `x = x0 + i dx` for each `out[i]` as
    /// `[x, y, heading, curvature]` (m, m, rad, 1/m), on the branch through
    /// the foot ([`Self::y_at`]). Where `x` passes the arc's extreme in `x`
    /// (a curve turning through more than ±90° from the car's heading, e.g.
    /// a hairpin), sampling continues ALONG the arc in arc-length steps of
    /// `|dx|` past the extreme, so every sample stays on the arc; those
    /// samples' `x` (written in `out[i][0]`) then differs from `x0 + i dx`.
    /// Returns the number of points written (`out.len()`), or 0 with `out`
    /// untouched when `x0`, `dx` or the arc are not finite or the arc does
    /// not head forward at its foot.
    pub fn sample_x(&self, x0: f64, dx: f64, out: &mut [[f64; 4]]) -> usize {
        if !(x0.is_finite() && dx.is_finite() && self.is_finite())
            || self.heading.abs() >= std::f64::consts::FRAC_PI_2
        {
            return 0;
        }
        let f = self.foot();
        let k = self.curvature;
        let sin_th = self.heading.sin();
        for (i, o) in out.iter_mut().enumerate() {
            let x = x0 + i as f64 * dx;
            if let Some((y, phi)) = self.y_at(x) {
                *o = [x, y, phi, k];
                continue;
            }
            // Past the extreme x_e where the tangent is ±90°: continue along the arc.
            let phi_e = if sin_th + k * (x - f[0]) > 1.0 {
                std::f64::consts::FRAC_PI_2
            } else {
                -std::f64::consts::FRAC_PI_2
            };
            // k != 0 here (a straight line has no extreme).
            let s_e = (phi_e - self.heading) / k;
            let x_e = f[0] + (phi_e.sin() - sin_th) / k;
            let s = s_e + s_e.signum() * (x - x_e).abs();
            *o = self.point_at(s);
        }
        out.len()
    }
}

/// Options of [`fit_concentric`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ArcFitOptions {
    /// Largest number of Gauss–Newton iterations (>= 1).
    pub max_iterations: usize,
    /// Convergence: stop when the step changes the offset and width by less
    /// than this (m); the heading and curvature steps are scaled by the data
    /// extent (rad·m, 1/m·m²) and compared with it too.
    pub tolerance: f64,
    /// Trimming: after the first fit, points whose residual exceeds
    /// `trim_sigma` times the RMS residual (but at least `trim_floor`) are
    /// dropped and the fit repeated. 0 disables trimming.
    pub trim_sigma: f64,
    /// Smallest trimming threshold (m), so that a near-perfect fit does not
    /// discard points for their round-off residuals, nor a line's pixels for
    /// its painted width (default 1 µm; the tracker floors it at half its
    /// search margin).
    pub trim_floor: f64,
}

impl Default for ArcFitOptions {
    fn default() -> Self {
        Self {
            max_iterations: 20,
            tolerance: 1e-10,
            trim_sigma: 3.0,
            trim_floor: 1e-6,
        }
    }
}

impl ArcFitOptions {
    /// `max_iterations >= 1`, finite non-negative tolerance, trim factor and floor.
    pub fn validate(&self) -> Result<(), LaneError> {
        let ok = self.max_iterations >= 1
            && self.tolerance.is_finite()
            && self.tolerance >= 0.0
            && self.trim_sigma.is_finite()
            && self.trim_sigma >= 0.0
            && self.trim_floor.is_finite()
            && self.trim_floor >= 0.0;
        if ok {
            Ok(())
        } else {
            Err(LaneError::InvalidConfig(format!(
                "ArcFitOptions: invalid values {self:?}"
            )))
        }
    }
}

/// Result of [`fit_concentric`].
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ConcentricFit {
    /// The centre arc (midway between the lines).
    pub center: LaneArc,
    /// Lane width `w` (m): radial distance between the two lines (the given
    /// width when only one line was fitted).
    pub width: f64,
    /// RMS geometric residual over the points used (m).
    pub rms: f64,
    /// Points used (after trimming).
    pub used: usize,
    /// Gauss–Newton iterations run (all passes).
    pub iterations: usize,
}

/// Number of unknowns at most: e, θ, κ, w.
const NP: usize = 4;

/// Largest number of step halvings per Gauss–Newton iteration.
const MAX_HALVINGS: usize = 8;

/// Streaming least squares by Givens rotations: `min ‖J δ − r‖`.
#[derive(Debug, Clone, Copy)]
struct Givens<const N: usize> {
    r: [[f64; 5]; 4],
    n: usize,
    count: usize,
}

impl<const N: usize> Givens<N> {
    fn new(n: usize) -> Self {
        Self {
            r: [[0.0; 5]; 4],
            n: n.min(N),
            count: 0,
        }
    }

    /// Adds a row `a` (first `n` entries) with right-hand side `b`.
    fn push(&mut self, a: &[f64; 4], b: f64) {
        let n = self.n;
        let mut row = [0.0; 5];
        row[..n].copy_from_slice(&a[..n]);
        row[n] = b;
        for k in 0..n {
            let bk = row[k];
            if bk == 0.0 {
                continue;
            }
            let ak = self.r[k][k];
            let h = (ak * ak + bk * bk).sqrt();
            let (c, s) = (ak / h, bk / h);
            for j in k..=n {
                let rk = self.r[k][j];
                let rj = row[j];
                self.r[k][j] = c * rk + s * rj;
                row[j] = -s * rk + c * rj;
            }
        }
        self.count += 1;
    }

    fn solve(&self) -> Option<[f64; 4]> {
        let n = self.n;
        if self.count < n {
            return None;
        }
        let diag_max = (0..n).map(|k| self.r[k][k].abs()).fold(0.0, f64::max);
        let mut x = [0.0; 4];
        for k in (0..n).rev() {
            let d = self.r[k][k];
            if !d.is_finite() || d.abs() <= 1e-12 * diag_max || diag_max == 0.0 {
                return None;
            }
            let mut s = self.r[k][n];
            for j in k + 1..n {
                s -= self.r[k][j] * x[j];
            }
            x[k] = s / d;
        }
        x.iter().all(|v| v.is_finite()).then_some(x)
    }
}

/// Current parameters of the fit.
#[derive(Debug, Clone, Copy)]
struct Params {
    arc: LaneArc,
    width: f64,
}

/// Which points enter a pass: all, or those within `limit` of the arc model.
#[derive(Debug, Clone, Copy)]
struct Gate {
    prev: Option<(Params, (f64, f64))>,
    limit: f64,
}

impl Gate {
    fn around(q: Params, limit: f64) -> Self {
        Self {
            prev: Some((q, q.arc.heading.sin_cos())),
            limit,
        }
    }

    #[inline]
    fn keep(&self, p: [f64; 2], side: f64) -> bool {
        match self.prev {
            None => true,
            Some((q, sc)) => (q.arc.distance_sc(p, sc) - side * 0.5 * q.width).abs() <= self.limit,
        }
    }
}

/// A fit sample: a vehicle-frame point `[x, y]` (m) and its weight (>= 0).
pub trait ArcPoint: Copy {
    /// The point `[x, y]` (m).
    fn xy(&self) -> [f64; 2];
    /// Its least-squares weight (1 for a plain point).
    fn weight(&self) -> f64;
}

impl ArcPoint for [f64; 2] {
    fn xy(&self) -> [f64; 2] {
        *self
    }
    fn weight(&self) -> f64 {
        1.0
    }
}

/// `[x, y, weight]`: e.g. a pixel weighted by its intensity above the threshold.
impl ArcPoint for [f64; 3] {
    fn xy(&self) -> [f64; 2] {
        [self[0], self[1]]
    }
    fn weight(&self) -> f64 {
        self[2]
    }
}

fn usable<P: ArcPoint>(p: &P) -> bool {
    let q = p.xy();
    let w = p.weight();
    q[0].is_finite() && q[1].is_finite() && w.is_finite() && w > 0.0
}

/// Usable points of both sides: (point, side sign +1 left / −1 right, weight).
fn points<'a, P: ArcPoint>(
    left: &'a [P],
    right: &'a [P],
) -> impl Iterator<Item = ([f64; 2], f64, f64)> + 'a {
    left.iter()
        .map(|p| (p, 1.0))
        .chain(right.iter().map(|p| (p, -1.0)))
        .filter(|(p, _)| usable(*p))
        .map(|(p, s)| (p.xy(), s, p.weight()))
}

/// Algebraic start: `a(x'²+y'²) + b x' + y' + c_s = 0` in coordinates centred
/// at the centroid `m`, converted to the Karimäki form about the origin.
fn algebraic_start<P: ArcPoint>(
    left: &[P],
    right: &[P],
    width: Option<f64>,
    gate: Gate,
) -> Option<Params> {
    let (mut mx, mut my, mut sw) = (0.0, 0.0, 0.0);
    for (p, s, w) in points(left, right) {
        if gate.keep(p, s) {
            mx += w * p[0];
            my += w * p[1];
            sw += w;
        }
    }
    if sw.is_nan() || sw <= 0.0 {
        return None;
    }
    let (mx, my) = (mx / sw, my / sw);
    let both = width.is_none();
    // Unknowns [a, b, c_left, c_right] (both sides) or [a, b, c] (one side).
    let mut g = Givens::<NP>::new(if both { 4 } else { 3 });
    let (mut nl, mut nr) = (0usize, 0usize);
    for (p, s, wt) in points(left, right) {
        if !gate.keep(p, s) {
            continue;
        }
        let (x, y) = (p[0] - mx, p[1] - my);
        let sw = wt.sqrt();
        let mut row = [sw * (x * x + y * y), sw * x, 0.0, 0.0];
        if both {
            row[if s > 0.0 { 2 } else { 3 }] = sw;
        } else {
            row[2] = sw;
        }
        if s > 0.0 {
            nl += 1;
        } else {
            nr += 1;
        }
        g.push(&row, -sw * y);
    }
    if both && (nl < 2 || nr < 2) {
        return None;
    }
    let sol = g.solve()?;
    let (a, b) = (sol[0], sol[1]);
    // Back to the origin: a|p − m|² + b(x − mx) + (y − my) + c = 0
    //  → a|p|² + (b − 2a mx) x + (1 − 2a my) y + (a|m|² − b mx − my + c) = 0.
    let ny = 1.0 - 2.0 * a * my;
    if ny.is_nan() || ny.abs() <= 1e-12 {
        return None;
    }
    let a0 = a / ny;
    let b0 = (b - 2.0 * a * mx) / ny;
    let to_arc = |c: f64| -> Option<LaneArc> {
        let d0 = (a * (mx * mx + my * my) - b * mx - my + c) / ny;
        // Karimäki: θ = atan(−b), g = 1/√(1 − 4cos²θ a d), κ = −2 g cosθ a, e = 2 g cosθ d/(1 + g).
        let th = (-b0).atan();
        let ct = th.cos();
        let disc = 1.0 - 4.0 * ct * ct * a0 * d0;
        if disc.is_nan() || disc <= 0.0 {
            return None;
        }
        let gg = 1.0 / disc.sqrt();
        let arc = LaneArc {
            offset: 2.0 * gg * ct * d0 / (1.0 + gg),
            heading: th,
            curvature: -2.0 * gg * ct * a0,
        };
        arc.is_finite().then_some(arc)
    };
    if both {
        let l = to_arc(sol[2])?;
        let r = to_arc(sol[3])?;
        // e_l = e − w/2, e_r = e + w/2.
        let w = r.offset - l.offset;
        let e = 0.5 * (l.offset + r.offset);
        // Centre curvature from the left line: κ = κ_l / (1 + κ_l w/2), and from the right.
        let kl = l.curvature / (1.0 + l.curvature * 0.5 * w);
        let kr = r.curvature / (1.0 - r.curvature * 0.5 * w);
        let k = 0.5 * (kl + kr);
        let arc = LaneArc {
            offset: e,
            heading: l.heading,
            curvature: k,
        };
        (arc.is_finite() && w.is_finite()).then_some(Params { arc, width: w })
    } else {
        let w = width?;
        let line = to_arc(sol[2])?;
        // The single line is w/2 left (left side given) or right of the centre.
        let delta = if nl > 0 { -0.5 * w } else { 0.5 * w };
        let arc = line.shifted(delta)?;
        Some(Params { arc, width: w })
    }
}

/// Residual and Jacobian row of one point: `r = d(p) − s w/2`, derivatives
/// w.r.t. `(e, θ, κ, w)`:
/// `∂d/∂e = (1 − κv)/S`, `∂d/∂θ = −u(1 − κe)/S`,
/// `∂d/∂κ = −(u² + v²)/(2S) + A²/(2S(1 + S)²)`, `S = √(1 + κA)`.
fn residual_row(q: &Params, sc: (f64, f64), p: [f64; 2], side: f64) -> Option<(f64, [f64; 4])> {
    let arc = &q.arc;
    let (u, v) = arc.local_sc(p, sc);
    let k = arc.curvature;
    let a = k * (u * u + v * v) - 2.0 * v;
    let s2 = 1.0 + k * a;
    if s2.is_nan() || s2 <= 1e-12 {
        return None;
    }
    let s = s2.sqrt();
    let d = -a / (1.0 + s);
    let de = (1.0 - k * v) / s;
    let dth = -u * (1.0 - k * arc.offset) / s;
    let dk = -(u * u + v * v) / (2.0 * s) + a * a / (2.0 * s * (1.0 + s) * (1.0 + s));
    Some((d - side * 0.5 * q.width, [de, dth, dk, -side * 0.5]))
}

/// Weighted sum of squared residuals, sum of weights and count over the gated points.
fn cost<P: ArcPoint>(q: &Params, left: &[P], right: &[P], gate: Gate) -> (f64, f64, usize) {
    let mut c = 0.0;
    let mut sw = 0.0;
    let mut n = 0;
    let sc = q.arc.heading.sin_cos();
    for (p, s, w) in points(left, right) {
        if !gate.keep(p, s) {
            continue;
        }
        let d = q.arc.distance_sc(p, sc) - s * 0.5 * q.width;
        c += w * d * d;
        sw += w;
        n += 1;
    }
    (c, sw, n)
}

/// Gauss–Newton with step halving from `start`; returns the params and iterations.
fn gauss_newton<P: ArcPoint>(
    start: Params,
    left: &[P],
    right: &[P],
    fit_width: bool,
    gate: Gate,
    opts: &ArcFitOptions,
    extent: f64,
) -> (Params, usize) {
    let np = if fit_width { 4 } else { 3 };
    let mut q = start;
    let (mut c, _, _) = cost(&q, left, right, gate);
    let mut it = 0;
    while it < opts.max_iterations {
        it += 1;
        let mut g = Givens::<NP>::new(np);
        let sc = q.arc.heading.sin_cos();
        for (p, s, w) in points(left, right) {
            if !gate.keep(p, s) {
                continue;
            }
            if let Some((r, row)) = residual_row(&q, sc, p, s) {
                let sw = w.sqrt();
                g.push(&row.map(|v| sw * v), -sw * r);
            }
        }
        let Some(delta) = g.solve() else { break };
        let mut step = 1.0;
        let mut accepted = false;
        let c_before = c;
        let size = (delta[0].abs())
            .max(delta[1].abs() * extent)
            .max(delta[2].abs() * extent * extent)
            .max(if fit_width { delta[3].abs() } else { 0.0 });
        if size <= opts.tolerance.max(1e-15) {
            break; // converged: the full step is negligible
        }
        for h in 0..MAX_HALVINGS {
            let cand = Params {
                arc: LaneArc {
                    offset: q.arc.offset + step * delta[0],
                    heading: q.arc.heading + step * delta[1],
                    curvature: q.arc.curvature + step * delta[2],
                },
                width: if fit_width {
                    q.width + step * delta[3]
                } else {
                    q.width
                },
            };
            let (cc, _, _) = cost(&cand, left, right, gate);
            if cc.is_finite() && cand.arc.is_finite() && cc <= c {
                q = cand;
                c = cc;
                accepted = true;
                break;
            }
            // The full step at the minimum, within round-off: converged.
            if h == 0 && cc.is_finite() && cc <= c * (1.0 + 1e-10) {
                break;
            }
            step *= 0.5;
        }
        // Converged: no decrease, a negligible step, or a relative cost
        // decrease at round-off level.
        if !accepted || step * size <= opts.tolerance.max(1e-15) || c_before - c <= 1e-10 * c_before
        {
            break;
        }
    }
    (q, it)
}

/// Fits the lane's two lines as CONCENTRIC circular arcs (common centre,
/// radii differing by the lane width; parallel lines in the straight limit)
/// to vehicle-frame points `[x, y]` (m) of the left and right line, by
/// geometric least squares (see the [module docs](self) for the
/// parameterisation and the algorithm).
///
/// - both sides with >= 2 points and at least 4 in all: fits the centre arc
///   and the width (`width` is ignored);
/// - one side only: fits that line's arc and returns the centre arc `w/2`
///   to its right (left line given) or left (right line given), with `w =
///   width` (must be finite and > 0).
///
/// Non-finite points are ignored. Collinear points are a valid straight
/// line (`κ = 0`) unless they run across the car (constant `x`: the lane
/// would head ±90°). Errors (`Numerical`): too few points, a rank-deficient
/// design (all points at one spot, points only at one `x`), a fit that does
/// not converge to finite values, or a lane whose heading at the foot is not
/// within ±90°. Errors
/// (`InvalidConfig`): invalid `opts` or, with one side, an invalid `width`.
/// Never panics; allocates nothing.
///
/// ```
/// use lanekit::arc::{fit_concentric, ArcFitOptions, LaneArc};
/// // Lane of width 0.8 bending left with R = 4 m; car 0.1 m left of the centre, lane heading 0.05 rad.
/// let centre = LaneArc { offset: 0.1, heading: 0.05, curvature: 0.25 };
/// let pts = |d: f64| -> Vec<[f64; 2]> {
///     let line = centre.shifted(d).unwrap();
///     (0..30).map(|i| { let p = line.point_at(0.5 + 0.04 * i as f64); [p[0], p[1]] }).collect()
/// };
/// let fit = fit_concentric(&pts(0.4), &pts(-0.4), f64::NAN, &ArcFitOptions::default()).unwrap();
/// assert!((fit.center.offset - 0.1).abs() < 1e-9 && (fit.width - 0.8).abs() < 1e-9);
/// assert!((fit.center.curvature - 0.25).abs() < 1e-9 && (fit.center.heading - 0.05).abs() < 1e-9);
/// ```
pub fn fit_concentric(
    left: &[[f64; 2]],
    right: &[[f64; 2]],
    width: f64,
    opts: &ArcFitOptions,
) -> Result<ConcentricFit, LaneError> {
    fit_concentric_weighted(left, right, width, opts)
}

/// [`fit_concentric`] with per-point weights ([`ArcPoint`]: `[x, y]` has
/// weight 1, `[x, y, w]` weight `w`): minimises `Σ w_i (d(p_i) ∓ w/2)²`.
/// Points with a non-finite or non-positive weight are ignored; the RMS
/// residual is weighted (`√(Σ w r² / Σ w)`). Weighting line pixels by their
/// intensity above the binarization threshold makes each cross-section's
/// centroid sub-pixel accurate instead of snapping to whole pixels.
pub fn fit_concentric_weighted<P: ArcPoint>(
    left: &[P],
    right: &[P],
    width: f64,
    opts: &ArcFitOptions,
) -> Result<ConcentricFit, LaneError> {
    opts.validate()?;
    let nl = left.iter().filter(|p| usable(*p)).count();
    let nr = right.iter().filter(|p| usable(*p)).count();
    let both = nl >= 2 && nr >= 2;
    let (left, right) = if both {
        (left, right)
    } else if nl >= nr {
        (left, &right[..0])
    } else {
        (&left[..0], right)
    };
    let n = if both { nl + nr } else { nl.max(nr) };
    if n < if both { 5 } else { 3 } {
        return Err(LaneError::Numerical(format!(
            "fit_concentric: too few points ({nl} left, {nr} right)"
        )));
    }
    let fixed_width = if both {
        None
    } else {
        if !(width.is_finite() && width > 0.0) {
            return Err(LaneError::InvalidConfig(format!(
                "fit_concentric: one side needs a finite positive width, got {width}"
            )));
        }
        Some(width)
    };
    // Data extent (for step scaling): the largest distance from the origin.
    let extent = points(left, right)
        .map(|(p, _, _)| p[0].hypot(p[1]))
        .fold(1.0f64, f64::max);
    let all = Gate {
        prev: None,
        limit: f64::INFINITY,
    };
    let start = algebraic_start(left, right, fixed_width, all).ok_or_else(|| {
        LaneError::Numerical("fit_concentric: degenerate point set (algebraic fit failed)".into())
    })?;
    let (mut q, mut iterations) = gauss_newton(start, left, right, both, all, opts, extent);
    let (c, sw, used) = cost(&q, left, right, all);
    let mut rms = (c / sw.max(f64::MIN_POSITIVE)).sqrt();
    let mut used = used;
    if opts.trim_sigma > 0.0 {
        let trim = Gate::around(q, (opts.trim_sigma * rms).max(opts.trim_floor));
        let (_, _, kept) = cost(&q, left, right, trim);
        if kept < used && kept >= if both { 5 } else { 3 } {
            let (q2, it2) = gauss_newton(q, left, right, both, trim, opts, extent);
            let (c2, sw2, u2) = cost(&q2, left, right, trim);
            if q2.arc.is_finite() && u2 > 0 && sw2 > 0.0 {
                q = q2;
                rms = (c2 / sw2).sqrt();
                used = u2;
            }
            iterations += it2;
        }
    }
    let ok = q.arc.is_finite()
        && q.width.is_finite()
        && rms.is_finite()
        && q.arc.heading.abs() < std::f64::consts::FRAC_PI_2;
    if !ok {
        return Err(LaneError::Numerical(
            "fit_concentric: the fit did not converge to a forward-heading arc".into(),
        ));
    }
    Ok(ConcentricFit {
        center: q.arc,
        width: q.width,
        rms,
        used,
        iterations,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Points on the concentric line `d` metres left of `centre`, from arc
    /// length `s0` in `n` steps of `ds` (the analytic circle).
    fn line_points(centre: &LaneArc, d: f64, s0: f64, ds: f64, n: usize) -> Vec<[f64; 2]> {
        let line = centre.shifted(d).unwrap();
        (0..n)
            .map(|i| {
                let p = line.point_at(s0 + ds * i as f64);
                [p[0], p[1]]
            })
            .collect()
    }

    /// A small deterministic generator: uniform in [0, 1) (SplitMix64).
    fn uniform(state: &mut u64) -> f64 {
        *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal by Box–Muller.
    fn normal(state: &mut u64) -> f64 {
        let u1 = uniform(state).max(1e-300);
        let u2 = uniform(state);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    #[test]
    fn distance_matches_the_circle_geometry() {
        // κ = 0.5: centre C = F + n/κ; d(p) = 1/κ − |p − C|.
        let a = LaneArc {
            offset: 0.3,
            heading: 0.2,
            curvature: 0.5,
        };
        let f = a.foot();
        let n = [-a.heading.sin(), a.heading.cos()];
        let c = [f[0] + 2.0 * n[0], f[1] + 2.0 * n[1]];
        for p in [[1.0, 0.5], [-0.5, 2.0], [3.0, -1.0], [0.0, 0.0]] {
            let want = 2.0 - ((p[0] - c[0]).hypot(p[1] - c[1]));
            assert!((a.signed_distance(p) - want).abs() < 1e-12, "{p:?}");
        }
        // The origin is `offset` left of the arc, and the foot is on it.
        assert!((a.signed_distance([0.0, 0.0]) - 0.3).abs() < 1e-12);
        assert!(a.signed_distance(f).abs() < 1e-12);
        let (d, th) = a.frenet([0.0, 0.0]);
        assert!((d - 0.3).abs() < 1e-12 && (th - 0.2).abs() < 1e-12);
        // Negative curvature: centre on the right, d = |p − C| − 1/|κ|.
        let b = LaneArc {
            curvature: -0.25,
            ..a
        };
        let cb = [f[0] - 4.0 * n[0], f[1] - 4.0 * n[1]];
        let p = [2.0, -0.7];
        let want = (p[0] - cb[0]).hypot(p[1] - cb[1]) - 4.0;
        assert!((b.signed_distance(p) - want).abs() < 1e-12);
        // Straight: the signed distance from the line.
        let s = LaneArc {
            curvature: 0.0,
            ..a
        };
        let p = [5.0, 1.0];
        let want = (p[0] - f[0]) * -a.heading.sin() + (p[1] - f[1]) * a.heading.cos();
        assert!((s.signed_distance(p) - want).abs() < 1e-12);
    }

    #[test]
    fn sampling_stays_on_the_arc_through_a_hairpin() {
        let a = LaneArc {
            offset: -0.05,
            heading: 0.03,
            curvature: 0.5, // R = 2 m: the extreme in x is about 2 m ahead
        };
        let mut out = [[0.0; 4]; 60];
        assert_eq!(a.sample_x(0.0, 0.1, &mut out), 60);
        for (i, o) in out.iter().enumerate() {
            assert!(a.signed_distance([o[0], o[1]]).abs() < 1e-9, "{i}: {o:?}");
            assert_eq!(o[3], 0.5);
            if i < 19 {
                assert!((o[0] - 0.1 * i as f64).abs() < 1e-12);
                // Heading = the direction of the arc: the derivative of y(x).
                let (y1, _) = a.y_at(o[0] + 1e-6).unwrap();
                let (y0, _) = a.y_at(o[0] - 1e-6).unwrap();
                assert!(((y1 - y0) / 2e-6 - o[2].tan()).abs() < 1e-5);
            }
        }
        // Past the extreme the samples go on along the arc (x decreasing,
        // heading beyond 90°), one step of arc length apart.
        assert!(out[59][0] < out[30][0] && out[59][2] > std::f64::consts::FRAC_PI_2);
        let step = (out[40][0] - out[41][0]).hypot(out[40][1] - out[41][1]);
        assert!((step - 0.1).abs() < 1e-3, "{step}");
        // Non-finite inputs: nothing written.
        let mut o = [[7.0; 4]; 2];
        assert_eq!(a.sample_x(f64::NAN, 0.1, &mut o), 0);
        assert_eq!(o[0][0], 7.0);
    }

    #[test]
    fn noise_free_concentric_circles_are_recovered_exactly() {
        for (e, th, k, w) in [
            (0.1, 0.05, 0.25, 0.8),
            (-0.16, -0.05, -0.5, 0.8),
            (0.3, 0.08, 0.02, 0.8),
            (0.7, 0.05, 1.0 / 60.0, 3.6),
            (-0.5, -0.03, -1.0 / 500.0, 3.6),
            (0.2, 0.1, 0.0, 3.6),
            (0.0, 0.0, 1e-9, 1.0),
        ] {
            let c = LaneArc {
                offset: e,
                heading: th,
                curvature: k,
            };
            let scale = w / 0.8;
            let l = line_points(&c, 0.5 * w, 0.5 * scale, 0.03 * scale, 40);
            let r = line_points(&c, -0.5 * w, 0.6 * scale, 0.03 * scale, 35);
            let fit = fit_concentric(&l, &r, f64::NAN, &ArcFitOptions::default()).unwrap();
            let ctx = format!("{c:?} w {w}: {fit:?}");
            assert!((fit.center.offset - e).abs() < 1e-9, "{ctx}");
            assert!((fit.center.heading - th).abs() < 1e-9, "{ctx}");
            assert!((fit.center.curvature - k).abs() < 1e-9, "{ctx}");
            assert!((fit.width - w).abs() < 1e-9, "{ctx}");
            assert!(fit.rms < 1e-9 && fit.used == 75, "{ctx}");
            // One side alone with the true width gives the same centre arc.
            for (lft, rgt) in [(&l[..], &r[..0]), (&l[..0], &r[..])] {
                let one = fit_concentric(lft, rgt, w, &ArcFitOptions::default()).unwrap();
                assert!((one.center.offset - e).abs() < 1e-9, "{ctx}");
                assert!((one.center.heading - th).abs() < 1e-9, "{ctx}");
                assert!((one.center.curvature - k).abs() < 1e-9, "{ctx}");
                assert_eq!(one.width, w);
            }
        }
    }

    #[test]
    fn straight_limit_is_continuous() {
        // Curvatures shrinking to zero through both signs: the estimates
        // converge to the straight-line fit, no blow-up.
        let mut prev: Option<ConcentricFit> = None;
        for k in [1e-2, 1e-4, 1e-6, 1e-8, 0.0, -1e-8, -1e-6] {
            let c = LaneArc {
                offset: 0.12,
                heading: -0.04,
                curvature: k,
            };
            let l = line_points(&c, 0.4, 0.5, 0.02, 60);
            let r = line_points(&c, -0.4, 0.5, 0.02, 60);
            let fit = fit_concentric(&l, &r, f64::NAN, &ArcFitOptions::default()).unwrap();
            assert!((fit.center.curvature - k).abs() < 1e-9, "{k}: {fit:?}");
            assert!((fit.center.offset - 0.12).abs() < 1e-9);
            assert!((fit.center.heading + 0.04).abs() < 1e-9);
            if let Some(p) = prev {
                assert!((p.center.offset - fit.center.offset).abs() < 1e-6);
            }
            prev = Some(fit);
        }
    }

    #[test]
    fn noisy_recovery_is_unbiased_with_the_expected_spread() {
        // 1:10-like lane: R = 4 m, points 0.5..2.0 m ahead, Gaussian noise of
        // 5 mm normal to the lines (half a bird's-eye pixel). 200 trials.
        let c = LaneArc {
            offset: 0.08,
            heading: -0.06,
            curvature: 0.25,
        };
        let clean_l = line_points(&c, 0.4, 0.45, 0.01, 150);
        let clean_r = line_points(&c, -0.4, 0.5, 0.01, 150);
        let mut st = 12345u64;
        let sigma = 0.005;
        let trials = 200;
        let (mut se, mut sth, mut sk, mut sw) = (0.0, 0.0, 0.0, 0.0);
        let (mut se2, mut sth2) = (0.0, 0.0);
        for _ in 0..trials {
            let mut noisy = |pts: &[[f64; 2]], d: f64| -> Vec<[f64; 2]> {
                let line = c.shifted(d).unwrap();
                pts.iter()
                    .map(|p| {
                        // Move along the line's normal at p (towards its centre).
                        let (_, th) = line.frenet(*p);
                        let n = normal(&mut st) * sigma;
                        [p[0] - n * th.sin(), p[1] + n * th.cos()]
                    })
                    .collect()
            };
            let l = noisy(&clean_l, 0.4);
            let r = noisy(&clean_r, -0.4);
            let opts = ArcFitOptions {
                trim_sigma: 0.0,
                ..ArcFitOptions::default()
            };
            let f = fit_concentric(&l, &r, f64::NAN, &opts).unwrap();
            // The RMS residual estimates the noise level.
            assert!((f.rms / sigma - 1.0).abs() < 0.15, "{f:?}");
            let de = f.center.offset - c.offset;
            let dth = f.center.heading - c.heading;
            se += de;
            sth += dth;
            sk += f.center.curvature - c.curvature;
            sw += f.width - 0.8;
            se2 += de * de;
            sth2 += dth * dth;
        }
        let n = trials as f64;
        let (sd_e, sd_th) = ((se2 / n).sqrt(), (sth2 / n).sqrt());
        // Spread: a few mm and under 0.35° with 300 points of 5 mm noise
        // (measured 2.2 mm and 0.22°).
        assert!(
            sd_e < 0.004 && sd_th < 0.35f64.to_radians(),
            "{sd_e} {sd_th}"
        );
        // Unbiased: the means are within 3 standard errors of zero.
        assert!(
            (se / n).abs() < 3.0 * sd_e / n.sqrt(),
            "offset bias {}",
            se / n
        );
        assert!(
            (sth / n).abs() < 3.0 * sd_th / n.sqrt(),
            "heading bias {}",
            sth / n
        );
        assert!((sk / n).abs() < 0.01 && (sw / n).abs() < 0.002);
    }

    #[test]
    fn weighted_points_and_outliers() {
        let c = LaneArc {
            offset: 0.0,
            heading: 0.0,
            curvature: 0.1,
        };
        let mut l: Vec<[f64; 3]> = line_points(&c, 0.4, 0.5, 0.02, 60)
            .iter()
            .map(|p| [p[0], p[1], 2.0])
            .collect();
        let r: Vec<[f64; 3]> = line_points(&c, -0.4, 0.5, 0.02, 60)
            .iter()
            .map(|p| [p[0], p[1], 1.0])
            .collect();
        // A zero-weight point far off and a NaN weight are ignored.
        l.push([1.0, 5.0, 0.0]);
        l.push([1.0, 5.0, f64::NAN]);
        let f = fit_concentric_weighted(&l, &r, f64::NAN, &ArcFitOptions::default()).unwrap();
        assert!((f.center.curvature - 0.1).abs() < 1e-9 && f.used == 120);
        // Gross outliers are trimmed (unit weights).
        let mut lo: Vec<[f64; 2]> = line_points(&c, 0.4, 0.5, 0.02, 60);
        let ro = line_points(&c, -0.4, 0.5, 0.02, 60);
        let mut st = 7u64;
        for p in lo.iter_mut() {
            p[1] += 0.002 * normal(&mut st);
        }
        lo.push([1.0, 0.9]);
        lo.push([1.2, 1.0]);
        let opts = ArcFitOptions {
            trim_floor: 0.01,
            ..ArcFitOptions::default()
        };
        let f = fit_concentric(&lo, &ro, f64::NAN, &opts).unwrap();
        assert_eq!(f.used, 120);
        assert!((f.center.curvature - 0.1).abs() < 0.01 && (f.width - 0.8).abs() < 0.003);
    }

    #[test]
    fn degenerate_input_is_an_error_never_a_panic() {
        let o = ArcFitOptions::default();
        let c = LaneArc {
            offset: 0.0,
            heading: 0.0,
            curvature: 0.2,
        };
        let l = line_points(&c, 0.4, 0.5, 0.05, 10);
        // Nothing, too few points, non-finite points only.
        assert!(fit_concentric(&[], &[], 0.8, &o).is_err());
        assert!(fit_concentric(&l[..2], &[], 0.8, &o).is_err());
        assert!(
            fit_concentric(&[[f64::NAN, 1.0]; 10], &[[1.0, f64::INFINITY]; 10], 0.8, &o).is_err()
        );
        // One side needs a valid width.
        assert!(matches!(
            fit_concentric(&l, &[], f64::NAN, &o),
            Err(LaneError::InvalidConfig(_))
        ));
        assert!(fit_concentric(&l, &[], -1.0, &o).is_err());
        // All points at one spot; all points across the car at one x.
        assert!(fit_concentric(&[[1.0, 0.4]; 10], &[[1.0, -0.4]; 10], 0.8, &o).is_err());
        let across: Vec<[f64; 2]> = (0..10).map(|i| [1.0, 0.1 * i as f64]).collect();
        assert!(fit_concentric(&across, &[], 0.8, &o).is_err());
        // Collinear points along the car are a straight line, not an error.
        let along_l: Vec<[f64; 2]> = (0..10).map(|i| [0.5 + 0.1 * i as f64, 0.4]).collect();
        let along_r: Vec<[f64; 2]> = (0..10).map(|i| [0.5 + 0.1 * i as f64, -0.4]).collect();
        let f = fit_concentric(&along_l, &along_r, f64::NAN, &o).unwrap();
        assert!(f.center.curvature.abs() < 1e-12 && (f.width - 0.8).abs() < 1e-12);
        // Invalid options.
        let bad = ArcFitOptions {
            max_iterations: 0,
            ..o
        };
        assert!(fit_concentric(&along_l, &along_r, f64::NAN, &bad).is_err());
        // A shift past the centre has no arc.
        assert!(c.shifted(5.0).is_none());
        assert!(c.y_at(100.0).is_none());
    }
}
