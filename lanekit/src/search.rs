//! Lane-line search on a binary bird's-eye image, polynomial fits, the
//! speed-adaptive region of interest and the frame-to-frame tracker.
//!
//! Image conventions: the bird's-eye image has column `u` to the right and row
//! `v` down, pixel centres at integer coordinates; row 0 is the far edge
//! (furthest ahead), the last row the near edge. A lane line is fitted as the
//! column as a function of the row, `u = p(v)` ([`Poly`] in pixels); the
//! affine [`MetricMap`] turns it exactly into the vehicle-frame polynomial
//! `y = q(x)` (metres: lateral offset, positive left, as a function of the
//! distance ahead).
//!
//! Stages (each a free function, no allocation in the `_into` variants):
//! 1. [`histogram_into`]: column sums of the lower part of the search region;
//! 2. [`lane_bases`]: left/right peaks with a lane-width prior and a minimum
//!    separation;
//! 3. [`sliding_windows_into`]: the window stack from the bases up to the
//!    region's far edge, recentred on the pixel mean;
//! 4. [`search_around_into`]: pixels within a margin of a previous fit;
//! 5. [`polyfit`] / [`fit_pixels`]: least squares by Givens-rotation QR on a
//!    centred and scaled abscissa (never the normal equations);
//! 6. [`LaneTracker`]: search-around with a sliding-window fallback,
//!    smoothing, sanity checks and inference of a lost side; with
//!    [`LaneModel::Arc`] the two lines' pixels (in metres) are also fitted as
//!    concentric circular arcs ([`crate::arc::fit_concentric_weighted`]),
//!    which give the scalars;
//! 7. [`LaneEstimate`]: the output in the vehicle frame for the controller.
//!
//! The region of interest follows the speed ([`RoiConfig`]): its far edge is
//! `clamp(d0 + v * t_preview, d_min, d_max)` metres ahead, so the window stack
//! covers more road at higher speed.

#![allow(clippy::needless_range_loop)] // small fixed-size triangular algebra reads best with indices

use image::GrayImage;

use crate::arc::{fit_concentric_weighted, ArcFitOptions, ConcentricFit, LaneArc};
use crate::tracker::{FilterConfig, LaneState};
use crate::LaneError;

/// Largest supported polynomial degree.
pub const MAX_DEGREE: usize = 3;

/// A polynomial of degree at most 3: `value = c0 + c1 t + c2 t² + c3 t³`.
///
/// In pixels the abscissa `t` is the bird's-eye row `v` and the value the
/// column `u`; in metres (vehicle frame) `t` is the distance `x` ahead of the
/// rear axle and the value the lateral position `y` (positive left).
/// Coefficients above `degree` are zero.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Poly {
    /// Coefficients `c0..c3` in increasing power (units: value unit / abscissa unit^k).
    pub coeffs: [f64; 4],
    /// Degree (0..=3); coefficients above it are zero.
    pub degree: usize,
}

impl Default for Poly {
    fn default() -> Self {
        Self {
            coeffs: [0.0; 4],
            degree: 0,
        }
    }
}

impl Poly {
    /// A polynomial from its coefficients (increasing power); the degree is
    /// `coeffs.len() - 1`. Errors when more than 4 or no coefficients are given.
    pub fn new(coeffs: &[f64]) -> Result<Self, LaneError> {
        if coeffs.is_empty() || coeffs.len() > MAX_DEGREE + 1 {
            return Err(LaneError::InvalidConfig(format!(
                "Poly::new: need 1..=4 coefficients, got {}",
                coeffs.len()
            )));
        }
        let mut c = [0.0; 4];
        c[..coeffs.len()].copy_from_slice(coeffs);
        Ok(Self {
            coeffs: c,
            degree: coeffs.len() - 1,
        })
    }

    /// Value at `t` (Horner).
    pub fn eval(&self, t: f64) -> f64 {
        let c = &self.coeffs;
        ((c[3] * t + c[2]) * t + c[1]) * t + c[0]
    }

    /// First derivative at `t`.
    pub fn d1(&self, t: f64) -> f64 {
        let c = &self.coeffs;
        (3.0 * c[3] * t + 2.0 * c[2]) * t + c[1]
    }

    /// Second derivative at `t`.
    pub fn d2(&self, t: f64) -> f64 {
        let c = &self.coeffs;
        6.0 * c[3] * t + 2.0 * c[2]
    }

    /// Signed curvature of the graph `value(t)`: `p'' / (1 + p'²)^1.5`.
    /// For a metric lane line `y(x)` this is 1/m, positive when the line bends
    /// left (counter-clockwise).
    pub fn curvature(&self, t: f64) -> f64 {
        let d1 = self.d1(t);
        self.d2(t) / (1.0 + d1 * d1).powf(1.5)
    }

    /// True when every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.coeffs.iter().all(|c| c.is_finite())
    }

    /// The polynomial plus a constant.
    pub fn shifted(&self, delta: f64) -> Poly {
        let mut p = *self;
        p.coeffs[0] += delta;
        p
    }

    /// `(1 - alpha) * self + alpha * other`, coefficient-wise (degree = max).
    pub fn lerp(&self, other: &Poly, alpha: f64) -> Poly {
        let mut c = [0.0; 4];
        for (k, ck) in c.iter_mut().enumerate() {
            *ck = (1.0 - alpha) * self.coeffs[k] + alpha * other.coeffs[k];
        }
        Poly {
            coeffs: c,
            degree: self.degree.max(other.degree),
        }
    }

    /// The affine substitution `out_offset + out_scale * self(in_scale * s + in_offset)`
    /// as a polynomial in `s` (exact, same degree).
    pub fn compose_affine(
        &self,
        in_scale: f64,
        in_offset: f64,
        out_scale: f64,
        out_offset: f64,
    ) -> Poly {
        // (a s + b)^k = sum_j C(k, j) a^j b^(k-j) s^j
        const BINOM: [[f64; 4]; 4] = [
            [1.0, 0.0, 0.0, 0.0],
            [1.0, 1.0, 0.0, 0.0],
            [1.0, 2.0, 1.0, 0.0],
            [1.0, 3.0, 3.0, 1.0],
        ];
        let mut out = [0.0; 4];
        for k in 0..=MAX_DEGREE {
            let ck = self.coeffs[k];
            if ck == 0.0 {
                continue;
            }
            for j in 0..=k {
                out[j] +=
                    ck * BINOM[k][j] * in_scale.powi(j as i32) * in_offset.powi((k - j) as i32);
            }
        }
        for o in out.iter_mut() {
            *o *= out_scale;
        }
        out[0] += out_offset;
        Poly {
            coeffs: out,
            degree: self.degree,
        }
    }
}

/// Streaming least-squares polynomial fit by Givens-rotation QR.
///
/// The abscissa is centred and scaled to `[-1, 1]` with the range given at
/// construction (`t = (y - centre) / half_range`), each sample row
/// `[1, t, t², t³ | x]` is rotated into an upper-triangular factor, and
/// [`PolyFitter::solve`] back-substitutes and re-expands the coefficients in the
/// original abscissa. This is a QR factorisation of the Vandermonde matrix, so
/// the conditioning is that of the (scaled) matrix, not its square as with the
/// normal equations. Fixed-size state: no allocation.
#[derive(Debug, Clone)]
pub struct PolyFitter {
    degree: usize,
    centre: f64,
    half_range: f64,
    r: [[f64; MAX_DEGREE + 2]; MAX_DEGREE + 1],
    count: usize,
    rss: f64,
}

impl PolyFitter {
    /// A fitter for samples whose abscissa lies in `[y_min, y_max]` (used for
    /// scaling only; samples outside still count). Errors on a degree above 3
    /// or a non-finite range.
    pub fn new(degree: usize, y_min: f64, y_max: f64) -> Result<Self, LaneError> {
        if degree > MAX_DEGREE {
            return Err(LaneError::InvalidConfig(format!(
                "polyfit degree must be 0..=3, got {degree}"
            )));
        }
        if !(y_min.is_finite() && y_max.is_finite()) {
            return Err(LaneError::Numerical(
                "polyfit: non-finite abscissa range".into(),
            ));
        }
        let centre = 0.5 * (y_min + y_max);
        let half = 0.5 * (y_max - y_min).abs();
        Ok(Self {
            degree,
            centre,
            half_range: if half > 0.0 { half } else { 1.0 },
            r: [[0.0; MAX_DEGREE + 2]; MAX_DEGREE + 1],
            count: 0,
            rss: 0.0,
        })
    }

    /// Adds one sample `(y, x)` (abscissa, value). Non-finite samples are ignored.
    pub fn push(&mut self, y: f64, x: f64) {
        if !(y.is_finite() && x.is_finite()) {
            return;
        }
        self.push_run(y, x, 1, 0.0);
    }

    /// Adds `n` samples sharing the abscissa `y` through their mean `mean`
    /// and the sum of squares `ss = Σ (x_i − mean)²`: the least-squares
    /// problem of the `n` samples is the one row `√n (p(y) − mean)` plus the
    /// constant `ss`, so this is [`Self::push`] of each sample in exact
    /// arithmetic (one rotation instead of `n`).
    fn push_run(&mut self, y: f64, mean: f64, n_samples: usize, ss: f64) {
        let n = self.degree + 1;
        let t = (y - self.centre) / self.half_range;
        let sw = (n_samples as f64).sqrt();
        let mut row = [0.0; MAX_DEGREE + 2];
        let mut p = sw;
        for v in row.iter_mut().take(n) {
            *v = p;
            p *= t;
        }
        row[n] = sw * mean;
        givens_row(&mut self.r, &mut row, n);
        self.rss += row[n] * row[n] + ss;
        self.count += n_samples;
    }

    /// Number of samples pushed.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Residual sum of squares of the least-squares fit (value units²).
    pub fn residual_sum_of_squares(&self) -> f64 {
        self.rss
    }

    /// Solves the triangular system. Errors (`Numerical`) with fewer samples
    /// than coefficients or a rank-deficient design (too few distinct abscissae).
    pub fn solve(&self) -> Result<Poly, LaneError> {
        let n = self.degree + 1;
        if self.count < n {
            return Err(LaneError::Numerical(format!(
                "polyfit: {} samples for {} coefficients",
                self.count, n
            )));
        }
        let diag_max = (0..n).map(|k| self.r[k][k].abs()).fold(0.0, f64::max);
        let mut a = [0.0; MAX_DEGREE + 1];
        for k in (0..n).rev() {
            let d = self.r[k][k];
            if !d.is_finite() || d.abs() <= 1e-10 * diag_max {
                return Err(LaneError::Numerical(
                    "polyfit: rank-deficient design (too few distinct abscissae)".into(),
                ));
            }
            let mut s = self.r[k][n];
            for j in k + 1..n {
                s -= self.r[k][j] * a[j];
            }
            a[k] = s / d;
        }
        let scaled = Poly {
            coeffs: a,
            degree: self.degree,
        };
        // a(t) with t = (y - c) / h  ->  polynomial in y.
        let p = scaled.compose_affine(
            1.0 / self.half_range,
            -self.centre / self.half_range,
            1.0,
            0.0,
        );
        if !p.is_finite() {
            return Err(LaneError::Numerical(
                "polyfit: non-finite coefficients".into(),
            ));
        }
        Ok(p)
    }
}

