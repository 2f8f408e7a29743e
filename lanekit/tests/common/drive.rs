//! Driving the synthetic camera along a road for the tracker tests: roads
//! from curvature profiles, poses along them, and exact odometry between
//! poses.
#![allow(dead_code)]

use lanekit::search::LaneEstimate;
use lanekit::synth::{LaneTruth, Road};
use lanekit::tracker::Odometry;

/// A centre line from a curvature profile: pieces `(length m, curvature at
/// the start 1/m, at the end)` with the curvature linear in between (a
/// clothoid; equal ends: an arc), starting at `start = [x, y, heading]`,
/// sampled every `ds` m. Returns the points and their headings.
pub fn path_from_curvature(
    start: [f64; 3],
    pieces: &[(f64, f64, f64)],
    ds: f64,
) -> (Vec<[f64; 2]>, Vec<f64>) {
    let mut pts = vec![[start[0], start[1]]];
    let mut hd = vec![start[2]];
    let (mut x, mut y, mut th) = (start[0], start[1], start[2]);
    for &(len, k0, k1) in pieces {
        let n = (len / ds).ceil().max(1.0) as usize;
        let h = len / n as f64;
        for i in 0..n {
            // Midpoint rule on the heading (exact enough at 1 cm steps).
            let s_mid = (i as f64 + 0.5) * h;
            let k_mid = k0 + (k1 - k0) * s_mid / len;
            let th_mid = th + 0.5 * h * k_mid;
            x += h * th_mid.cos();
            y += h * th_mid.sin();
            th += h * k_mid;
            pts.push([x, y]);
            hd.push(th);
        }
    }
    (pts, hd)
}

/// Pose `[x, y, yaw]` at arc length `s` on the sampled path (points every
/// `ds`), `e` m left of it and yawed by `psi` relative to its direction.
pub fn pose_on(pts: &[[f64; 2]], hd: &[f64], ds: f64, s: f64, e: f64, psi: f64) -> [f64; 3] {
    let i = ((s / ds).floor() as usize).min(pts.len() - 2);
    let t = (s - i as f64 * ds) / ds;
    let x = pts[i][0] + t * (pts[i + 1][0] - pts[i][0]);
    let y = pts[i][1] + t * (pts[i + 1][1] - pts[i][1]);
    let th = hd[i] + t * (hd[i + 1] - hd[i]);
    [x - e * th.sin(), y + e * th.cos(), th + psi]
}

/// The odometry (rear axle) that takes `p0` to `p1` in `dt` along a
/// constant-speed, constant-yaw-rate path (exact inverse of
/// [`Odometry::displacement`]).
pub fn odometry_between(p0: [f64; 3], p1: [f64; 3], dt: f64) -> Odometry {
    let (sn, cs) = p0[2].sin_cos();
    let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
    let d = [cs * dx + sn * dy, -sn * dx + cs * dy];
    let dpsi = (p1[2] - p0[2] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    let r = dpsi / dt;
    let a = dpsi;
    let sinc = |z: f64| {
        if z.abs() < 1e-4 {
            1.0 - z * z / 6.0
        } else {
            z.sin() / z
        }
    };
    let ca = dt * sinc(a);
    let cb = dt * 0.5 * a * sinc(0.5 * a).powi(2);
    let det = ca * ca + cb * cb;
    Odometry {
        speed_mps: (ca * d[0] + cb * d[1]) / det,
        yaw_rate_rps: r,
        dt_s: dt,
        lateral_speed_mps: (-cb * d[0] + ca * d[1]) / det,
    }
}

/// A deterministic xorshift generator (no dependency) for noise frames.
pub struct XorShift(pub u64);

impl XorShift {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// Errors of one estimate against the truth: offset (m) and heading error (rad).
pub fn errors(est: &LaneEstimate, truth: &LaneTruth) -> (f64, f64) {
    (
        est.lateral_offset - truth.lateral_offset,
        est.heading_error - truth.heading_error,
    )
}

/// A road along the sampled path with `style`.
pub fn road_on(pts: &[[f64; 2]], style: &lanekit::synth::RoadStyle) -> Road {
    Road::from_path(pts, style).unwrap()
}
