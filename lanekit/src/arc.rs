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
//! [`fit_concentric_weighted`] minimises the sum of squared GEOMETRIC
//! distances `Σ w (d(p_i) ∓ w/2)²` over `(e, θ, κ, w)` (`w` fixed when only
//! one line is seen) by Gauss–Newton with step halving. It starts from a
//! linear algebraic fit of the concentric conic family
//! `a(x² + y²) + b x + y + c_side = 0` (common `a`, `b`, one `c` per line;
//! normalising the `y` coefficient to 1 keeps the straight limit `a → 0`
//! regular for lanes within ±90° of the car's heading) on data centred at
//! its centroid. For noise-free circles the algebraic start is already
//! exact; with noise the geometric refinement removes its bias. An optional
//! trimming pass drops points further than `trim_sigma` RMS from the first
//! fit and refits.
//!
//! Lane pixels come in bird's-eye rows, so the fit first sums each row's
//! points of a line (a *run*: consecutive points of one side with one `x`)
//! into its weight, mean and spread, and every least-squares problem is
//! then a closed-form solve of 3 or 4 unknowns from sums over the runs
//! (normal equations, scaled Cholesky): a few hundred runs per frame
//! instead of thousands of pixels. The run cost equals the per-point cost
//! to second order in a row's spread (see `arc/rows.rs`); points that do
//! not share rows are runs of one, for which it is the per-point fit.
//! [`ArcFitMethod::Pointwise`] is the per-point reference (every point a
//! row of a Givens-rotation QR, never the normal equations), as accurate
//! and many times slower on pixel data. Neither allocates per call (the run
//! buffer is reused per thread once grown).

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
    /// How the least-squares problems are built: from row runs (default,
    /// fast) or point by point (the reference); see [`ArcFitMethod`].
    #[serde(default)]
    pub method: ArcFitMethod,
}

/// How [`fit_concentric_weighted`] builds its least-squares problems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum ArcFitMethod {
    /// Consecutive points of one side with the same `x` (a bird's-eye row of
    /// a line) are summed into a run first, and every problem is a
    /// closed-form solve from sums over the runs (see the [module docs](self)):
    /// the per-point cost to second order in a row's spread, and exactly the
    /// per-point fit for points that do not share rows.
    #[default]
    Rows,
    /// Every point is its own row of a Givens-rotation QR: the exact
    /// per-point cost, many times slower on pixel data (the reference the
    /// row-run fit is tested against).
    Pointwise,
}

impl Default for ArcFitOptions {
    fn default() -> Self {
        Self {
            max_iterations: 20,
            tolerance: 1e-10,
            trim_sigma: 3.0,
            trim_floor: 1e-6,
            method: ArcFitMethod::Rows,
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

mod pointwise;
mod rows;
mod solve;
#[cfg(test)]
mod tests;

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

/// The checks and side selection both fits share: the sides used (a side
/// with fewer than 2 usable points is dropped when the other has more) and
/// the fixed width of a one-sided fit (`None` with both sides).
#[allow(clippy::type_complexity)]
fn prepare<'a, P: ArcPoint>(
    left: &'a [P],
    right: &'a [P],
    width: f64,
    opts: &ArcFitOptions,
) -> Result<(&'a [P], &'a [P], Option<f64>), LaneError> {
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
    if both {
        return Ok((left, right, None));
    }
    if !(width.is_finite() && width > 0.0) {
        return Err(LaneError::InvalidConfig(format!(
            "fit_concentric: one side needs a finite positive width, got {width}"
        )));
    }
    Ok((left, right, Some(width)))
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
/// Never panics; allocates nothing once this thread's run buffer has
/// grown (see the [module docs](self)).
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
///
/// With [`ArcFitMethod::Rows`] (the default) consecutive points of one side
/// with the same `x` (a bird's-eye row of a line) are summarised first (see
/// the [module docs](self)): pass the pixels row by row, as the tracker
/// collects them. [`ArcFitMethod::Pointwise`] is the per-point reference.
pub fn fit_concentric_weighted<P: ArcPoint>(
    left: &[P],
    right: &[P],
    width: f64,
    opts: &ArcFitOptions,
) -> Result<ConcentricFit, LaneError> {
    let (left, right, fixed_width) = prepare(left, right, width, opts)?;
    match opts.method {
        ArcFitMethod::Rows => {
            let mut data = rows::Runs::new(left, right);
            let extent = data.extent;
            let fit = solve::run_fit(&mut data, fixed_width, opts, extent);
            data.release();
            fit
        }
        ArcFitMethod::Pointwise => {
            // Data extent (for step scaling): the largest distance from the origin.
            let extent = left
                .iter()
                .chain(right)
                .filter(|p| usable(*p))
                .map(|p| p.xy()[0].hypot(p.xy()[1]))
                .fold(1.0f64, f64::max);
            let mut data = pointwise::Points::new(left, right);
            solve::run_fit(&mut data, fixed_width, opts, extent)
        }
    }
}