/// Least-squares fit of `x = p(y)` of the given degree (0..=3) through the
/// samples, by QR on the centred and scaled abscissa (see [`PolyFitter`]).
///
/// Errors: `BadImage`-free; `InvalidConfig` for a degree above 3 or slices of
/// different lengths, `Numerical` for too few samples or distinct abscissae or
/// non-finite data.
///
/// ```
/// use lanekit::search::polyfit;
/// let ys = [0.0, 1.0, 2.0, 3.0, 4.0];
/// let xs: Vec<f64> = ys.iter().map(|y| 1.0 + 2.0 * y - 0.5 * y * y).collect();
/// let p = polyfit(&ys, &xs, 2).unwrap();
/// assert!((p.coeffs[0] - 1.0).abs() < 1e-12 && (p.coeffs[2] + 0.5).abs() < 1e-12);
/// ```
pub fn polyfit(ys: &[f64], xs: &[f64], degree: usize) -> Result<Poly, LaneError> {
    if ys.len() != xs.len() {
        return Err(LaneError::InvalidConfig(format!(
            "polyfit: {} abscissae but {} values",
            ys.len(),
            xs.len()
        )));
    }
    if ys.iter().chain(xs.iter()).any(|v| !v.is_finite()) {
        return Err(LaneError::Numerical("polyfit: non-finite sample".into()));
    }
    let (lo, hi) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &y| {
            (l.min(y), h.max(y))
        });
    if ys.is_empty() {
        return Err(LaneError::Numerical("polyfit: no samples".into()));
    }
    let mut f = PolyFitter::new(degree, lo, hi)?;
    for (&y, &x) in ys.iter().zip(xs) {
        f.push(y, x);
    }
    f.solve()
}

/// Fits `u = p(v)` (column as a function of row) through binary-image pixels
/// given as `[u, v]`. Same errors as [`polyfit`]; no allocation.
pub fn fit_pixels(pixels: &[[u32; 2]], degree: usize) -> Result<Poly, LaneError> {
    let (lo, hi) = pixel_row_span(pixels)
        .ok_or_else(|| LaneError::Numerical("fit_pixels: no pixels".into()))?;
    let mut f = PolyFitter::new(degree, lo as f64, hi as f64)?;
    for_each_row_run(pixels, |v, mean, n, ss| {
        f.push_run(f64::from(v), mean, n, ss)
    });
    f.solve()
}

/// Rotates `row` (first `n` entries, right-hand side in entry `n`) into the
/// upper-triangular factor `r` (Givens rotations; `r` and `row` sized for up
/// to `N` unknowns).
#[inline]
fn givens_row<const M: usize, const N: usize>(r: &mut [[f64; M]; N], row: &mut [f64; M], n: usize) {
    for k in 0..n {
        let b = row[k];
        if b == 0.0 {
            continue;
        }
        let a = r[k][k];
        // Entries are pixel coordinates and scaled abscissae: no overflow, so
        // the plain root (several times faster than `hypot`).
        let h = (a * a + b * b).sqrt();
        let (c, s) = (a / h, b / h);
        for j in k..=n {
            let rk = r[k][j];
            let rj = row[j];
            r[k][j] = c * rk + s * rj;
            row[j] = -s * rk + c * rj;
        }
    }
}

/// Calls `f(v, mean u, count, Σ (u − mean)²)` for every run of consecutive
/// pixels `[u, v]` on one row (the order the searches collect them in; a
/// row met twice gives two runs). The sums are exact integers.
fn for_each_row_run(pixels: &[[u32; 2]], mut f: impl FnMut(u32, f64, usize, f64)) {
    let mut i = 0;
    while i < pixels.len() {
        let v = pixels[i][1];
        let (mut s1, mut s2, mut n) = (0u64, 0u128, 0u64);
        while i < pixels.len() && pixels[i][1] == v {
            let u = u64::from(pixels[i][0]);
            s1 += u;
            s2 += u128::from(u * u);
            n += 1;
            i += 1;
        }
        // Σ (u − mean)² = (n Σu² − (Σu)²) / n, exact in integers up to the division.
        let ss = (u128::from(n) * s2 - u128::from(s1) * u128::from(s1)) as f64 / n as f64;
        f(v, s1 as f64 / n as f64, n as usize, ss);
    }
}

/// Joint least-squares fit of two parallel lines `u = a_left + p(v)` and
/// `u = a_right + p(v)` sharing every coefficient but the constant (the
/// "same shape, constant offset" lane model), through two pixel sets `[u, v]`.
/// Givens-rotation QR on the centred and scaled row coordinate, like
/// [`PolyFitter`]. Returns the left and right polynomials and the RMS residual
/// (px). Errors (`Numerical`) on too few pixels or distinct rows; degree 1..=3.
pub fn fit_parallel_pixels(
    left: &[[u32; 2]],
    right: &[[u32; 2]],
    degree: usize,
) -> Result<(Poly, Poly, f64), LaneError> {
    if !(1..=MAX_DEGREE).contains(&degree) {
        return Err(LaneError::InvalidConfig(format!(
            "fit_parallel_pixels: degree must be 1..=3, got {degree}"
        )));
    }
    let span = |p: &[[u32; 2]]| pixel_row_span(p);
    let (Some((l0, l1)), Some((r0, r1))) = (span(left), span(right)) else {
        return Err(LaneError::Numerical(
            "fit_parallel_pixels: a side has no pixels".into(),
        ));
    };
    let (lo, hi) = (l0.min(r0) as f64, l1.max(r1) as f64);
    let centre = 0.5 * (lo + hi);
    let half = if hi > lo { 0.5 * (hi - lo) } else { 1.0 };
    // Unknowns: [a_left, a_right, c1..c_degree]; rhs in column n.
    let n = degree + 2;
    let mut r = [[0.0f64; MAX_DEGREE + 3]; MAX_DEGREE + 2];
    let mut rss = 0.0;
    let mut count = 0usize;
    for (side, pixels) in [(0usize, left), (1usize, right)] {
        // One row per run of pixels on one image row (see `PolyFitter::push_run`).
        for_each_row_run(pixels, |v, mean, k, ss| {
            let t = (f64::from(v) - centre) / half;
            let sw = (k as f64).sqrt();
            let mut row = [0.0f64; MAX_DEGREE + 3];
            row[side] = sw;
            let mut p = sw * t;
            for v in row.iter_mut().take(n).skip(2) {
                *v = p;
                p *= t;
            }
            row[n] = sw * mean;
            givens_row(&mut r, &mut row, n);
            rss += row[n] * row[n] + ss;
            count += k;
        });
    }
    if count < n + 1 {
        return Err(LaneError::Numerical(
            "fit_parallel_pixels: too few pixels".into(),
        ));
    }
    let diag_max = (0..n).map(|k| r[k][k].abs()).fold(0.0, f64::max);
    let mut a = [0.0; MAX_DEGREE + 2];
    for k in (0..n).rev() {
        let d = r[k][k];
        if !d.is_finite() || d.abs() <= 1e-10 * diag_max {
            return Err(LaneError::Numerical(
                "fit_parallel_pixels: rank-deficient design".into(),
            ));
        }
        let mut acc = r[k][n];
        for j in k + 1..n {
            acc -= r[k][j] * a[j];
        }
        a[k] = acc / d;
    }
    let mut shape = [0.0; 4];
    shape[1..=degree].copy_from_slice(&a[2..n]);
    let make = |c0: f64| {
        let mut c = shape;
        c[0] = c0;
        Poly { coeffs: c, degree }.compose_affine(1.0 / half, -centre / half, 1.0, 0.0)
    };
    let (pl, pr) = (make(a[0]), make(a[1]));
    if !(pl.is_finite() && pr.is_finite()) {
        return Err(LaneError::Numerical(
            "fit_parallel_pixels: non-finite coefficients".into(),
        ));
    }
    Ok((pl, pr, (rss / count as f64).sqrt()))
}

/// Smallest and largest row among the pixels (`None` when empty).
pub fn pixel_row_span(pixels: &[[u32; 2]]) -> Option<(u32, u32)> {
    let mut it = pixels.iter();
    let first = it.next()?;
    Some(it.fold((first[1], first[1]), |(l, h), p| (l.min(p[1]), h.max(p[1]))))
}

/// Exact affine map from bird's-eye pixels to the vehicle frame:
/// `x = x0 + dx_per_row * v` (metres ahead) and `y = y0 + dy_per_col * u`
/// (metres left). For a bird's-eye image with row 0 far away `dx_per_row < 0`,
/// and with column 0 on the left `dy_per_col < 0`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricMap {
    /// Distance ahead of row 0 (m).
    pub x0: f64,
    /// Change of the distance ahead per row (m/px, negative when row 0 is far).
    pub dx_per_row: f64,
    /// Lateral position of column 0 (m, positive left).
    pub y0: f64,
    /// Change of the lateral position per column (m/px, negative when column 0 is left).
    pub dy_per_col: f64,
}

impl MetricMap {
    /// The map from a pixel-to-ground function (e.g. `BirdsEyeGrid::pixel_to_ground`),
    /// sampled at three pixels; the function must be affine and axis-aligned
    /// (rows map to `x`, columns to `y`), which is checked.
    pub fn from_fn(f: impl Fn(f64, f64) -> [f64; 2]) -> Result<Self, LaneError> {
        let p00 = f(0.0, 0.0);
        let p10 = f(1.0, 0.0);
        let p01 = f(0.0, 1.0);
        let m = MetricMap {
            x0: p00[0],
            dx_per_row: p01[0] - p00[0],
            y0: p00[1],
            dy_per_col: p10[1] - p00[1],
        };
        let cross = (p10[0] - p00[0]).abs() + (p01[1] - p00[1]).abs();
        let scale = m.dx_per_row.abs() + m.dy_per_col.abs();
        if cross.is_nan() || cross > 1e-9 * scale {
            return Err(LaneError::Geometry(
                "MetricMap::from_fn: the pixel-to-ground map is not axis-aligned (rows -> x, columns -> y)".into(),
            ));
        }
        m.validate()?;
        Ok(m)
    }

