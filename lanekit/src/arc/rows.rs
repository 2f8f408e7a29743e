//! The row-run fit behind [`super::fit_concentric_weighted`].
//!
//! Lane pixels come row by row: consecutive points of one side with the
//! same `x` (one bird's-eye row) form a **run**, summarised in one pass by
//! its weight `W = Σ w`, weighted mean `ȳ` and spread `V = Σ w (y − ȳ)²`.
//! The algebraic start and every Gauss–Newton iteration then work on the
//! runs (a few hundred) instead of the pixels (thousands), with the normal
//! equations of at most four unknowns accumulated in a few sums and solved
//! by a scaled Cholesky factorisation.
//!
//! The cost minimised is `Σ_runs W (d(x, ȳ) ∓ w/2)²`. Expanding `d` about
//! `(x, ȳ)` along the row, the per-point cost `Σ w (d(p) ∓ w/2)²` is that
//! plus `Σ (∂d/∂y)² V`, with first-order terms cancelling at the centroid
//! and the rest of order `∂²d/∂y² V`: the two fits differ only through the
//! spread term, which depends on the parameters through the lines' angle to
//! the rows and pulls the per-point fit towards steeper lines, and the
//! curvature of a line across its own cross-section. Measured on rendered
//! pixel lanes (unit tests): at most 1e-3 rad and 0.05 px apart on a 1:10
//! lane of R = 2 m whose rows cut the lines at up to 50°, far less on
//! gentler lanes, each as close to the analytic lane as the other. The RMS
//! residual reported includes the spread term, so it stays the per-point
//! RMS. Points that do not come in rows are runs of one and the fit is
//! then exactly the per-point fit. Trimming tests every point against the
//! first fit exactly (one pass) and rebuilds the runs from the kept points.

#![allow(clippy::needless_range_loop)] // small fixed-size algebra reads best with indices

use std::cell::Cell;

use super::solve::{conic_to_params, distance_dy, residual_row, solve_spd, FitData, Params};
use super::{usable, ArcPoint};

/// One run: consecutive usable points of one side with the same `x`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Run {
    x: f64,
    /// Weighted mean `y` (m).
    y: f64,
    /// Sum of the weights.
    w: f64,
    /// `Σ w (y − ȳ)²` (m², weight units).
    var: f64,
    /// +1 left, −1 right.
    side: f64,
    /// Points in the run.
    n: u32,
}

/// Running sums of a run being built (`y` relative to its first point).
#[derive(Debug, Clone, Copy)]
struct Acc {
    x: f64,
    y0: f64,
    s0: f64,
    s1: f64,
    s2: f64,
    n: u32,
}

impl Acc {
    fn new(x: f64, y: f64, w: f64) -> Self {
        Self {
            x,
            y0: y,
            s0: w,
            s1: 0.0,
            s2: 0.0,
            n: 1,
        }
    }

    #[inline]
    fn add(&mut self, y: f64, w: f64) {
        let dy = y - self.y0;
        self.s0 += w;
        self.s1 += w * dy;
        self.s2 += w * dy * dy;
        self.n += 1;
    }

    fn finish(&self, side: f64) -> Run {
        let m = self.s1 / self.s0;
        Run {
            x: self.x,
            y: self.y0 + m,
            w: self.s0,
            var: (self.s2 - self.s1 * m).max(0.0),
            side,
            n: self.n,
        }
    }
}

thread_local! {
    /// The run buffer, reused by every fit on this thread (no allocation
    /// once it has grown to the largest frame's rows).
    static BUFFER: Cell<Vec<Run>> = const { Cell::new(Vec::new()) };
}

/// The row runs of both sides, rebuilt from the points when trimmed.
pub(super) struct Runs<'a, P> {
    left: &'a [P],
    right: &'a [P],
    runs: Vec<Run>,
    /// Largest `|p|` over the points (m).
    pub(super) extent: f64,
}

impl<'a, P: ArcPoint> Runs<'a, P> {
    /// Builds the runs of every usable point (borrowing this thread's buffer;
    /// give it back with [`Self::release`]).
    pub(super) fn new(left: &'a [P], right: &'a [P]) -> Self {
        let mut r = Self {
            left,
            right,
            runs: BUFFER.with(Cell::take),
            extent: 0.0,
        };
        r.build(None);
        r
    }

    /// Returns the buffer to this thread for the next fit.
    pub(super) fn release(self) {
        BUFFER.with(|b| b.set(self.runs));
    }

