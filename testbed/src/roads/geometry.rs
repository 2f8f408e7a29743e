//! Centre lines defined by their curvature: straights (κ = 0), circular
//! arcs (κ constant) and clothoids (κ linear in arc length), as one
//! continuous piecewise-linear curvature function.
//!
//! A [`CurvatureProfile`] is a table of knots `(s, κ)` (arc length m,
//! curvature 1/m, positive turning left) with `s` starting at 0 and strictly
//! increasing; between knots κ is linear, so the curvature is continuous
//! everywhere by construction (a clothoid joins every change). The heading
//! is its exact integral, `θ(s) = θ₀ + ∫κ`, quadratic in `s` on each piece;
//! the position `∫(cos θ, sin θ) ds` is integrated by 5-point Gauss–Legendre
//! on sub-intervals that turn by at most 0.05 rad (error far below 1 nm per
//! km).
//!
//! ```
//! use testbed::roads::CurvatureProfile;
//! // A 10 m straight, a 2 m clothoid into R = 2 m, a quarter circle, a clothoid out.
//! let quarter = std::f64::consts::FRAC_PI_2 * 2.0 - 2.0; // arc length after both clothoids
//! let p = CurvatureProfile::new(vec![
//!     [0.0, 0.0], [10.0, 0.0], [12.0, 0.5], [12.0 + quarter, 0.5], [14.0 + quarter, 0.0],
//! ]).unwrap();
//! assert!((p.total_turn() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
//! let end = p.end_pose([0.0, 0.0, 0.0]);
//! assert!((end[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
//! ```

use crate::TestbedError;

/// 5-point Gauss–Legendre nodes and weights on [−1, 1].
const GL: [(f64, f64); 5] = [
    (0.0, 0.568_888_888_888_888_9),
    (-0.538_469_310_105_683, 0.478_628_670_499_366_5),
    (0.538_469_310_105_683, 0.478_628_670_499_366_5),
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

/// Largest heading change of one integration sub-interval, rad.
const MAX_TURN_PER_STEP: f64 = 0.05;

/// Most knots and most polyline vertices of one profile.
const MAX_KNOTS: usize = 100_000;
const MAX_VERTICES: usize = 500_000;

/// A centre line by its piecewise-linear curvature (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct CurvatureProfile {
    knots: Vec<[f64; 2]>,
}

impl CurvatureProfile {
    /// A profile from knots `[s, κ]` (m, 1/m): at least two, finite, the
    /// first at `s = 0`, `s` strictly increasing.
    /// Errors: [`TestbedError::InvalidConfig`] naming the bad knot.
    pub fn new(knots: Vec<[f64; 2]>) -> Result<Self, TestbedError> {
        if knots.len() < 2 || knots.len() > MAX_KNOTS {
            return Err(TestbedError::config(format!(
                "curvature table needs 2 to {MAX_KNOTS} knots [s, kappa], got {}",
                knots.len()
            )));
        }
        if let Some(i) = knots
            .iter()
            .position(|k| !(k[0].is_finite() && k[1].is_finite()))
        {
            return Err(TestbedError::config(format!(
                "curvature table knot {i} is not finite: {:?}",
                knots[i]
            )));
        }
        if knots[0][0] != 0.0 {
            return Err(TestbedError::config(format!(
                "curvature table must start at s = 0, got s = {}",
                knots[0][0]
            )));
        }
        if let Some(i) = knots.windows(2).position(|w| w[1][0] <= w[0][0]) {
            return Err(TestbedError::config(format!(
                "curvature table s values must be strictly increasing (knot {} at s = {} after s = {})",
                i + 1,
                knots[i + 1][0],
                knots[i][0]
            )));
        }
        Ok(Self { knots })
    }

    /// The knots `[s, κ]`.
    pub fn knots(&self) -> &[[f64; 2]] {
        &self.knots
    }

    /// Length of the centre line, m.
    pub fn length(&self) -> f64 {
        self.knots.last().map_or(0.0, |k| k[0])
    }

    /// Curvature at arc length `s` (m), 1/m; constant beyond the ends.
    pub fn curvature_at(&self, s: f64) -> f64 {
        let k = &self.knots;
        let i = k.partition_point(|p| p[0] <= s);
        if i == 0 {
            return k[0][1];
        }
        if i >= k.len() {
            return k[k.len() - 1][1];
        }
        let ([s0, k0], [s1, k1]) = (k[i - 1], k[i]);
        k0 + (k1 - k0) * (s - s0) / (s1 - s0)
    }

    /// Largest curvature magnitude, 1/m (it is reached at a knot).
    pub fn max_abs_curvature(&self) -> f64 {
        self.knots.iter().fold(0.0, |m, k| m.max(k[1].abs()))
    }

    /// Total turning `∫κ ds`, rad (exact: trapezoids of a piecewise-linear κ).
    pub fn total_turn(&self) -> f64 {
        self.knots
            .windows(2)
            .map(|w| 0.5 * (w[0][1] + w[1][1]) * (w[1][0] - w[0][0]))
            .sum()
    }