    /// Metres-per-pixel map for a homography bird's-eye image without a metric
    /// grid: the bottom row (`height - 1`) is `x_near` metres ahead, each row up
    /// adds `m_per_row`, the column `center_col` is the car's centre line
    /// (`y = 0`) and each column to the right subtracts `m_per_col`.
    /// Udacity's convention: 30 m / 720 rows and 3.7 m / 700 columns.
    pub fn from_meters_per_pixel(
        height: u32,
        x_near: f64,
        m_per_row: f64,
        center_col: f64,
        m_per_col: f64,
    ) -> Result<Self, LaneError> {
        let m = MetricMap {
            x0: x_near + m_per_row * (height.saturating_sub(1)) as f64,
            dx_per_row: -m_per_row,
            y0: m_per_col * center_col,
            dy_per_col: -m_per_col,
        };
        m.validate()?;
        Ok(m)
    }

    /// Checks finiteness and non-zero scales.
    pub fn validate(&self) -> Result<(), LaneError> {
        let ok = [self.x0, self.dx_per_row, self.y0, self.dy_per_col]
            .iter()
            .all(|v| v.is_finite())
            && self.dx_per_row != 0.0
            && self.dy_per_col != 0.0;
        if ok {
            Ok(())
        } else {
            Err(LaneError::InvalidConfig(format!(
                "MetricMap: non-finite or zero scale {self:?}"
            )))
        }
    }

    /// Distance ahead (m) of row `v`.
    pub fn row_to_x(&self, v: f64) -> f64 {
        self.x0 + self.dx_per_row * v
    }

    /// Row of the distance ahead `x` (m).
    pub fn x_to_row(&self, x: f64) -> f64 {
        (x - self.x0) / self.dx_per_row
    }

    /// Lateral position (m, left +) of column `u`.
    pub fn col_to_y(&self, u: f64) -> f64 {
        self.y0 + self.dy_per_col * u
    }

    /// Column of the lateral position `y` (m).
    pub fn y_to_col(&self, y: f64) -> f64 {
        (y - self.y0) / self.dy_per_col
    }

    /// Pixel polynomial `u(v)` to the metric polynomial `y(x)` (exact).
    pub fn poly_to_metric(&self, p: &Poly) -> Poly {
        // v = (x - x0) / dx ; y = y0 + dy * u(v)
        p.compose_affine(
            1.0 / self.dx_per_row,
            -self.x0 / self.dx_per_row,
            self.dy_per_col,
            self.y0,
        )
    }

    /// Metric polynomial `y(x)` to the pixel polynomial `u(v)` (exact).
    pub fn poly_to_pixels(&self, q: &Poly) -> Poly {
        // x = x0 + dx v ; u = (y - y0) / dy
        q.compose_affine(
            self.dx_per_row,
            self.x0,
            1.0 / self.dy_per_col,
            -self.y0 / self.dy_per_col,
        )
    }
}

/// Speed-adaptive region of interest.
///
/// The far edge of the search region is
/// `d_far(v) = clamp(d0 + v * t_preview, d_min, d_max)` metres ahead of the
/// rear axle (`v` the longitudinal speed in m/s, reversing counts as its
/// magnitude), further limited to the bird's-eye image. The window stack spans
/// from the image's near edge to `d_far`, so at higher speed the same number
/// of windows covers more road. Defaults (full-size car): `d0 = 10 m`,
/// `t_preview = 1.0 s`, `d_min = 8 m`, `d_max = 30 m`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoiConfig {
    /// Far edge at standstill (m).
    pub d0: f64,
    /// Preview time (s): the far edge grows by `v * t_preview`.
    pub t_preview: f64,
    /// Lower clamp of the far edge (m).
    pub d_min: f64,
    /// Upper clamp of the far edge (m).
    pub d_max: f64,
}

impl Default for RoiConfig {
    fn default() -> Self {
        Self {
            d0: 10.0,
            t_preview: 1.0,
            d_min: 8.0,
            d_max: 30.0,
        }
    }
}

impl RoiConfig {
    /// Finite values, `t_preview >= 0`, `0 < d_min <= d_max`.
    pub fn validate(&self) -> Result<(), LaneError> {
        let finite = [self.d0, self.t_preview, self.d_min, self.d_max]
            .iter()
            .all(|v| v.is_finite());
        if !finite || self.t_preview < 0.0 || self.d_min <= 0.0 || self.d_min > self.d_max {
            return Err(LaneError::InvalidConfig(format!(
                "RoiConfig: need finite values, t_preview >= 0 and 0 < d_min <= d_max, got {self:?}"
            )));
        }
        Ok(())
    }

    /// Far edge (m ahead) at the longitudinal speed `speed_mps`. Errors
    /// (`InvalidConfig`) on a non-finite speed.
    pub fn far_edge(&self, speed_mps: f64) -> Result<f64, LaneError> {
        if !speed_mps.is_finite() {
            return Err(LaneError::InvalidConfig(format!(
                "speed must be finite, got {speed_mps}"
            )));
        }
        Ok((self.d0 + speed_mps.abs() * self.t_preview).clamp(self.d_min, self.d_max))
    }

    /// First (top) row of the search region in a bird's-eye image of `height`
    /// rows mapped by `map`, clamped to the image (`0..height-1`).
    pub fn top_row(&self, speed_mps: f64, map: &MetricMap, height: u32) -> Result<u32, LaneError> {
        let d = self.far_edge(speed_mps)?;
        let last = height.saturating_sub(1) as f64;
        let v = map.x_to_row(d).ceil();
        Ok(if v.is_finite() {
            v.clamp(0.0, last) as u32
        } else {
            0
        })
    }
}

/// Sliding-window search parameters (pixels of the bird's-eye image).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WindowConfig {
    /// Number of windows stacked over the search region (>= 1).
    pub n_windows: usize,
    /// Half width of a window (px).
    pub margin_px: u32,
    /// Minimum number of pixels in a window to recentre it on their mean column.
    pub min_pixels: usize,
    /// Expected distance between the two lane bases (px); 0 disables the prior.
    pub lane_width_px_prior: f64,
    /// Minimum distance between the two bases (px).
    pub min_separation_px: u32,
    /// Fraction (0, 1] of the search region, from its near edge, summed by the histogram.
    pub histogram_fraction: f64,
    /// Minimum histogram count for a base to exist.
    pub min_base_count: u32,
}

impl Default for WindowConfig {
    fn default() -> Self {
        Self {
            n_windows: 9,
            margin_px: 50,
            min_pixels: 30,
            lane_width_px_prior: 0.0,
            min_separation_px: 50,
            histogram_fraction: 0.5,
            min_base_count: 5,
        }
    }
}

impl WindowConfig {
    /// `n_windows >= 1`, `margin_px >= 1`, `histogram_fraction` in (0, 1],
    /// finite non-negative width prior.
    pub fn validate(&self) -> Result<(), LaneError> {
        if self.n_windows == 0
            || self.margin_px == 0
            || !(self.histogram_fraction > 0.0 && self.histogram_fraction <= 1.0)
            || !(self.lane_width_px_prior >= 0.0 && self.lane_width_px_prior.is_finite())
        {
            return Err(LaneError::InvalidConfig(format!(
                "WindowConfig: need n_windows >= 1, margin_px >= 1, histogram_fraction in (0,1], finite prior >= 0, got {self:?}"
            )));
        }
        Ok(())
    }
}

fn check_image(binary: &GrayImage) -> Result<(u32, u32), LaneError> {
    let (w, h) = binary.dimensions();
    if w == 0 || h == 0 {
        return Err(LaneError::BadImage("empty binary image".into()));
    }
    Ok((w, h))
}

/// Column sums of the non-zero pixels of rows `row_from..height`.
/// An empty image gives an empty histogram; `row_from >= height` all zeros.
pub fn histogram(binary: &GrayImage, row_from: u32) -> Vec<u32> {
    let mut out = Vec::new();
    histogram_into(binary, row_from, &mut out);
    out
}

/// [`histogram`] into a reused buffer (resized to the image width; no
/// allocation once its capacity suffices).
pub fn histogram_into(binary: &GrayImage, row_from: u32, out: &mut Vec<u32>) {
    let (w, h) = binary.dimensions();
    out.clear();
    out.resize(w as usize, 0);
    if w == 0 {
        return;
    }
    let raw = binary.as_raw();
    for row in raw
        .chunks_exact(w as usize)
        .skip(row_from as usize)
        .take(h.saturating_sub(row_from) as usize)
    {
        for (o, &p) in out.iter_mut().zip(row) {
            *o += u32::from(p != 0);
        }
    }
}

/// Most histogram peaks [`lane_bases`] pairs up (the highest are kept).
const MAX_BASE_PEAKS: usize = 32;

/// Left and right lane bases (columns) from a histogram.
///
/// The candidates are the histogram's peaks: columns of at least
/// `min_base_count` that are the highest within half of
/// `min_separation_px` on either side. The bases are the pair of peaks at
/// least `min_separation_px` apart maximising
/// `sqrt(count_l * count_r) * prior(distance) * centred(midpoint)`, where
/// `prior` is a Gaussian around `lane_width_px_prior` with a standard
/// deviation of 35 % of it, and `centred` a Gaussian of the pair's midpoint
/// around the image's centre column (the car) with a standard deviation of
/// half the prior (both 1 when the prior is 0). So a strong line inside
/// the lane (a painted centre line under the car) or beside it does not
/// displace the pair the car is between. The smaller column is the left
/// base. Without a pair, the highest column is the one base, its side
/// decided by the image's centre column.
pub fn lane_bases(hist: &[u32], cfg: &WindowConfig) -> (Option<u32>, Option<u32>) {
    let Some((p1, &c1)) = hist
        .iter()
        .enumerate()
        .max_by_key(|&(i, c)| (*c, std::cmp::Reverse(i)))
    else {
        return (None, None);
    };
    let min_count = cfg.min_base_count.max(1);
    if c1 < min_count {
        return (None, None);
    }
    let (peaks, n) = base_peaks(hist, cfg);
    let w_prior = cfg.lane_width_px_prior;
    let sigma = 0.35 * w_prior;
    let centre = 0.5 * (hist.len() as f64 - 1.0);
    let min_sep = (cfg.min_separation_px as usize).max(1);
    let gauss = |z: f64| (-0.5 * z * z).exp();
    let mut best: Option<(usize, usize, f64)> = None;
    for (i, &(a, ca)) in peaks[..n].iter().enumerate() {
        for &(b, cb) in &peaks[i + 1..n] {
            let d = a.abs_diff(b);
            if d < min_sep {
                continue;
            }
            let mut score = (f64::from(ca) * f64::from(cb)).sqrt();
            if w_prior > 0.0 {
                let mid = 0.5 * (a + b) as f64;
                score *=
                    gauss((d as f64 - w_prior) / sigma) * gauss((mid - centre) / (0.5 * w_prior));
            }
            if best.is_none_or(|(_, _, s)| score > s) {
                best = Some((a.min(b), a.max(b), score));
            }
        }
    }
    match best {
        Some((l, r, s)) if s > 0.0 => (Some(l as u32), Some(r as u32)),
        _ => {
            if (p1 as f64) < centre {
                (Some(p1 as u32), None)
            } else {
                (None, Some(p1 as u32))
            }
        }
    }
}

