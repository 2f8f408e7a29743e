//! The per-point geometric fit ([`super::fit_concentric_pointwise`]): every
//! point is one row of the least-squares problems, solved by streaming
//! Givens-rotation QR (never the normal equations). Exact to the last digit
//! the algorithm allows, and the reference the row-run fit is tested against.

#![allow(clippy::needless_range_loop)] // small fixed-size triangular algebra reads best with indices

use super::solve::{conic_to_params, residual_row, FitData, Params};
use super::{usable, ArcPoint};

/// Streaming least squares by Givens rotations: `min ‖J δ − r‖` (up to 4 unknowns).
#[derive(Debug, Clone, Copy)]
struct Givens {
    r: [[f64; 5]; 4],
    n: usize,
    count: usize,
}

impl Givens {
    fn new(n: usize) -> Self {
        Self {
            r: [[0.0; 5]; 4],
            n: n.min(4),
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

/// Which points enter a pass: all, or those within `limit` of the arc model.
#[derive(Debug, Clone, Copy)]
struct Gate {
    prev: Option<(Params, (f64, f64))>,
    limit: f64,
}

impl Gate {
    #[inline]
    fn keep(&self, p: [f64; 2], side: f64) -> bool {
        match self.prev {
            None => true,
            Some((q, sc)) => (q.arc.distance_sc(p, sc) - side * 0.5 * q.width).abs() <= self.limit,
        }
    }
}

/// The points of both sides, one least-squares row each.
pub(super) struct Points<'a, P> {
    left: &'a [P],
    right: &'a [P],
    gate: Gate,
}

impl<'a, P: ArcPoint> Points<'a, P> {
    pub(super) fn new(left: &'a [P], right: &'a [P]) -> Self {
        Self {
            left,
            right,
            gate: Gate {
                prev: None,
                limit: f64::INFINITY,
            },
        }
    }

    /// Usable, gated points: (point, side sign +1 left / −1 right, weight).
    fn iter(&self) -> impl Iterator<Item = ([f64; 2], f64, f64)> + '_ {
        self.left
            .iter()
            .map(|p| (p, 1.0))
            .chain(self.right.iter().map(|p| (p, -1.0)))
            .filter(|(p, _)| usable(*p))
            .map(|(p, s)| (p.xy(), s, p.weight()))
            .filter(|(p, s, _)| self.gate.keep(*p, *s))
    }
}

impl<P: ArcPoint> FitData for Points<'_, P> {
    /// `a(x'²+y'²) + b x' + y' + c_s = 0` in coordinates centred at the
    /// weighted centroid, by Givens QR.
    fn algebraic_start(&self, width: Option<f64>) -> Option<Params> {
        let (mut mx, mut my, mut sw) = (0.0, 0.0, 0.0);
        for (p, _, w) in self.iter() {
            mx += w * p[0];
            my += w * p[1];
            sw += w;
        }
        if sw.is_nan() || sw <= 0.0 {
            return None;
        }
        let (mx, my) = (mx / sw, my / sw);
        let both = width.is_none();
        // Unknowns [a, b, c_left, c_right] (both sides) or [a, b, c] (one side).
        let mut g = Givens::new(if both { 4 } else { 3 });
        let (mut nl, mut nr) = (0usize, 0usize);
        for (p, s, wt) in self.iter() {
            let (x, y) = (p[0] - mx, p[1] - my);
            let sw = wt.sqrt();
            let mut row = [sw * (x * x + y * y), sw * x, 0.0, 0.0];
            row[if both && s < 0.0 { 3 } else { 2 }] = sw;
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
        conic_to_params(sol[0], sol[1], [sol[2], sol[3]], [mx, my], width, nl > 0)
    }

    fn step(&self, q: &Params, np: usize) -> Option<[f64; 4]> {
        let mut g = Givens::new(np);
        let sc = q.arc.heading.sin_cos();
        for (p, s, w) in self.iter() {
            if let Some((r, row)) = residual_row(q, sc, p, s) {
                let sw = w.sqrt();
                g.push(&row.map(|v| sw * v), -sw * r);
            }
        }
        g.solve()
    }

    fn cost(&self, q: &Params) -> f64 {
        self.stats(q).0
    }

    fn stats(&self, q: &Params) -> (f64, f64, usize) {
        let mut c = 0.0;
        let mut sw = 0.0;
        let mut n = 0;
        let sc = q.arc.heading.sin_cos();
        for (p, s, w) in self.iter() {
            let d = q.arc.distance_sc(p, sc) - s * 0.5 * q.width;
            c += w * d * d;
            sw += w;
            n += 1;
        }
        (c, sw, n)
    }

    fn trim(&mut self, q: &Params, limit: f64) -> usize {
        self.gate = Gate {
            prev: Some((*q, q.arc.heading.sin_cos())),
            limit,
        };
        self.iter().count()
    }
}