    /// Rebuilds the runs from the usable points (those within `limit` of
    /// `gate`'s lines when given); returns the number of points kept.
    fn build(&mut self, gate: Option<(&Params, f64)>) -> usize {
        self.runs.clear();
        let gate = gate.map(|(q, limit)| (*q, q.arc.heading.sin_cos(), limit));
        let mut r2max = 1.0f64;
        let mut kept = 0;
        for (side, pts) in [(1.0, self.left), (-1.0, self.right)] {
            let mut cur: Option<Acc> = None;
            for p in pts {
                if !usable(p) {
                    continue;
                }
                let ([x, y], w) = (p.xy(), p.weight());
                if let Some((q, sc, limit)) = gate {
                    let d = q.arc.distance_sc([x, y], sc) - side * 0.5 * q.width;
                    // NaN distances are dropped too.
                    if d.is_nan() || d.abs() > limit {
                        continue;
                    }
                }
                kept += 1;
                r2max = r2max.max(x * x + y * y);
                match &mut cur {
                    Some(a) if a.x == x => a.add(y, w),
                    _ => {
                        if let Some(a) = cur {
                            self.runs.push(a.finish(side));
                        }
                        cur = Some(Acc::new(x, y, w));
                    }
                }
            }
            if let Some(a) = cur {
                self.runs.push(a.finish(side));
            }
        }
        if gate.is_none() {
            self.extent = r2max.sqrt();
        }
        kept
    }
}

/// Adds `w a aᵀ` and `w a b` to the normal equations (upper triangle of the leading `n`).
#[inline]
fn accumulate(h: &mut [[f64; 4]; 4], g: &mut [f64; 4], a: &[f64; 4], b: f64, w: f64, n: usize) {
    for i in 0..n {
        let wa = w * a[i];
        for j in i..n {
            h[i][j] += wa * a[j];
        }
        g[i] += wa * b;
    }
}

/// Mirrors the upper triangle into the lower one.
fn symmetrise(h: &mut [[f64; 4]; 4], n: usize) {
    for i in 0..n {
        for j in 0..i {
            h[i][j] = h[j][i];
        }
    }
}

impl<P: ArcPoint> FitData for Runs<'_, P> {
    /// `a(x'²+y'²) + b x' + y' + c_s = 0` through the run centroids, in
    /// coordinates centred at their weighted centroid: linear least squares
    /// in accumulated sums (the normal equations of 3 or 4 unknowns).
    fn algebraic_start(&self, width: Option<f64>) -> Option<Params> {
        let (mut mx, mut my, mut sw) = (0.0, 0.0, 0.0);
        for r in &self.runs {
            mx += r.w * r.x;
            my += r.w * r.y;
            sw += r.w;
        }
        if sw.is_nan() || sw <= 0.0 {
            return None;
        }
        let (mx, my) = (mx / sw, my / sw);
        let both = width.is_none();
        let n = if both { 4 } else { 3 };
        let (mut h, mut g) = ([[0.0; 4]; 4], [0.0; 4]);
        let (mut nl, mut nr) = (0usize, 0usize);
        for r in &self.runs {
            let (x, y) = (r.x - mx, r.y - my);
            let mut row = [x * x + y * y, x, 0.0, 0.0];
            row[if both && r.side < 0.0 { 3 } else { 2 }] = 1.0;
            if r.side > 0.0 {
                nl += 1;
            } else {
                nr += 1;
            }
            accumulate(&mut h, &mut g, &row, -y, r.w, n);
        }
        if both && (nl < 2 || nr < 2) {
            return None;
        }
        symmetrise(&mut h, n);
        let sol = solve_spd(&h, &g, n)?;
        conic_to_params(sol[0], sol[1], [sol[2], sol[3]], [mx, my], width, nl > 0)
    }

    fn step(&self, q: &Params, np: usize) -> Option<[f64; 4]> {
        let (mut h, mut g) = ([[0.0; 4]; 4], [0.0; 4]);
        let sc = q.arc.heading.sin_cos();
        let mut rows = 0;
        for r in &self.runs {
            if let Some((res, row)) = residual_row(q, sc, [r.x, r.y], r.side) {
                accumulate(&mut h, &mut g, &row, -res, r.w, np);
                rows += 1;
            }
        }
        if rows < np {
            return None;
        }
        symmetrise(&mut h, np);
        solve_spd(&h, &g, np)
    }

    fn cost(&self, q: &Params) -> f64 {
        let sc = q.arc.heading.sin_cos();
        self.runs
            .iter()
            .map(|r| {
                let d = q.arc.distance_sc([r.x, r.y], sc) - r.side * 0.5 * q.width;
                r.w * d * d
            })
            .sum()
    }

    fn stats(&self, q: &Params) -> (f64, f64, usize) {
        let sc = q.arc.heading.sin_cos();
        let (mut c, mut sw, mut n) = (0.0, 0.0, 0);
        for r in &self.runs {
            let p = [r.x, r.y];
            let d = q.arc.distance_sc(p, sc) - r.side * 0.5 * q.width;
            // Σ w (d(p_i) − d(x, ȳ))² = (∂d/∂y)² V to second order.
            let g = if r.var > 0.0 {
                distance_dy(&q.arc, sc, p)
            } else {
                0.0
            };
            c += r.w * d * d + g * g * r.var;
            sw += r.w;
            n += r.n as usize;
        }
        (c, sw, n)
    }

    fn trim(&mut self, q: &Params, limit: f64) -> usize {
        self.build(Some((q, limit)))
    }
}