/// The peaks of [`lane_bases`] (column, count), at most
/// [`MAX_BASE_PEAKS`] (the highest), in a fixed array (no allocation), and
/// their number. Of equal counts within the neighbourhood the first column
/// is the peak.
fn base_peaks(hist: &[u32], cfg: &WindowConfig) -> ([(usize, u32); MAX_BASE_PEAKS], usize) {
    let min_count = cfg.min_base_count.max(1);
    let r = (cfg.min_separation_px as usize / 2).max(1);
    let mut peaks = [(0usize, 0u32); MAX_BASE_PEAKS];
    let mut n = 0;
    for (u, &c) in hist.iter().enumerate() {
        if c < min_count {
            continue;
        }
        let before = &hist[u.saturating_sub(r)..u];
        let after = &hist[u + 1..(u + 1 + r).min(hist.len())];
        if before.iter().any(|&x| x >= c) || after.iter().any(|&x| x > c) {
            continue;
        }
        if n < MAX_BASE_PEAKS {
            peaks[n] = (u, c);
            n += 1;
        } else if let Some(low) = (0..n).min_by_key(|&k| peaks[k].1) {
            if peaks[low].1 < c {
                peaks[low] = (u, c);
            }
        }
    }
    (peaks, n)
}

/// Which lane line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Side {
    /// The line left of the car (larger `y`, smaller column).
    Left,
    /// The line right of the car.
    Right,
}

/// One search window (pixel bounds, half-open: `u_lo..u_hi`, `v_lo..v_hi`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Window {
    /// Which line it searched.
    pub side: Side,
    /// First column.
    pub u_lo: u32,
    /// One past the last column.
    pub u_hi: u32,
    /// First row.
    pub v_lo: u32,
    /// One past the last row.
    pub v_hi: u32,
    /// Non-zero pixels found inside.
    pub pixels: usize,
    /// Whether the next window was recentred on these pixels.
    pub recentred: bool,
}

/// Output of [`sliding_windows_into`]; reuse it across frames (no allocation
/// once the buffers have grown).
#[derive(Debug, Clone, Default)]
pub struct SlidingResult {
    /// Pixels `[u, v]` attributed to the left line.
    pub left_pixels: Vec<[u32; 2]>,
    /// Pixels `[u, v]` attributed to the right line.
    pub right_pixels: Vec<[u32; 2]>,
    /// Every window, for drawing.
    pub windows: Vec<Window>,
    /// Left base column, if found.
    pub left_base: Option<u32>,
    /// Right base column, if found.
    pub right_base: Option<u32>,
    /// The histogram used for the bases.
    pub histogram: Vec<u32>,
}

impl SlidingResult {
    /// Clears every buffer (keeps capacity).
    pub fn clear(&mut self) {
        self.left_pixels.clear();
        self.right_pixels.clear();
        self.windows.clear();
        self.left_base = None;
        self.right_base = None;
        self.histogram.clear();
    }
}

/// Sliding-window search (allocating convenience wrapper of [`sliding_windows_into`]).
pub fn sliding_windows(
    binary: &GrayImage,
    cfg: &WindowConfig,
    row_top: u32,
) -> Result<SlidingResult, LaneError> {
    let mut out = SlidingResult::default();
    sliding_windows_into(binary, cfg, row_top, &mut out)?;
    Ok(out)
}

/// Sliding-window search over rows `row_top..height` of a binary image.
///
/// The histogram of the lowest `histogram_fraction` of that region gives the
/// bases ([`lane_bases`]; a side missing there is looked for in the histogram
/// of the whole region, which also re-decides the side of a lone base when it
/// shows a pair containing it);
/// `n_windows` windows of half width `margin_px` are
/// stacked from the bottom up; every non-zero pixel inside is collected, and
/// when a window holds at least `min_pixels` the next one is centred on their
/// mean column, otherwise it continues with the last shift between two
/// consecutive recentred windows (following a curve across a gap in a dashed
/// line). Errors only on an empty image or an invalid
/// configuration.
pub fn sliding_windows_into(
    binary: &GrayImage,
    cfg: &WindowConfig,
    row_top: u32,
    out: &mut SlidingResult,
) -> Result<(), LaneError> {
    sliding_windows_predict_into(binary, cfg, row_top, false, out)
}

/// [`sliding_windows_into`] with optional slope prediction: with `predict`,
/// a window that follows another recentred window is placed at the LINEAR
/// EXTRAPOLATION of the last two window means (`2 m_k − m_{k−1}`, the step
/// clamped to `2 margin_px`) instead of the last mean, so the stack keeps up
/// with a line that crosses the image at a steep angle (a tight curve in
/// the bird's-eye view: the inner line of an R = 2 m bend at 1:10 moves
/// ~1.3 px sideways per row, more than a window's half width per window).
/// Without `predict` this is exactly [`sliding_windows_into`].
pub fn sliding_windows_predict_into(
    binary: &GrayImage,
    cfg: &WindowConfig,
    row_top: u32,
    predict: bool,
    out: &mut SlidingResult,
) -> Result<(), LaneError> {
    cfg.validate()?;
    let (w, h) = check_image(binary)?;
    out.clear();
    let row_top = row_top.min(h - 1);
    let region = h - row_top;
    let hist_rows = ((region as f64 * cfg.histogram_fraction).round() as u32).clamp(1, region);
    histogram_into(binary, h - hist_rows, &mut out.histogram);
    let (mut lb, mut rb) = lane_bases(&out.histogram, cfg);
    if (lb.is_none() || rb.is_none()) && hist_rows < region {
        // A base is missing near the car (a shadow, a gap in a dashed line):
        // retry over the whole search region for the missing side(s).
        histogram_into(binary, row_top, &mut out.histogram);
        let (l2, r2) = lane_bases(&out.histogram, cfg);
        let near = |a: Option<u32>, b: u32| a.is_some_and(|a| a.abs_diff(b) <= cfg.margin_px);
        match (lb, rb) {
            (None, None) => (lb, rb) = (l2, r2),
            // The whole region shows a pair one of whose bases is the one
            // found near the car: the pair also tells that base's side (a
            // lone line is otherwise assigned by the image's centre column).
            (Some(b), None) | (None, Some(b))
                if l2.is_some() && r2.is_some() && (near(l2, b) || near(r2, b)) =>
            {
                if near(l2, b) {
                    (lb, rb) = (Some(b), r2);
                } else {
                    (lb, rb) = (l2, Some(b));
                }
            }
            (Some(l), None) => rb = r2.filter(|&r| r >= l + cfg.min_separation_px.max(1)),
            (None, Some(r)) => lb = l2.filter(|&l| l + cfg.min_separation_px.max(1) <= r),
            _ => {}
        }
    }
    out.left_base = lb;
    out.right_base = rb;
    let n = cfg.n_windows as u32;
    let win_h = region.div_ceil(n).max(1);
    let raw = binary.as_raw();
    for (side, base) in [(Side::Left, lb), (Side::Right, rb)] {
        let Some(base) = base else { continue };
        let pixels = match side {
            Side::Left => &mut out.left_pixels,
            Side::Right => &mut out.right_pixels,
        };
        let mut x_cur = base as f64;
        let mut shift = 0.0;
        let mut last_mean: Option<f64> = None;
        for i in 0..n {
            let v_hi = h.saturating_sub(i * win_h);
            if v_hi <= row_top {
                break;
            }
            let v_lo = v_hi.saturating_sub(win_h).max(row_top);
            let lo = (x_cur - cfg.margin_px as f64).round();
            let hi = (x_cur + cfg.margin_px as f64).round() + 1.0;
            if hi <= 0.0 || lo >= w as f64 {
                break;
            }
            let u_lo = lo.max(0.0) as u32;
            let u_hi = (hi.min(w as f64)) as u32;
            let mut count = 0usize;
            let mut sum = 0u64;
            for v in v_lo..v_hi {
                let row = &raw[(v * w) as usize..((v + 1) * w) as usize];
                for u in u_lo..u_hi {
                    if row[u as usize] != 0 {
                        pixels.push([u, v]);
                        count += 1;
                        sum += u64::from(u);
                    }
                }
            }
            let recentred = count >= cfg.min_pixels.max(1);
            out.windows.push(Window {
                side,
                u_lo,
                u_hi,
                v_lo,
                v_hi,
                pixels: count,
                recentred,
            });
            if recentred {
                let mean = sum as f64 / count as f64;
                // The trend is only taken between two consecutive recentred
                // windows (never from the histogram base, which may sit on noise).
                shift = match last_mean {
                    Some(m) => mean - m,
                    None => 0.0,
                };
                let had_trend = last_mean.is_some();
                last_mean = Some(mean);
                x_cur = mean;
                if predict && had_trend {
                    let lim = 2.0 * cfg.margin_px as f64;
                    x_cur += shift.clamp(-lim, lim);
                }
            } else {
                last_mean = None;
                x_cur += shift;
            }
        }
    }
    Ok(())
}

/// Collects the non-zero pixels of rows `row_top..height` within
/// `margin_px` columns of `prev(v)` (a pixel polynomial `u(v)`) into `out`
/// (cleared first). Returns the number of pixels. Errors only on an empty image.
pub fn search_around_into(
    binary: &GrayImage,
    prev: &Poly,
    margin_px: u32,
    row_top: u32,
    out: &mut Vec<[u32; 2]>,
) -> Result<usize, LaneError> {
    let (w, h) = check_image(binary)?;
    out.clear();
    if !prev.is_finite() {
        return Ok(0);
    }
    let raw = binary.as_raw();
    for v in row_top.min(h)..h {
        let c = prev.eval(v as f64);
        let lo = (c - margin_px as f64).round();
        let hi = (c + margin_px as f64).round() + 1.0;
        if !(hi > 0.0 && lo < w as f64) {
            continue;
        }
        let u_lo = lo.max(0.0) as u32;
        let u_hi = hi.min(w as f64) as u32;
        let row = &raw[(v * w) as usize..((v + 1) * w) as usize];
        for u in u_lo..u_hi {
            if row[u as usize] != 0 {
                out.push([u, v]);
            }
        }
    }
    Ok(out.len())
}