    /// Pose `[x, y, heading]` (m, m, rad, heading not wrapped) at the end of
    /// the profile from the start pose `start`.
    pub fn end_pose(&self, start: [f64; 3]) -> [f64; 3] {
        let mut p = start;
        for w in self.knots.windows(2) {
            p = advance(p, w[0][1], w[1][1], w[1][0] - w[0][0]);
        }
        p
    }

    /// The centre line as a polyline from `start` (`[x, y, heading]`): the
    /// `n + 1` points at `s = k L / n`, `n = ⌈L / ds_max⌉`, (the last one
    /// left out when `closed`, where it repeats the first).
    /// Errors: [`TestbedError::InvalidConfig`] for a bad spacing or more
    /// than 500 000 vertices.
    pub fn polyline(
        &self,
        start: [f64; 3],
        ds_max: f64,
        closed: bool,
    ) -> Result<Vec<[f64; 2]>, TestbedError> {
        let len = self.length();
        let n_f = (len / ds_max).ceil();
        if !(ds_max.is_finite() && ds_max > 0.0 && n_f <= MAX_VERTICES as f64) {
            return Err(TestbedError::config(format!(
                "curvature road of {len:.1} m at a spacing of {ds_max} m needs {n_f} vertices (at most {MAX_VERTICES})"
            )));
        }
        let n = (n_f as usize).max(1);
        let mut out = Vec::with_capacity(n + 1);
        out.push([start[0], start[1]]);
        let mut pose = start;
        let mut s = 0.0;
        let mut piece = 0;
        for k in 1..=n {
            let target = if k == n {
                len
            } else {
                len * k as f64 / n as f64
            };
            // Advance piece by piece up to `target`.
            while s < target {
                while piece + 2 < self.knots.len() && self.knots[piece + 1][0] <= s {
                    piece += 1;
                }
                let [s0, k0] = self.knots[piece];
                let [s1, k1] = self.knots[piece + 1];
                let stop = target.min(s1);
                if stop <= s {
                    break;
                }
                let c = (k1 - k0) / (s1 - s0);
                pose = advance(pose, k0 + c * (s - s0), k0 + c * (stop - s0), stop - s);
                s = stop;
            }
            out.push([pose[0], pose[1]]);
        }
        if closed {
            out.pop();
        }
        Ok(out)
    }

    /// Checks that a closed profile returns to its start: end position
    /// within 1e-6 m × (1 + L), end heading a multiple of 2π away within
    /// 1e-6 rad, and the same curvature at both ends (continuity across the
    /// seam, 1e-9 1/m).
    pub fn check_closed(&self, start: [f64; 3]) -> Result<(), TestbedError> {
        let e = self.end_pose(start);
        let gap = (e[0] - start[0]).hypot(e[1] - start[1]);
        let turn = e[2] - start[2];
        let laps = (turn / std::f64::consts::TAU).round();
        let dh = (turn - laps * std::f64::consts::TAU).abs();
        let k0 = self.knots[0][1];
        let k1 = self.knots[self.knots.len() - 1][1];
        if gap > 1e-6 * (1.0 + self.length()) || dh > 1e-6 || (k1 - k0).abs() > 1e-9 {
            return Err(TestbedError::config(format!(
                "closed curvature road does not close: its end is {gap:.3e} m from the start, heading off by {dh:.3e} rad, curvature {k1} vs {k0} 1/m"
            )));
        }
        Ok(())
    }
}

/// Advances `pose` along a clothoid piece of length `len` (m) whose
/// curvature goes linearly from `ka` to `kb` (1/m).
fn advance(pose: [f64; 3], ka: f64, kb: f64, len: f64) -> [f64; 3] {
    if len <= 0.0 {
        return pose;
    }
    let c = (kb - ka) / len;
    let turn = ka.abs().max(kb.abs()) * len;
    let steps = ((turn / MAX_TURN_PER_STEP).ceil() as usize).max(1);
    let h = len / steps as f64;
    let [mut x, mut y, th0] = pose;
    let theta = |u: f64| th0 + ka * u + 0.5 * c * u * u;
    for i in 0..steps {
        let mid = (i as f64 + 0.5) * h;
        for (xi, wi) in GL {
            let u = mid + 0.5 * h * xi;
            let (sn, cs) = theta(u).sin_cos();
            x += 0.5 * h * wi * cs;
            y += 0.5 * h * wi * sn;
        }
    }
    [x, y, theta(len)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn a_full_circle_closes_and_hits_its_points() {
        let r = 3.0;
        let p = CurvatureProfile::new(vec![[0.0, 1.0 / r], [2.0 * PI * r, 1.0 / r]]).unwrap();
        p.check_closed([r, 0.0, PI / 2.0]).unwrap();
        let pts = p.polyline([r, 0.0, PI / 2.0], 0.1, true).unwrap();
        for q in &pts {
            assert!((q[0].hypot(q[1]) - r).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_tables_are_refused() {
        assert!(CurvatureProfile::new(vec![[0.0, 0.0]]).is_err());
        assert!(CurvatureProfile::new(vec![[1.0, 0.0], [2.0, 0.0]]).is_err());
        assert!(CurvatureProfile::new(vec![[0.0, 0.0], [0.0, 1.0]]).is_err());
        assert!(CurvatureProfile::new(vec![[0.0, f64::NAN], [1.0, 0.0]]).is_err());
    }
}