/// Allocating wrapper of [`search_around_into`].
pub fn search_around(
    binary: &GrayImage,
    prev: &Poly,
    margin_px: u32,
    row_top: u32,
) -> Result<Vec<[u32; 2]>, LaneError> {
    let mut out = Vec::new();
    search_around_into(binary, prev, margin_px, row_top, &mut out)?;
    Ok(out)
}

/// Detection status: a lost lane is a status, not an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum LaneStatus {
    /// Both lines measured and consistent.
    Ok,
    /// One line measured, the other inferred from it and the lane width.
    OneSide,
    /// No line measured this frame, but the lane is still tracked: the
    /// estimate is the motion model's prediction from earlier frames and the
    /// odometry ([`crate::tracker`]); its covariance says how far to trust it.
    Predicted,
    /// No usable line this frame (and no track: the covariance passed the
    /// lost bound, or nothing was found yet).
    #[default]
    Lost,
}

/// The lane in the vehicle frame (ISO: x forward, y left, metres, origin at
/// the rear axle centre on the ground unless the mount says otherwise).
///
/// Polynomials are `y(x)`: lateral position (m, left +) as a function of the
/// distance ahead (m). Scalars are evaluated at `x = reference_x` (0 by
/// default, i.e. at the vehicle origin). With [`LaneModel::Arc`] (the
/// default) they come from the concentric arc fit, see
/// [`LaneEstimate::center_arc`] and [`LaneModel::Arc`] for the formulas
/// (exact at the vehicle origin for straight and constant-radius roads);
/// with [`LaneModel::Polynomial`] (or when the arc fails its checks) from
/// the polynomial centre line extrapolated from the bird's-eye region (see
/// [`TrackerConfig::reference_x`]):
/// - `lateral_offset = -center(x_ref)`: positive when the car is LEFT of the centre line (e_y);
/// - `heading_error = -atan(center'(x_ref))`: car heading minus lane heading,
///   positive when the car points left of the lane;
/// - `curvature = center''/(1 + center'²)^1.5` at `x_ref`, 1/m, positive when the lane bends left.
///
/// When `x_ref` lies before the observed region, the centre line is
/// continued to it as a circular arc from the region's near edge by default
/// ([`Extrapolation::Arc`]; the curvature is then that of the near edge).
///
/// With status `Lost` the polynomials are `None`, the scalars 0 and the
/// confidence 0.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct LaneEstimate {
    /// Detection status.
    pub status: LaneStatus,
    /// Confidence in [0, 1] (pixel support, coverage and sanity).
    pub confidence: f64,
    /// Left line `y(x)` (m).
    pub left: Option<Poly>,
    /// Right line `y(x)` (m).
    pub right: Option<Poly>,
    /// Centre line `y(x)` (m): the mean of left and right.
    pub center: Option<Poly>,
    /// Lateral offset of the car from the centre line (m, positive = car left of the centre).
    pub lateral_offset: f64,
    /// Heading error (rad): car heading minus lane heading, positive = car points left of the lane.
    pub heading_error: f64,
    /// Curvature of the centre line (1/m, positive = bends left).
    pub curvature: f64,
    /// Lane width (m): mean of left minus right over the search region.
    pub lane_width: f64,
    /// Pixels supporting the left line (0 when inferred).
    pub left_pixels: usize,
    /// Pixels supporting the right line (0 when inferred).
    pub right_pixels: usize,
    /// Distance ahead at which the scalars are evaluated (m).
    pub reference_x: f64,
    /// The centre line as a circular arc ([`LaneModel::Arc`]: the concentric
    /// fit of both lines, or of the one line seen shifted by the lane
    /// width), described relative to the vehicle origin: `offset` (m, origin
    /// left of the arc +), `heading` (rad, the arc's tangent at the foot of
    /// the perpendicular from the origin), `curvature` (1/m, left +). When
    /// present the scalars above come from it and [`Self::sample_center`]
    /// samples it. `None` with [`LaneModel::Polynomial`], when the arc fit
    /// fails its checks (the polynomial scalars are reported then), or when
    /// the lane is lost. With the tracker's filter this is the osculating
    /// circle of the tracked clothoid at the rear axle.
    pub center_arc: Option<LaneArc>,
    /// The tracked lane ([`crate::tracker`]): offset, heading, curvature,
    /// curvature rate and width relative to the REAR AXLE (the vehicle
    /// origin); `None` without the filter or when lost. When present
    /// [`Self::sample_center`] samples this clothoid.
    pub state: Option<LaneState>,
    /// Covariance of [`Self::state`] (order offset m, heading rad, curvature
    /// 1/m, curvature rate 1/m², width m; at the rear axle).
    pub covariance: Option<[[f64; 5]; 5]>,
}

impl LaneEstimate {
    /// Samples the centre line at `x = x0 + i * dx` for each `out[i]` as
    /// `[x, y, heading, curvature]` in the vehicle frame (m, m, rad, 1/m), the
    /// heading being the centre line's direction `atan(y'(x))`. Returns the
    /// number of points written: `out.len()`, or 0 (output untouched) when
    /// there is no centre line or `x0`/`dx` are not finite.
    ///
    /// With a tracked lane ([`Self::state`]) the samples lie on its clothoid
    /// ([`LaneState::sample_x`]); else with an arc centre line
    /// ([`Self::center_arc`]) the samples lie exactly
    /// on the arc ([`LaneArc::sample_x`]), also before and beyond the
    /// observed region; past the arc's extreme in `x` (a bend turning more
    /// than 90° from the car's heading) sampling continues along the arc in
    /// arc-length steps of `|dx|`, so there `out[i][0]` is the sample's true
    /// `x`, not `x0 + i dx`. Otherwise the polynomial [`Self::center`] is
    /// evaluated.
    pub fn sample_center(&self, x0: f64, dx: f64, out: &mut [[f64; 4]]) -> usize {
        if let Some(st) = self.state {
            let n = st.sample_x(x0, dx, out);
            if n > 0 || !(x0.is_finite() && dx.is_finite()) {
                return n;
            }
        }
        if let Some(a) = self.center_arc {
            let n = a.sample_x(x0, dx, out);
            if n > 0 || !(x0.is_finite() && dx.is_finite()) {
                return n;
            }
        }
        let Some(c) = self.center else { return 0 };
        if !(x0.is_finite() && dx.is_finite()) {
            return 0;
        }
        for (i, o) in out.iter_mut().enumerate() {
            let x = x0 + i as f64 * dx;
            *o = [x, c.eval(x), c.d1(x).atan(), c.curvature(x)];
        }
        out.len()
    }

    /// The lane direction at the reference point (rad, vehicle frame, left
    /// positive): `−heading_error`, the same convention as
    /// [`LaneArc::heading`] and the heading column of [`Self::sample_center`].
    pub fn heading(&self) -> f64 {
        -self.heading_error
    }

    /// Standard deviations of the offset (m) and heading (rad) at the rear
    /// axle from [`Self::covariance`] (`None` without it).
    pub fn offset_heading_std(&self) -> Option<(f64, f64)> {
        self.covariance
            .map(|c| (c[0][0].max(0.0).sqrt(), c[1][1].max(0.0).sqrt()))
    }

    pub(crate) fn lost(reference_x: f64, lane_width: f64) -> Self {
        Self {
            lane_width,
            reference_x,
            ..Self::default()
        }
    }
}

/// How the last frame's pixels were found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum SearchMethod {
    /// Histogram bases and sliding windows.
    #[default]
    SlidingWindows,
    /// Within a margin of the previous fit.
    AroundPrevious,
}

/// Frame-to-frame tracking parameters (metric values in the vehicle frame).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackerConfig {
    /// Half width (px) of the band around the previous fit searched when tracking.
    pub search_margin_px: u32,
    /// Minimum previous confidence to search around the previous fit (else sliding windows).
    pub min_track_confidence: f64,
    /// Weight of the new measurement in the exponential smoothing of the
    /// coefficients (1 = no smoothing), in (0, 1].
    pub smoothing: f64,
    /// Minimum pixels for a line to be fitted.
    pub min_line_pixels: usize,
    /// Pixels at which a line's pixel-support confidence saturates at 1.
    pub full_confidence_pixels: usize,
    /// Minimum fraction of the search region's rows a line must span for the
    /// requested degree (below: degree 1, below a quarter of it: rejected).
    pub min_row_coverage: f64,
    /// Nominal lane width (m), used to infer a lost side before any width was measured.
    pub lane_width_nominal: f64,
    /// Smallest plausible lane width (m).
    pub lane_width_min: f64,
    /// Largest plausible lane width (m).
    pub lane_width_max: f64,
    /// Largest variation of the width over the search region (m): the parallelism check.
    pub max_width_variation: f64,
    /// Largest plausible |curvature| of a line (1/m).
    pub max_curvature: f64,
    /// Distance ahead where the estimate's scalars are evaluated (m), 0 = vehicle origin.
    pub reference_x: f64,
    /// Largest mean number of pixels per row of a line (px): wider blobs
    /// (a bright area filling the search band) are not lane lines.
    pub max_line_width_px: f64,
    /// Fit both lines jointly as parallel curves (same shape, constant
    /// lateral offset) when both are found ([`fit_parallel_pixels`]): much
    /// better conditioned when a line is only seen over part of the region.
    pub parallel_fit: bool,
    /// Largest RMS residual (px) of the joint parallel fit; above it the two
    /// lines are not parallel and are fitted separately.
    pub parallel_max_rms_px: f64,
    /// How the centre line is continued from the near edge of the search
    /// region back to `reference_x` when that lies before it (the bird's-eye
    /// image never sees the road under the car). Used by
    /// [`LaneModel::Polynomial`] (and as the fallback of [`LaneModel::Arc`]).
    pub extrapolation: Extrapolation,
    /// Which model gives the estimate's scalars (offset, heading, curvature,
    /// width) and [`LaneEstimate::center_arc`]; the polynomial fields are
    /// fitted in either case.
    pub lane_model: LaneModel,
    /// Options of the concentric arc fit ([`LaneModel::Arc`]).
    pub arc_fit: ArcFitOptions,
    /// Place each sliding window at the linear extrapolation of the last two
    /// window centres ([`sliding_windows_predict_into`]), so the stack follows
    /// tight curves.
    pub window_slope_prediction: bool,
    /// Let [`crate::pipeline::LanePipeline`] weight the arc fit's pixels by
    /// their blurred intensity above the threshold
    /// ([`LaneTracker::update_with_intensity`]); only with a single-channel
    /// threshold (no `second` test).
    pub intensity_weights: bool,
    /// The lane filter ([`crate::tracker`]): motion model, gates, lost bound.
    pub filter: FilterConfig,
}

/// The lane model behind the estimate's scalars (see [`TrackerConfig::lane_model`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum LaneModel {
    /// The polynomial centre line `c(x) = (left(x) + right(x))/2`, evaluated
    /// (or continued, see [`Extrapolation`]) at `reference_x`:
    /// `e_y = −c(x_r)`, `ψ = −atan c'(x_r)`, `κ = c''/(1 + c'²)^1.5`.
    Polynomial,
    /// Two concentric circular arcs (parallel lines when straight) fitted by
    /// geometric least squares to the line pixels in metres
    /// ([`crate::arc::fit_concentric`]): exact for straight and
    /// constant-radius roads however tight, near-exact for clothoids, and
    /// valid at `x = 0` without extrapolating a polynomial. With the centre
    /// arc `(e, θ, κ)` and the reference point `P = (reference_x, 0)`:
    /// `e_y = d(P)` (signed distance, car left of the centre line +),
    /// `ψ = −(θ + atan2(κu, 1 − κv))` (car heading minus the arc's tangent at
    /// the foot of the perpendicular from `P`, `(u, v)` the coordinates of `P`
    /// along the tangent and left normal at the origin's foot), `κ` the
    /// centre curvature, width `w` the radial distance between the lines.
    /// The pair is accepted when `lane_width_min <= w <= lane_width_max`,
    /// both lines' curvatures are within `max_curvature` and the RMS
    /// geometric residual is within `parallel_max_rms_px` (converted to
    /// metres by the lateral pixel size); otherwise the polynomial checks
    /// and scalars are used for that frame. The fit is refined once on
    /// the pixels within `search_margin_px` of the first fit's lines (whole
    /// cross-sections, not cut by window edges), and when only one line was
    /// found, the other is searched for around the arc shifted by the lane
    /// width (found: status `Ok`; not found: `OneSide`, scalars from the one
    /// line's arc and the width).
    #[default]
    Arc,
}

/// Continuation of the centre line outside the observed region (see
/// [`TrackerConfig::extrapolation`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Extrapolation {
    /// Evaluate the fitted polynomial itself at `reference_x`.
    Polynomial,
    /// Continue the centre line backwards as a circular arc with the
    /// position, heading and curvature of the fit at the near edge `x_n` of the
    /// search region: exact for straight and constant-radius roads, where a
    /// polynomial extrapolated beyond its data bends away. With
    /// `θ_n = atan(c'(x_n))`, `κ = c''/(1+c'²)^1.5` at `x_n`:
    /// `θ_r = asin(sin θ_n − κ (x_n − x_r))`,
    /// `y_r = c(x_n) − (cos θ_r − cos θ_n)/κ` (→ `c(x_n) − (x_n − x_r) tan θ_n` as κ → 0).
    #[default]
    Arc,
}

/// Position, heading and curvature at `x_r` of the circular arc leaving the
/// polynomial `c` at `x_n` backwards (see [`Extrapolation::Arc`]).
fn arc_back(c: &Poly, x_n: f64, x_r: f64) -> Option<(f64, f64, f64)> {
    let (y_n, th_n, k) = (c.eval(x_n), c.d1(x_n).atan(), c.curvature(x_n));
    let dx = x_n - x_r;
    let (y, th) = if (k * dx).abs() < 1e-9 {
        (y_n - dx * th_n.tan(), th_n)
    } else {
        let s = th_n.sin() - k * dx;
        if !(-1.0..=1.0).contains(&s) {
            return None;
        }
        let th = s.asin();
        (y_n - (th.cos() - th_n.cos()) / k, th)
    };
    (y.is_finite() && th.is_finite()).then_some((y, th, k))
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            search_margin_px: 40,
            min_track_confidence: 0.5,
            smoothing: 0.6,
            min_line_pixels: 50,
            full_confidence_pixels: 1500,
            min_row_coverage: 0.3,
            lane_width_nominal: 3.7,
            lane_width_min: 2.5,
            lane_width_max: 5.0,
            max_width_variation: 0.8,
            max_curvature: 0.2,
            reference_x: 0.0,
            max_line_width_px: 40.0,
            parallel_fit: true,
            parallel_max_rms_px: 4.0,
            extrapolation: Extrapolation::Arc,
            lane_model: LaneModel::Arc,
            arc_fit: ArcFitOptions::default(),
            window_slope_prediction: true,
            intensity_weights: true,
            filter: FilterConfig::default(),
        }
    }
}

impl TrackerConfig {
    /// Finite values, `smoothing` in (0, 1], `0 < lane_width_min <= nominal <= lane_width_max`,
    /// positive variation and curvature limits.
    pub fn validate(&self) -> Result<(), LaneError> {
        let finite = [
            self.min_track_confidence,
            self.smoothing,
            self.min_row_coverage,
            self.lane_width_nominal,
            self.lane_width_min,
            self.lane_width_max,
            self.max_width_variation,
            self.max_curvature,
            self.reference_x,
            self.max_line_width_px,
            self.parallel_max_rms_px,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite
            || self.smoothing <= 0.0
            || self.smoothing > 1.0
            || self.lane_width_min <= 0.0
            || self.lane_width_min > self.lane_width_nominal
            || self.lane_width_nominal > self.lane_width_max
            || self.max_width_variation <= 0.0
            || self.max_curvature <= 0.0
            || !(0.0..=1.0).contains(&self.min_row_coverage)
            || self.full_confidence_pixels == 0
            || self.max_line_width_px <= 0.0
            || self.parallel_max_rms_px <= 0.0
        {
            return Err(LaneError::InvalidConfig(format!(
                "TrackerConfig: invalid values {self:?}"
            )));
        }
        self.arc_fit.validate()?;
        self.filter.validate()
    }
}

/// One fitted line of the current frame.
#[derive(Debug, Clone, Copy)]
struct LineFit {
    metric: Poly,
    pixels: usize,
    coverage: f64,
}

/// Tracks the two lane lines across frames: searches around the previous
/// fit, falls back to sliding windows when the confidence drops or the
/// tracked pair fails the sanity checks, smooths the coefficients, and infers
/// a lost side from the other and the lane width. Owns all its buffers.
#[derive(Debug, Clone)]
pub struct LaneTracker {
    cfg: TrackerConfig,
    windows: WindowConfig,
    degree: usize,
    sliding: SlidingResult,
    around_left: Vec<[u32; 2]>,
    around_right: Vec<[u32; 2]>,
    method: SearchMethod,
    prev: Option<(Poly, Poly)>,
    prev_confidence: f64,
    width: Option<f64>,
    estimate: LaneEstimate,
    pts_left: Vec<[f64; 3]>,
    pts_right: Vec<[f64; 3]>,
    prev_arc: Option<(LaneArc, f64)>,
}

/// Per-pixel fit weight: the intensity above the threshold when an
/// intensity image is given (at least 1), else 1.
#[inline]
fn pixel_weight(intensity: Option<(&GrayImage, u8)>, u: u32, v: u32) -> f64 {
    match intensity {
        Some((img, t)) if img.width() > u && img.height() > v => {
            f64::from(img.get_pixel(u, v).0[0].saturating_sub(t).max(1))
        }
        _ => 1.0,
    }
}

/// Collects, as weighted vehicle-frame points `[x, y, w]` (m, m, weight),
/// the non-zero pixels of rows `row_top..height` within `margin_px` columns
/// of the arc's graph `y(x)` ([`LaneArc::y_at`]; rows beyond the arc's
/// extreme in `x` are skipped) into `out` (not cleared).
fn collect_around_arc(
    binary: &GrayImage,
    intensity: Option<(&GrayImage, u8)>,
    arc: &LaneArc,
    map: &MetricMap,
    margin_px: u32,
    row_top: u32,
    out: &mut Vec<[f64; 3]>,
) {
    let (w, h) = binary.dimensions();
    let raw = binary.as_raw();
    for v in row_top.min(h)..h {
        let x = map.row_to_x(v as f64);
        let Some((y, _)) = arc.y_at(x) else { continue };
        let c = map.y_to_col(y);
        let lo = (c - margin_px as f64).round();
        let hi = (c + margin_px as f64).round() + 1.0;
        if !(hi > 0.0 && lo < w as f64) {
            continue;
        }
        let (u_lo, u_hi) = (lo.max(0.0) as u32, hi.min(w as f64) as u32);
        let row = &raw[(v * w) as usize..((v + 1) * w) as usize];
        for u in u_lo..u_hi {
            if row[u as usize] != 0 {
                out.push([x, map.col_to_y(u as f64), pixel_weight(intensity, u, v)]);
            }
        }
    }
}

/// Converts pixels `[u, v]` to weighted vehicle-frame points `[x, y, w]`
/// (m, m, [`pixel_weight`]) into `out` (cleared first; no allocation once
/// its capacity suffices).
fn pixels_to_points(
    px: &[[u32; 2]],
    intensity: Option<(&GrayImage, u8)>,
    map: &MetricMap,
    out: &mut Vec<[f64; 3]>,
) {
    out.clear();
    out.extend(px.iter().map(|p| {
        [
            map.row_to_x(p[1] as f64),
            map.col_to_y(p[0] as f64),
            pixel_weight(intensity, p[0], p[1]),
        ]
    }));
}

impl LaneTracker {
    /// A tracker fitting polynomials of `degree` (1..=3).
    pub fn new(
        cfg: TrackerConfig,
        windows: WindowConfig,
        degree: usize,
    ) -> Result<Self, LaneError> {
        cfg.validate()?;
        windows.validate()?;
        if !(1..=MAX_DEGREE).contains(&degree) {
            return Err(LaneError::InvalidConfig(format!(
                "poly degree must be 1..=3, got {degree}"
            )));
        }
        Ok(Self {
            cfg,
            windows,
            degree,
            sliding: SlidingResult::default(),
            around_left: Vec::new(),
            around_right: Vec::new(),
            method: SearchMethod::SlidingWindows,
            prev: None,
            prev_confidence: 0.0,
            width: None,
            estimate: LaneEstimate::lost(cfg.reference_x, cfg.lane_width_nominal),
            pts_left: Vec::new(),
            pts_right: Vec::new(),
            prev_arc: None,
        })
    }

    /// Forgets the previous frames.
    pub fn reset(&mut self) {
        self.prev = None;
        self.prev_confidence = 0.0;
        self.width = None;
        self.sliding.clear();
        self.around_left.clear();
        self.around_right.clear();
        self.method = SearchMethod::SlidingWindows;
        self.prev_arc = None;
        self.estimate = LaneEstimate::lost(self.cfg.reference_x, self.cfg.lane_width_nominal);
    }

    /// The last estimate.
    pub fn estimate(&self) -> &LaneEstimate {
        &self.estimate
    }

    /// The last sliding-window result (windows, bases, histogram); stale when
    /// the last frame was tracked around the previous fit (see [`Self::method`]).
    pub fn sliding(&self) -> &SlidingResult {
        &self.sliding
    }

    /// How the last frame's pixels were found.
    pub fn method(&self) -> SearchMethod {
        self.method
    }

    /// The pixels `[u, v]` used for the last left and right fits.
    pub fn line_pixels(&self) -> (&[[u32; 2]], &[[u32; 2]]) {
        match self.method {
            SearchMethod::SlidingWindows => (&self.sliding.left_pixels, &self.sliding.right_pixels),
            SearchMethod::AroundPrevious => (&self.around_left, &self.around_right),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// Processes one binary bird's-eye frame; `map` converts its pixels to
    /// metres and `row_top` is the first row of the search region (from
    /// [`RoiConfig::top_row`]). Errors only on an empty image or a bad map;
    /// a lane that cannot be found gives status `Lost`.
    pub fn update(
        &mut self,
        binary: &GrayImage,
        map: &MetricMap,
        row_top: u32,
    ) -> Result<&LaneEstimate, LaneError> {
        self.update_with_intensity(binary, None, map, row_top)
    }

    /// [`Self::update`] with an optional intensity image `(image, threshold)`
    /// of the same size as `binary` (e.g. the blurred channel the mask was
    /// thresholded from): the arc fit ([`LaneModel::Arc`]) then weights each
    /// line pixel by its intensity above the threshold (at least 1), which
    /// makes the cross-section centroids sub-pixel accurate. An image of
    /// another size is ignored (unit weights).
    pub fn update_with_intensity(
        &mut self,
        binary: &GrayImage,
        intensity: Option<(&GrayImage, u8)>,
        map: &MetricMap,
        row_top: u32,
    ) -> Result<&LaneEstimate, LaneError> {
        let (_, h) = check_image(binary)?;
        let intensity = intensity.filter(|(img, _)| img.dimensions() == binary.dimensions());
        map.validate()?;
        let row_top = row_top.min(h - 1);
        let x_near = map.row_to_x((h - 1) as f64);
        let x_far = map.row_to_x(row_top as f64);
        let (x_lo, x_hi) = if x_near <= x_far {
            (x_near, x_far)
        } else {
            (x_far, x_near)
        };

        let mut result = None;
        if let Some((pl, pr)) = self
            .prev
            .filter(|_| self.prev_confidence >= self.cfg.min_track_confidence)
        {
            let ppl = map.poly_to_pixels(&pl);
            let ppr = map.poly_to_pixels(&pr);
            search_around_into(
                binary,
                &ppl,
                self.cfg.search_margin_px,
                row_top,
                &mut self.around_left,
            )?;
            search_around_into(
                binary,
                &ppr,
                self.cfg.search_margin_px,
                row_top,
                &mut self.around_right,
            )?;
            self.method = SearchMethod::AroundPrevious;
            let l = self.fit_line(&self.around_left, map, row_top, h);
            let r = self.fit_line(&self.around_right, map, row_top, h);
            if let (Some(l), Some(r)) = (l, r) {
                let joint = self.joint(
                    &self.around_left,
                    &self.around_right,
                    map,
                    &l,
                    &r,
                    x_lo,
                    x_hi,
                );
                let arc = self.arc_pair(binary, intensity, row_top, true, true, map, f64::NAN);
                if arc.is_some() {
                    let (jl, jr) = joint.unwrap_or((l, r));
                    result = Some((Some(jl), Some(jr), arc));
                } else if let Some((jl, jr)) = joint {
                    result = Some((Some(jl), Some(jr), None));
                } else if self.pair_ok(&l.metric, &r.metric, x_lo, x_hi) {
                    result = Some((Some(l), Some(r), None));
                }
            }
        }
        if result.is_none() {
            sliding_windows_predict_into(
                binary,
                &self.windows,
                row_top,
                self.cfg.window_slope_prediction,
                &mut self.sliding,
            )?;
            self.method = SearchMethod::SlidingWindows;
            let l = self.fit_line(&self.sliding.left_pixels, map, row_top, h);
            let r = self.fit_line(&self.sliding.right_pixels, map, row_top, h);
            let l = l.filter(|f| self.line_ok(&f.metric, x_lo, x_hi));
            let r = r.filter(|f| self.line_ok(&f.metric, x_lo, x_hi));
            let joint = match (&l, &r) {
                (Some(l), Some(r)) => self.joint(
                    &self.sliding.left_pixels,
                    &self.sliding.right_pixels,
                    map,
                    l,
                    r,
                    x_lo,
                    x_hi,
                ),
                _ => None,
            };
            let arc = if l.is_some() && r.is_some() {
                self.arc_pair(binary, intensity, row_top, true, true, map, f64::NAN)
            } else {
                None
            };
            result = Some(match (l, r) {
                (Some(l), Some(r)) if arc.is_some() => (
                    Some(joint.map_or(l, |j| j.0)),
                    Some(joint.map_or(r, |j| j.1)),
                    arc,
                ),
                _ if joint.is_some() => (joint.map(|j| j.0), joint.map(|j| j.1), None),
                (Some(l), Some(r)) if self.pair_ok(&l.metric, &r.metric, x_lo, x_hi) => {
                    (Some(l), Some(r), None)
                }
                (Some(l), Some(r)) => {
                    // Inconsistent pair: keep the line closer to the previous
                    // estimate, or the better supported one.
                    let keep_left = match self.prev {
                        Some((pl, pr)) => {
                            let xm = 0.5 * (x_lo + x_hi);
                            (l.metric.eval(xm) - pl.eval(xm)).abs()
                                <= (r.metric.eval(xm) - pr.eval(xm)).abs()
                        }
                        None => l.pixels >= r.pixels,
                    };
                    if keep_left {
                        (Some(l), None, None)
                    } else {
                        (None, Some(r), None)
                    }
                }
                (l, r) => (l, r, None),
            });
        }
        let (l, r, arc) = result.unwrap_or((None, None, None));
        self.finish(binary, intensity, row_top, l, r, arc, map, x_lo, x_hi);
        Ok(&self.estimate)
    }

    /// The concentric arc fit ([`LaneModel::Arc`]) of the last frame's pixels
    /// of the sides asked for (`width` is the lane width used when only one
    /// side is given), if the model is selected and the fit passes the checks
    /// of [`LaneModel::Arc`]. Returns the centre arc and the width.
    ///
    /// The window (or search-around) pixels may cut a line's cross-section
    /// at a window edge, which biases that row's centre towards the window;
    /// so after a first fit the pixels within `search_margin_px` of each
    /// fitted line are collected again from the binary image (whole
    /// cross-sections, rows `row_top..`) and the arc is refitted from them.
    #[allow(clippy::too_many_arguments)]
    fn arc_pair(
        &mut self,
        binary: &GrayImage,
        intensity: Option<(&GrayImage, u8)>,
        row_top: u32,
        use_left: bool,
        use_right: bool,
        map: &MetricMap,
        width: f64,
    ) -> Option<(LaneArc, f64)> {
        if self.cfg.lane_model != LaneModel::Arc || !(use_left || use_right) {
            return None;
        }
        let (lpx, rpx) = match self.method {
            SearchMethod::SlidingWindows => (&self.sliding.left_pixels, &self.sliding.right_pixels),
            SearchMethod::AroundPrevious => (&self.around_left, &self.around_right),
        };
        if use_left {
            pixels_to_points(lpx, intensity, map, &mut self.pts_left);
        } else {
            self.pts_left.clear();
        }
        if use_right {
            pixels_to_points(rpx, intensity, map, &mut self.pts_right);
        } else {
            self.pts_right.clear();
        }
        let opts = self.arc_opts(map);
        // The first fit only places the bands of the refit: one
        // Gauss–Newton step from the algebraic start, no trimming.
        let seed = ArcFitOptions {
            max_iterations: 1,
            trim_sigma: 0.0,
            ..opts
        };
        let first: ConcentricFit =
            fit_concentric_weighted(&self.pts_left, &self.pts_right, width, &seed).ok()?;
        let margin = self.cfg.search_margin_px;
        for (used, d, out) in [
            (use_left, 0.5, &mut self.pts_left),
            (use_right, -0.5, &mut self.pts_right),
        ] {
            out.clear();
            if let (true, Some(line)) = (used, first.center.shifted(d * first.width)) {
                collect_around_arc(binary, intensity, &line, map, margin, row_top, out);
            }
        }
        let fit =
            fit_concentric_weighted(&self.pts_left, &self.pts_right, width, &opts).unwrap_or(first);
        self.arc_ok(&fit, use_left && use_right, map)
            .then_some((fit.center, fit.width))
    }

    /// The fit options of the tracker's arc fits: [`TrackerConfig::arc_fit`]
    /// with the trimming floored at half the search margin (trimming must not
    /// cut a line's own cross-section, whose pixels lie up to half a painted
    /// width from its centre: cutting them by their sub-pixel phase would
    /// bias the centre).
    fn arc_opts(&self, map: &MetricMap) -> ArcFitOptions {
        ArcFitOptions {
            trim_floor: self
                .cfg
                .arc_fit
                .trim_floor
                .max(0.5 * self.cfg.search_margin_px as f64 * map.dy_per_col.abs()),
            ..self.cfg.arc_fit
        }
    }

    /// The checks of [`LaneModel::Arc`] on a fit (`both`: two lines measured).
    fn arc_ok(&self, fit: &ConcentricFit, both: bool, map: &MetricMap) -> bool {
        let c = &self.cfg;
        let w = fit.width;
        let lines_ok = [0.5 * w, -0.5 * w].iter().all(|&d| {
            fit.center
                .shifted(d)
                .is_some_and(|a| a.curvature.abs() <= c.max_curvature)
        });
        let rms_ok = fit.rms <= c.parallel_max_rms_px * map.dy_per_col.abs();
        let width_ok = !both || (c.lane_width_min..=c.lane_width_max).contains(&w);
        lines_ok && rms_ok && width_ok
    }

    /// Model-guided search for the line a one-sided frame did not find: the
    /// arc `centre`, shifted by half the width `w` to the missing side,
    /// predicts that line; the pixels within `search_margin_px` of it are
    /// collected, and when there are at least `min_line_pixels` spanning at
    /// least a quarter of `min_row_coverage` of the region, the two lines are
    /// fitted jointly (width free) and accepted by the [`LaneModel::Arc`]
    /// checks. (The windows miss such a line when it enters the view only
    /// far from the car, e.g. the inner line of a hairpin.) Returns the pair's
    /// centre arc and width, the recovered line's polynomial `y(x)`, its
    /// pixel count and coverage. Uses the seen side's points left in its
    /// buffer by [`Self::arc_pair`].
    #[allow(clippy::too_many_arguments)]
    fn recover_other(
        &mut self,
        binary: &GrayImage,
        intensity: Option<(&GrayImage, u8)>,
        row_top: u32,
        map: &MetricMap,
        centre: &LaneArc,
        w: f64,
        left_seen: bool,
        x_lo: f64,
        x_hi: f64,
    ) -> Option<(LaneArc, f64, Poly, usize, f64)> {
        let other = centre.shifted(if left_seen { -0.5 * w } else { 0.5 * w })?;
        let margin = self.cfg.search_margin_px;
        let opts = self.arc_opts(map);
        let buf = if left_seen {
            &mut self.pts_right
        } else {
            &mut self.pts_left
        };
        buf.clear();
        collect_around_arc(binary, intensity, &other, map, margin, row_top, buf);
        let n = buf.len();
        let (lo, hi) = buf
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                (l.min(p[0]), h.max(p[0]))
            });
        let coverage = ((hi - lo) / (x_hi - x_lo).max(f64::MIN_POSITIVE)).min(1.0);
        if n < self.cfg.min_line_pixels.max(self.degree + 1)
            || coverage.is_nan()
            || coverage < 0.25 * self.cfg.min_row_coverage
        {
            return None;
        }
        let degree = if coverage >= self.cfg.min_row_coverage {
            self.degree
        } else {
            1
        };
        let mut pf = PolyFitter::new(degree, lo, hi).ok()?;
        for p in buf.iter() {
            pf.push(p[0], p[1]);
        }
        let poly = pf.solve().ok()?;
        let fit = fit_concentric_weighted(&self.pts_left, &self.pts_right, f64::NAN, &opts).ok()?;
        self.arc_ok(&fit, true, map)
            .then_some((fit.center, fit.width, poly, n, coverage))
    }

    /// The joint parallel fit of two accepted lines, if enabled, consistent
    /// (RMS residual) and sane.
    #[allow(clippy::too_many_arguments)]
    fn joint(
        &self,
        lpx: &[[u32; 2]],
        rpx: &[[u32; 2]],
        map: &MetricMap,
        l: &LineFit,
        r: &LineFit,
        x_lo: f64,
        x_hi: f64,
    ) -> Option<(LineFit, LineFit)> {
        if !self.cfg.parallel_fit {
            return None;
        }
        let degree = l.metric.degree.min(r.metric.degree).max(1);
        let (pl, pr, rms) = fit_parallel_pixels(lpx, rpx, degree).ok()?;
        if rms > self.cfg.parallel_max_rms_px {
            return None;
        }
        let (ml, mr) = (map.poly_to_metric(&pl), map.poly_to_metric(&pr));
        if !self.pair_ok(&ml, &mr, x_lo, x_hi) {
            return None;
        }
        Some((LineFit { metric: ml, ..*l }, LineFit { metric: mr, ..*r }))
    }

    fn fit_line(
        &self,
        pixels: &[[u32; 2]],
        map: &MetricMap,
        row_top: u32,
        h: u32,
    ) -> Option<LineFit> {
        if pixels.len() < self.cfg.min_line_pixels.max(self.degree + 1) {
            return None;
        }
        let (lo, hi) = pixel_row_span(pixels)?;
        let region = (h - row_top).max(1) as f64;
        let rows = (hi - lo + 1) as f64;
        if pixels.len() as f64 > self.cfg.max_line_width_px * rows {
            return None;
        }
        let coverage = (rows / region).min(1.0);
        let degree = if coverage >= self.cfg.min_row_coverage {
            self.degree
        } else if coverage >= 0.25 * self.cfg.min_row_coverage {
            1
        } else {
            return None;
        };
        let p = fit_pixels(pixels, degree).ok()?;
        let metric = map.poly_to_metric(&p);
        metric.is_finite().then_some(LineFit {
            metric,
            pixels: pixels.len(),
            coverage,
        })
    }

    fn line_ok(&self, q: &Poly, x_lo: f64, x_hi: f64) -> bool {
        (0..5).all(|i| {
            let x = x_lo + (x_hi - x_lo) * i as f64 / 4.0;
            q.curvature(x).abs() <= self.cfg.max_curvature
                && q.eval(x).abs() <= 2.0 * self.cfg.lane_width_max
        })
    }

    fn pair_ok(&self, l: &Poly, r: &Poly, x_lo: f64, x_hi: f64) -> bool {
        let (mut wmin, mut wmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..5 {
            let x = x_lo + (x_hi - x_lo) * i as f64 / 4.0;
            let w = l.eval(x) - r.eval(x);
            wmin = wmin.min(w);
            wmax = wmax.max(w);
        }
        wmin >= self.cfg.lane_width_min
            && wmax <= self.cfg.lane_width_max
            && wmax - wmin <= self.cfg.max_width_variation
            && self.line_ok(l, x_lo, x_hi)
            && self.line_ok(r, x_lo, x_hi)
    }

    #[allow(clippy::too_many_arguments)]
    fn finish(
        &mut self,
        binary: &GrayImage,
        intensity: Option<(&GrayImage, u8)>,
        row_top: u32,
        l: Option<LineFit>,
        r: Option<LineFit>,
        arc: Option<(LaneArc, f64)>,
        map: &MetricMap,
        x_lo: f64,
        x_hi: f64,
    ) {
        let full = self.cfg.full_confidence_pixels as f64;
        let support = |f: &LineFit| (f.pixels as f64 / full).min(1.0) * f.coverage.sqrt();
        let width_now = self.width.unwrap_or(self.cfg.lane_width_nominal);
        let (mut left, mut right, mut status, mut confidence, mut lp, mut rp) = match (l, r) {
            (Some(l), Some(r)) => (
                l.metric,
                r.metric,
                LaneStatus::Ok,
                0.5 * (support(&l) + support(&r)),
                l.pixels,
                r.pixels,
            ),
            (Some(l), None) => (
                l.metric,
                l.metric.shifted(-width_now),
                LaneStatus::OneSide,
                0.5 * support(&l),
                l.pixels,
                0,
            ),
            (None, Some(r)) => (
                r.metric.shifted(width_now),
                r.metric,
                LaneStatus::OneSide,
                0.5 * support(&r),
                0,
                r.pixels,
            ),
            (None, None) => {
                self.prev = None;
                self.prev_arc = None;
                self.prev_confidence = 0.0;
                self.estimate = LaneEstimate::lost(self.cfg.reference_x, width_now);
                return;
            }
        };
        // The arc model: the pair's concentric fit, or the one line seen
        // shifted by the current width.
        let mut arc = match (arc, status) {
            (Some(a), LaneStatus::Ok) => Some(a),
            (_, LaneStatus::OneSide) => {
                self.arc_pair(binary, intensity, row_top, lp > 0, rp > 0, map, width_now)
            }
            _ => None,
        };
        if let (Some((c, w)), LaneStatus::OneSide) = (arc, status) {
            let left_seen = lp > 0;
            if let Some((pc, pw, poly, n, coverage)) = self.recover_other(
                binary, intensity, row_top, map, &c, w, left_seen, x_lo, x_hi,
            ) {
                let found = LineFit {
                    metric: poly,
                    pixels: n,
                    coverage,
                };
                let seen = if left_seen { l } else { r };
                if let Some(seen) = seen {
                    confidence = 0.5 * (support(&seen) + support(&found));
                }
                if left_seen {
                    right = poly;
                    rp = n;
                } else {
                    left = poly;
                    lp = n;
                }
                status = LaneStatus::Ok;
                arc = Some((pc, pw));
            }
        }
        // Smoothing against the previous accepted pair.
        let a = self.cfg.smoothing;
        let (left, right) = match self.prev {
            Some((pl, pr)) => (pl.lerp(&left, a), pr.lerp(&right, a)),
            None => (left, right),
        };
        let mut wsum = 0.0;
        for i in 0..5 {
            let x = x_lo + (x_hi - x_lo) * i as f64 / 4.0;
            wsum += left.eval(x) - right.eval(x);
        }
        let mut width = wsum / 5.0;
        let center = left.lerp(&right, 0.5);
        let xr = self.cfg.reference_x;
        let (y_r, theta_r, kappa_r) = match self.cfg.extrapolation {
            Extrapolation::Arc if xr < x_lo => arc_back(&center, x_lo, xr),
            _ => None,
        }
        .unwrap_or((center.eval(xr), center.d1(xr).atan(), center.curvature(xr)));
        let (mut offset, mut heading_error, mut curvature) = (-y_r, -theta_r, kappa_r);
        // Smoothing of the arc parameters, like the coefficients above.
        let arc = arc.map(|(c, w)| match self.prev_arc {
            Some((pc, pw)) => (
                LaneArc {
                    offset: (1.0 - a) * pc.offset + a * c.offset,
                    heading: (1.0 - a) * pc.heading + a * c.heading,
                    curvature: (1.0 - a) * pc.curvature + a * c.curvature,
                },
                (1.0 - a) * pw + a * w,
            ),
            None => (c, w),
        });
        if let Some((c, w)) = arc {
            let (d, th) = c.frenet([xr, 0.0]);
            offset = d;
            heading_error = -th;
            curvature = c.curvature;
            width = w;
        }
        if status == LaneStatus::Ok {
            self.width = Some(width);
        }
        self.prev_arc = arc;
        self.prev = Some((left, right));
        self.prev_confidence = confidence;
        self.estimate = LaneEstimate {
            status,
            confidence: confidence.clamp(0.0, 1.0),
            left: Some(left),
            right: Some(right),
            center: Some(center),
            lateral_offset: offset,
            heading_error,
            curvature,
            lane_width: width,
            left_pixels: lp,
            right_pixels: rp,
            reference_x: xr,
            center_arc: arc.map(|(c, _)| c),
            state: None,
            covariance: None,
        };
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod arc_estimate_tests {
    use super::*;

    #[test]
    fn sample_center_uses_the_arc_when_present() {
        let arc = LaneArc {
            offset: 0.1,
            heading: 0.05,
            curvature: 0.25,
        };
        let est = LaneEstimate {
            status: LaneStatus::Ok,
            center: Some(Poly::new(&[0.0, 0.0, 1.0]).unwrap()),
            center_arc: Some(arc),
            ..LaneEstimate::default()
        };
        let mut pts = [[0.0; 4]; 8];
        assert_eq!(est.sample_center(-0.5, 0.5, &mut pts), 8);
        for p in &pts {
            assert!(arc.signed_distance([p[0], p[1]]).abs() < 1e-12, "{p:?}");
            assert_eq!(p[3], 0.25);
        }
        // Without the arc the polynomial is sampled.
        let poly_only = LaneEstimate {
            center_arc: None,
            ..est.clone()
        };
        assert_eq!(poly_only.sample_center(2.0, 1.0, &mut pts[..1]), 1);
        assert!((pts[0][1] - 4.0).abs() < 1e-12);
    }
}
