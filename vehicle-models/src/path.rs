//! Reference paths: arc length, heading, curvature and Frenet projection.
//!
//! World frame: x, y in metres (ENU-like, z up). Heading is the tangent
//! direction measured counter-clockwise from the world x axis, wrapped to
//! (−π, π]; curvature is `dψ/ds` in 1/m, positive when the path turns left
//! (counter-clockwise). The left normal at heading `ψ` is `(−sin ψ, cos ψ)`.
//!
//! # Representation
//!
//! - [`Path::straight`] and [`Path::circle`] are exact analytic shapes.
//! - [`Path::from_waypoints`] / [`Path::from_fn`] fit an interpolating cubic
//!   spline `x(t), y(t)` over the cumulative chord-length parameter `t`
//!   (not-a-knot end conditions for open paths, periodic for closed ones), so
//!   position, heading and curvature are continuous (C²) and evaluated
//!   analytically from the spline derivatives. The spline is then
//!   re-parameterised by its *true* arc length `s`: a dense table of
//!   `(t, s)` (16 sub-intervals per spline segment, each integrated with
//!   5-point Gauss–Legendre) plus a Newton solve gives `t(s)` to ~1e-12 m.
//!
//! # Waypoint input rules
//!
//! Non-finite coordinates, and coordinates beyond ±1e100 m (whose squares
//! would overflow), are rejected with [`VehicleError::Geometry`].
//! *Consecutive* duplicate points (closer than 1e-9 · (1 + path extent))
//! are removed; for a closed path the last point is also dropped if it
//! repeats the first. After that an open path needs at least 2 points and a
//! closed path at least 3, otherwise [`VehicleError::Geometry`]. Points that
//! coincide non-consecutively (self-intersections, figure-eights) are kept.
//!
//! # Ends of open paths and wrap of closed paths
//!
//! For a closed path every `s` is wrapped into `[0, length)`. An open path is
//! extended by straight lines along its end tangents: `sample(s)` for `s < 0`
//! or `s > length` returns points on those extensions (curvature 0 there),
//! and [`Path::project`] returns `s < 0` or `s > length` for points behind
//! the start or beyond the end, consistently with `sample`.
//!
//! # Projection
//!
//! Without a hint the search is global: the distance to every table point is
//! evaluated, every discrete local minimum is refined by a safeguarded Newton
//! solve of `(r(t) − p)·r'(t) = 0`, and the closest refined point wins. With a
//! hint only table points with `|s − s_hint| ≤ window` are considered (with
//! wrap on closed paths), so the branch the vehicle is on is kept even where
//! another branch passes closer (hairpins, self-approaching segments); if the
//! best point lies on the window's edge the window is doubled until it is
//! interior or covers the path. The window is 2 m by default,
//! see [`Path::set_search_window`].
//!
//! ```
//! use vehicle_models::Path;
//! // A closed circle of radius 10 m through 100 waypoints, counter-clockwise.
//! let pts: Vec<[f64; 2]> = (0..100)
//!     .map(|i| {
//!         let a = std::f64::consts::TAU * i as f64 / 100.0;
//!         [10.0 * a.cos(), 10.0 * a.sin()]
//!     })
//!     .collect();
//! let path = Path::from_waypoints(&pts, true).unwrap();
//! assert!((path.sample(3.0).curvature - 0.1).abs() < 1e-4);
//! // A car 0.5 m outside the circle at angle 0, heading north: e_y = −0.5 (right of path).
//! let f = path.project(10.5, 0.0, std::f64::consts::FRAC_PI_2, None).unwrap();
//! assert!((f.e_y + 0.5).abs() < 1e-4 && f.e_psi.abs() < 1e-4 && f.s.abs() < 1e-4);
//! ```

use crate::VehicleError;

/// A point of a path at arc length `s`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PathPoint {
    /// Arc length from the path start, m (wrapped to `[0, length)` on closed
    /// paths; may be outside `[0, length]` on the straight extensions of open paths).
    pub s: f64,
    /// World x, m.
    pub x: f64,
    /// World y, m.
    pub y: f64,
    /// Tangent heading, rad, counter-clockwise from world x, wrapped to (−π, π].
    pub heading: f64,
    /// Signed curvature `dψ/ds`, 1/m, positive turning left.
    pub curvature: f64,
}

/// Pose of a body relative to a path (Frenet / path coordinates).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrenetPose {
    /// Arc length of the closest path point, m.
    pub s: f64,
    /// Lateral offset from the path, m, positive left of the path.
    pub e_y: f64,
    /// Heading error `yaw − path heading`, rad, wrapped to (−π, π].
    pub e_psi: f64,
    /// Path curvature at `s`, 1/m, positive left.
    pub curvature: f64,
    /// Path heading at `s`, rad, wrapped to (−π, π].
    pub heading: f64,
}

/// Sub-intervals of the arc-length table per spline segment.
const SUB: usize = 16;
/// Largest accepted waypoint coordinate magnitude, m.
const MAX_COORD: f64 = 1e100;
/// Most waypoints [`Path::from_waypoints`] accepts (a path keeps about
/// 0.4 kB of spline and arc-length table per waypoint, so 0.4 GB at the limit).
pub const MAX_WAYPOINTS: usize = 1_000_000;
/// Default half-width of the windowed search around a hint, m.
const DEFAULT_WINDOW: f64 = 2.0;

/// 5-point Gauss–Legendre nodes on [−1, 1].
const GL_X: [f64; 5] = [
    0.0,
    -0.538_469_310_105_683_1,
    0.538_469_310_105_683_1,
    -0.906_179_845_938_664,
    0.906_179_845_938_664,
];
/// 5-point Gauss–Legendre weights.
const GL_W: [f64; 5] = [
    0.568_888_888_888_888_9,
    0.478_628_670_499_366_5,
    0.478_628_670_499_366_5,
    0.236_926_885_056_189_1,
    0.236_926_885_056_189_1,
];

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut r = a.rem_euclid(two_pi); // [0, 2π)
    if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

/// One cubic segment `r(τ) = Σ c_k τ^k`, `τ = t − t0 ∈ [0, h]`.
#[derive(Debug, Clone, Copy, Default)]
struct Seg {
    t0: f64,
    h: f64,
    cx: [f64; 4],
    cy: [f64; 4],
}

impl Seg {
    /// Position, first and second derivative w.r.t. `t` at local `τ`.
    #[inline]
    fn eval(&self, tau: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let p = |c: &[f64; 4]| c[0] + tau * (c[1] + tau * (c[2] + tau * c[3]));
        let dd = |c: &[f64; 4]| 2.0 * c[2] + 6.0 * tau * c[3];
        (
            [p(&self.cx), p(&self.cy)],
            self.deriv(tau),
            [dd(&self.cx), dd(&self.cy)],
        )
    }

    /// First derivative w.r.t. `t` at local `τ`.
    #[inline]
    fn deriv(&self, tau: f64) -> [f64; 2] {
        let d = |c: &[f64; 4]| c[1] + tau * (2.0 * c[2] + 3.0 * tau * c[3]);
        [d(&self.cx), d(&self.cy)]
    }

    /// `|r'(τ)|`. `sqrt` of the sum of squares (a fraction of `hypot`'s
    /// cost, in the arc-length quadrature of every path query); `hypot`
    /// only where the squares would overflow or underflow.
    #[inline]
    fn speed(&self, tau: f64) -> f64 {
        let [dx, dy] = self.deriv(tau);
        let s2 = dx * dx + dy * dy;
        if s2.is_finite() && s2 > 1e-200 {
            s2.sqrt()
        } else {
            dx.hypot(dy)
        }
    }

    /// Arc length between local parameters `a` and `b` (5-point Gauss–Legendre).
    fn arc(&self, a: f64, b: f64) -> f64 {
        let half = 0.5 * (b - a);
        let mid = 0.5 * (a + b);
        let mut acc = 0.0;
        for k in 0..5 {
            acc += GL_W[k] * self.speed(mid + half * GL_X[k]);
        }
        acc * half
    }
}

/// Table point: parameter, arc length and position.
#[derive(Debug, Clone, Copy, Default)]
struct Knot {
    t: f64,
    s: f64,
    x: f64,
    y: f64,
}

#[derive(Debug, Clone, Copy)]
enum Shape {
    Line {
        start: [f64; 2],
        heading: f64,
    },
    Circle {
        center: [f64; 2],
        radius: f64,
        start_angle: f64,
        /// +1 counter-clockwise, −1 clockwise.
        dir: f64,
    },
    Spline,
}

/// A reference path (see the module docs for representation and conventions).
#[derive(Debug, Clone)]
pub struct Path {
    shape: Shape,
    closed: bool,
    length: f64,
    window: f64,
    /// Spline parameter range `[0, t_total]`.
    t_total: f64,
    segs: Vec<Seg>,
    table: Vec<Knot>,
    pts: Vec<[f64; 2]>,
    work: Vec<f64>,
}

/// Candidate closest point.
#[derive(Debug, Clone, Copy)]
struct Cand {
    d2: f64,
    s: f64,
    /// Coarse knot index (unwrapped, for window-edge detection).
    k: i64,
}

fn geom(msg: &str) -> VehicleError {
    VehicleError::Geometry(msg.to_string())
}

impl Path {
    fn empty() -> Path {
        Path {
            shape: Shape::Spline,
            closed: false,
            length: 0.0,
            window: DEFAULT_WINDOW,
            t_total: 0.0,
            segs: Vec::new(),
            table: Vec::new(),
            pts: Vec::new(),
            work: Vec::new(),
        }
    }

    /// Builds a smooth path through `points` (world `[x, y]`, m) with a cubic
    /// spline re-parameterised by arc length; `closed` makes it periodic (C²
    /// across the seam, do not repeat the first point — a repeated last
    /// point is dropped). Errors: [`VehicleError::Geometry`] for non-finite
    /// points, too few distinct points (see the module docs) or more than
    /// [`MAX_WAYPOINTS`].
    pub fn from_waypoints(points: &[[f64; 2]], closed: bool) -> Result<Path, VehicleError> {
        let mut p = Path::empty();
        p.set_waypoints(points, closed)?;
        Ok(p)
    }

    /// Rebuilds this path in place from new waypoints (same rules as
    /// [`Path::from_waypoints`]), reusing the internal buffers: no heap
    /// allocation when their capacity suffices (same or fewer points as a
    /// previous spline build). On a validation error (bad or too few points)
    /// the path is left unchanged; should the spline fit itself fail (not
    /// expected for validated input) the error is returned and the path
    /// becomes the straight segment from the first to the last point.
    pub fn set_waypoints(&mut self, points: &[[f64; 2]], closed: bool) -> Result<(), VehicleError> {
        if points.len() > MAX_WAYPOINTS {
            return Err(VehicleError::Geometry(format!(
                "{} waypoints, more than the limit of {MAX_WAYPOINTS}",
                points.len()
            )));
        }
        if points
            .iter()
            .any(|p| !p[0].is_finite() || !p[1].is_finite())
        {
            return Err(geom("waypoints contain NaN or infinite coordinates"));
        }
        if points
            .iter()
            .any(|p| p[0].abs() > MAX_COORD || p[1].abs() > MAX_COORD)
        {
            return Err(geom("waypoint coordinates beyond 1e100 m"));
        }
        // Duplicate tolerance relative to the extent of the point set.
        let mut ext = 0.0_f64;
        if let Some(f) = points.first() {
            for p in points {
                ext = ext.max((p[0] - f[0]).abs()).max((p[1] - f[1]).abs());
            }
        }
        let tol = 1e-9 * (1.0 + ext);
        let dist = |a: &[f64; 2], b: &[f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
        // Count distinct points first so that a rejected input leaves `self` intact.
        let mut count = 0usize;
        let mut last: Option<&[f64; 2]> = None;
        let mut first_kept: Option<&[f64; 2]> = None;
        for p in points {
            if last.is_none_or(|l| dist(l, p) > tol) {
                count += 1;
                last = Some(p);
                if first_kept.is_none() {
                    first_kept = Some(p);
                }
            }
        }
        let drop_last = closed
            && count >= 2
            && matches!((first_kept, last), (Some(f), Some(l)) if dist(f, l) <= tol);
        if drop_last {
            count -= 1;
        }
        let need = if closed { 3 } else { 2 };
        if count < need {
            return Err(VehicleError::Geometry(format!(
                "{} path needs at least {need} distinct waypoints, got {count}",
                if closed { "a closed" } else { "an open" }
            )));
        }

        self.pts.clear();
        for p in points {
            if self.pts.last().is_none_or(|l| dist(l, p) > tol) {
                self.pts.push(*p);
            }
        }
        if drop_last {
            self.pts.pop();
        }
        self.shape = Shape::Spline;
        self.closed = closed;
        if let Err(e) = self.fit_spline() {
            // Not expected for validated input; keep the path usable (a straight
            // segment from the first to the last point) instead of half-built.
            let (a, b) = match (self.pts.first(), self.pts.last()) {
                (Some(a), Some(b)) => (*a, *b),
                _ => ([0.0, 0.0], [1.0, 0.0]),
            };
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            self.shape = Shape::Line {
                start: a,
                heading: (b[1] - a[1]).atan2(b[0] - a[0]),
            };
            self.closed = false;
            self.length = if len > 0.0 { len } else { 1.0 };
            return Err(e);
        }
        self.build_table();
        Ok(())
    }

    /// A straight open path from `start` (m) with `heading` (rad, CCW from
    /// world x) and `length` (m, > 0). Exact (analytic).
    pub fn straight(start: [f64; 2], heading: f64, length: f64) -> Result<Path, VehicleError> {
        if !start[0].is_finite() || !start[1].is_finite() || !heading.is_finite() {
            return Err(geom("straight path: non-finite start or heading"));
        }
        if !length.is_finite() || length <= 0.0 {
            return Err(geom("straight path: length must be finite and > 0 m"));
        }
        let mut p = Path::empty();
        p.shape = Shape::Line {
            start,
            heading: wrap_angle(heading),
        };
        p.length = length;
        Ok(p)
    }

    /// A closed circle with `center` (m) and `radius` (m, > 0), starting at the
    /// point at polar angle `start_angle` (rad) from the centre and running
    /// counter-clockwise (`ccw`, curvature +1/R) or clockwise (curvature −1/R).
    /// Exact (analytic); length 2πR.
    pub fn circle(
        center: [f64; 2],
        radius: f64,
        start_angle: f64,
        ccw: bool,
    ) -> Result<Path, VehicleError> {
        if !center[0].is_finite() || !center[1].is_finite() || !start_angle.is_finite() {
            return Err(geom("circle: non-finite centre or start angle"));
        }
        if !radius.is_finite() || radius <= 0.0 {
            return Err(geom("circle: radius must be finite and > 0 m"));
        }
        let mut p = Path::empty();
        p.shape = Shape::Circle {
            center,
            radius,
            start_angle,
            dir: if ccw { 1.0 } else { -1.0 },
        };
        p.closed = true;
        p.length = 2.0 * std::f64::consts::PI * radius;
        Ok(p)
    }

    /// Samples a parametric curve `f(t) = [x, y]` (m) at `n` parameter values
    /// and fits a waypoint spline through them. Open: `t = t0 + (t1 − t0) i/(n−1)`,
    /// `i = 0..n`; closed: `t = t0 + (t1 − t0) i/n` (the end `t1`, assumed to
    /// coincide with `t0`, is not sampled). Errors as [`Path::from_waypoints`],
    /// plus [`VehicleError::Geometry`] for non-finite `t0`/`t1` or `n < 2`.
    pub fn from_fn(
        f: impl Fn(f64) -> [f64; 2],
        t0: f64,
        t1: f64,
        n: usize,
        closed: bool,
    ) -> Result<Path, VehicleError> {
        if !t0.is_finite() || !t1.is_finite() || n < 2 {
            return Err(geom("from_fn: needs finite t0, t1 and n >= 2"));
        }
        let denom = if closed { n as f64 } else { (n - 1) as f64 };
        let pts: Vec<[f64; 2]> = (0..n)
            .map(|i| f(t0 + (t1 - t0) * (i as f64) / denom))
            .collect();
        Path::from_waypoints(&pts, closed)
    }

    /// Total arc length, m (one lap for closed paths).
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Whether the path is closed (s wraps).
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// Half-width of the windowed projection search around a hint, m.
    pub fn search_window(&self) -> f64 {
        self.window
    }

    /// Sets the half-width (m, finite, > 0) of the windowed projection search
    /// used when [`Path::project`] gets a hint. It should be larger than the
    /// distance travelled between two projections and smaller than the arc
    /// length separating branches that come close in space.
    pub fn set_search_window(&mut self, window: f64) -> Result<(), VehicleError> {
        if !window.is_finite() || window <= 0.0 {
            return Err(VehicleError::InvalidParameter {
                name: "window",
                value: window,
                reason: "search window must be finite and > 0 m",
            });
        }
        self.window = window;
        Ok(())
    }

    /// Wraps (closed) `s`; identity for open paths.
    fn wrap_s(&self, s: f64) -> f64 {
        if self.closed && self.length > 0.0 {
            let r = s.rem_euclid(self.length);
            // rem_euclid may round up to exactly `length`.
            if r >= self.length {
                0.0
            } else {
                r
            }
        } else {
            s
        }
    }

    /// Path point at arc length `s` (m). Closed paths wrap `s` into
    /// `[0, length)`; open paths continue straight along the end tangents
    /// beyond `[0, length]` (curvature 0 there). A non-finite `s` gives a
    /// point with NaN fields (never panics).
    pub fn sample(&self, s: f64) -> PathPoint {
        if !s.is_finite() {
            return PathPoint {
                s,
                x: f64::NAN,
                y: f64::NAN,
                heading: f64::NAN,
                curvature: f64::NAN,
            };
        }
        let s = self.wrap_s(s);
        match self.shape {
            Shape::Line { start, heading } => PathPoint {
                s,
                x: start[0] + s * heading.cos(),
                y: start[1] + s * heading.sin(),
                heading,
                curvature: 0.0,
            },
            Shape::Circle {
                center,
                radius,
                start_angle,
                dir,
            } => {
                let th = start_angle + dir * s / radius;
                PathPoint {
                    s,
                    x: center[0] + radius * th.cos(),
                    y: center[1] + radius * th.sin(),
                    heading: wrap_angle(th + dir * std::f64::consts::FRAC_PI_2),
                    curvature: dir / radius,
                }
            }
            Shape::Spline => self.sample_spline(s),
        }
    }

    /// Fills `out[k] = sample(s0 + k·ds)` for the whole slice (heading and
    /// curvature preview over a horizon). No allocation.
    pub fn sample_ahead(&self, s0: f64, ds: f64, out: &mut [PathPoint]) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.sample(s0 + ds * k as f64);
        }
    }

    /// Frenet projection of a body at world `(x, y)` (m) with yaw `yaw` (rad):
    /// closest path point `s`, signed lateral offset `e_y` (left +), heading
    /// error `e_psi = wrap(yaw − heading)`, and the path heading/curvature at
    /// `s`. With `s_hint` (m, e.g. the previous projection) a windowed local
    /// search around the hint is done, otherwise a global one (module docs).
    /// Errors: [`VehicleError::NonFinite`] for non-finite `x`, `y`, `yaw` or hint.
    /// At the exact centre of a circle path (every point equidistant) the
    /// hint (or `s = 0`) is returned.
    pub fn project(
        &self,
        x: f64,
        y: f64,
        yaw: f64,
        s_hint: Option<f64>,
    ) -> Result<FrenetPose, VehicleError> {
        if !x.is_finite() || !y.is_finite() {
            return Err(VehicleError::NonFinite {
                what: "projection position",
            });
        }
        if !yaw.is_finite() {
            return Err(VehicleError::NonFinite {
                what: "projection yaw",
            });
        }
        if let Some(h) = s_hint {
            if !h.is_finite() {
                return Err(VehicleError::NonFinite {
                    what: "projection hint",
                });
            }
        }
        let s = match self.shape {
            Shape::Line { start, heading } => {
                (x - start[0]) * heading.cos() + (y - start[1]) * heading.sin()
            }
            Shape::Circle {
                center,
                radius,
                start_angle,
                dir,
            } => {
                let (dx, dy) = (x - center[0], y - center[1]);
                if dx == 0.0 && dy == 0.0 {
                    s_hint.unwrap_or(0.0)
                } else {
                    dir * (dy.atan2(dx) - start_angle) * radius
                }
            }
            Shape::Spline => self.project_spline(x, y, s_hint),
        };
        let pp = self.sample(s);
        let (sn, cs) = pp.heading.sin_cos();
        let e_y = -(x - pp.x) * sn + (y - pp.y) * cs;
        Ok(FrenetPose {
            s: pp.s,
            e_y,
            e_psi: wrap_angle(yaw - pp.heading),
            curvature: pp.curvature,
            heading: pp.heading,
        })
    }

    // ----------------------------------------------------------------- spline

    /// Fits the spline second derivatives and fills `segs`.
    fn fit_spline(&mut self) -> Result<(), VehicleError> {
        let n = self.pts.len();
        let nseg = if self.closed { n } else { n - 1 };
        // Chord lengths.
        self.segs.clear();
        let mut t = 0.0;
        for i in 0..nseg {
            let a = self.pts[i];
            let b = self.pts[(i + 1) % n];
            let h = (b[0] - a[0]).hypot(b[1] - a[1]);
            self.segs.push(Seg {
                t0: t,
                h,
                ..Seg::default()
            });
            t += h;
        }
        self.t_total = t;
        // work layout: mx[n], my[n], and 4n scratch.
        self.work.clear();
        self.work.resize(6 * n, 0.0);
        let (m, scratch) = self.work.split_at_mut(2 * n);
        let (mx, my) = m.split_at_mut(n);
        let pts = &self.pts;
        let segs = &self.segs;
        let h = |i: usize| segs[i].h;
        if self.closed {
            // Periodic: h_{i-1} M_{i-1} + 2(h_{i-1}+h_i) M_i + h_i M_{i+1} = 6 (d_i - d_{i-1}).
            for (dim, mm) in [(0usize, &mut *mx), (1usize, &mut *my)] {
                let (diag, rest) = scratch.split_at_mut(n);
                let (rhs, rest) = rest.split_at_mut(n);
                let (cp, u) = rest.split_at_mut(n);
                for i in 0..n {
                    let im = (i + n - 1) % n;
                    let ip = (i + 1) % n;
                    let d_i = (pts[ip][dim] - pts[i][dim]) / h(i);
                    let d_im = (pts[i][dim] - pts[im][dim]) / h(im);
                    diag[i] = 2.0 * (h(im) + h(i));
                    rhs[i] = 6.0 * (d_i - d_im);
                }
                // sub[i] = h(i-1), sup[i] = h(i); corners sub[0] = h(n-1), sup[n-1] = h(n-1).
                solve_cyclic(n, |i| h((i + n - 1) % n), h, diag, rhs, cp, u, mm)?;
            }
        } else if n == 2 {
            mx.fill(0.0);
            my.fill(0.0);
        } else if n == 3 {
            // Single parabola (not-a-knot with 3 points).
            for (dim, mm) in [(0usize, &mut *mx), (1usize, &mut *my)] {
                let d0 = (pts[1][dim] - pts[0][dim]) / h(0);
                let d1 = (pts[2][dim] - pts[1][dim]) / h(1);
                let c = 2.0 * (d1 - d0) / (h(0) + h(1));
                mm.fill(c);
            }
        } else {
            // Not-a-knot, unknowns M_1..M_{n-2}.
            let k = n - 2;
            for (dim, mm) in [(0usize, &mut *mx), (1usize, &mut *my)] {
                let (sub, rest) = scratch.split_at_mut(n);
                let (diag, rest) = rest.split_at_mut(n);
                let (sup, rhs) = rest.split_at_mut(n);
                for r in 0..k {
                    let i = r + 1;
                    let (h0, h1) = (h(i - 1), h(i));
                    let d0 = (pts[i][dim] - pts[i - 1][dim]) / h0;
                    let d1 = (pts[i + 1][dim] - pts[i][dim]) / h1;
                    sub[r] = h0;
                    diag[r] = 2.0 * (h0 + h1);
                    sup[r] = h1;
                    rhs[r] = 6.0 * (d1 - d0);
                }
                // First row: eliminate M_0 = ((h0+h1) M_1 - h0 M_2)/h1.
                let (h0, h1) = (h(0), h(1));
                diag[0] = (h0 + h1) * (h0 + 2.0 * h1) / h1;
                sup[0] = (h1 * h1 - h0 * h0) / h1;
                sub[0] = 0.0;
                // Last row: eliminate M_{n-1} = ((ha+hb) M_{n-2} - hb M_{n-3})/ha.
                let (ha, hb) = (h(n - 3), h(n - 2));
                if k == 1 {
                    // Unreachable for n >= 4, kept for safety.
                    return Err(geom("internal: not-a-knot needs 4 points"));
                }
                sub[k - 1] = (ha * ha - hb * hb) / ha;
                diag[k - 1] = (ha + hb) * (2.0 * ha + hb) / ha;
                sup[k - 1] = 0.0;
                thomas(k, sub, diag, sup, rhs)?;
                mm[1..(k + 1)].copy_from_slice(&rhs[..k]);
                mm[0] = ((h0 + h1) * mm[1] - h0 * mm[2]) / h1;
                mm[n - 1] = ((ha + hb) * mm[n - 2] - hb * mm[n - 3]) / ha;
            }
        }
        // Coefficients.
        for i in 0..nseg {
            let ip = (i + 1) % n;
            let hi = self.segs[i].h;
            for (dim, mm) in [(0usize, &*mx), (1usize, &*my)] {
                let (a, b) = (self.pts[i][dim], self.pts[ip][dim]);
                let (m0, m1) = (mm[i], mm[ip]);
                let c = [
                    a,
                    (b - a) / hi - hi * (2.0 * m0 + m1) / 6.0,
                    0.5 * m0,
                    (m1 - m0) / (6.0 * hi),
                ];
                if dim == 0 {
                    self.segs[i].cx = c;
                } else {
                    self.segs[i].cy = c;
                }
            }
        }
        if self
            .segs
            .iter()
            .any(|s| s.cx.iter().chain(s.cy.iter()).any(|v| !v.is_finite()))
        {
            return Err(geom("spline fit produced non-finite coefficients"));
        }
        Ok(())
    }

    /// Builds the dense arc-length table.
    fn build_table(&mut self) {
        self.table.clear();
        let mut s = 0.0;
        for seg in &self.segs {
            let dt = seg.h / SUB as f64;
            for j in 0..SUB {
                let a = dt * j as f64;
                let (p, _, _) = seg.eval(a);
                self.table.push(Knot {
                    t: seg.t0 + a,
                    s,
                    x: p[0],
                    y: p[1],
                });
                s += seg.arc(a, a + dt);
            }
        }
        let end = self
            .segs
            .last()
            .map(|seg| seg.eval(seg.h).0)
            .unwrap_or([0.0, 0.0]);
        self.table.push(Knot {
            t: self.t_total,
            s,
            x: end[0],
            y: end[1],
        });
        self.length = s;
    }

    /// Segment index and local τ for spline parameter `t` (clamped to range).
    fn locate_t(&self, t: f64) -> (usize, f64) {
        let nseg = self.segs.len();
        let t = t.clamp(0.0, self.t_total);
        let guess = even_guess(t, self.t_total, nseg);
        let i = partition_from(&self.segs, guess, |sg| sg.t0 <= t)
            .saturating_sub(1)
            .min(nseg.saturating_sub(1));
        let tau = (t - self.segs[i].t0).clamp(0.0, self.segs[i].h);
        (i, tau)
    }

    /// Segment and local spline parameter for `s ∈ [0, length]` (Newton on
    /// the table interval).
    fn seg_tau_of_s(&self, s: f64) -> (usize, f64) {
        let nk = self.table.len();
        let j = self
            .knot_partition(s)
            .saturating_sub(1)
            .min(nk.saturating_sub(2));
        let (k0, k1) = (self.table[j], self.table[j + 1]);
        let seg_i = (j / SUB).min(self.segs.len() - 1);
        let seg = &self.segs[seg_i];
        let a = k0.t - seg.t0;
        let b = (k1.t - seg.t0).min(seg.h);
        let ds_int = k1.s - k0.s;
        let mut tau = if ds_int > 0.0 {
            a + (b - a) * ((s - k0.s) / ds_int).clamp(0.0, 1.0)
        } else {
            a
        };
        // Newton converges quadratically: after a step below 1e-8 of the
        // interval the error is about (step² / interval) · |s''/s'|, far
        // under one ulp of τ, so that step is the last (no verifying pass).
        let small = 1e-8 * (b - a);
        for _ in 0..8 {
            let f = k0.s + seg.arc(a, tau) - s;
            let sp = seg.speed(tau);
            if sp <= 0.0 || !sp.is_finite() {
                break;
            }
            let next = (tau - f / sp).clamp(a, b);
            let step = (next - tau).abs();
            tau = next;
            if step <= small || step <= 1e-15 * (1.0 + seg.t0 + tau) {
                break;
            }
        }
        (seg_i, tau)
    }

    /// `table.partition_point(|k| k.s <= s)` by [`partition_from`], from the
    /// knot where `s` would be if the knots were evenly spaced in arc length
    /// (they nearly are: `SUB` per segment, segments by chord length).
    fn knot_partition(&self, s: f64) -> usize {
        let guess = even_guess(s, self.length, self.table.len());
        partition_from(&self.table, guess, |k| k.s <= s)
    }

    /// Arc length of spline parameter `t ∈ [0, t_total]`.
    fn s_of_t(&self, t: f64) -> f64 {
        let (i, tau) = self.locate_t(t);
        let seg = &self.segs[i];
        let dt = seg.h / SUB as f64;
        let j = if dt > 0.0 {
            ((tau / dt).floor() as usize).min(SUB - 1)
        } else {
            0
        };
        let k = &self.table[i * SUB + j];
        k.s + seg.arc(k.t - seg.t0, tau)
    }

    fn sample_spline(&self, s: f64) -> PathPoint {
        let len = self.length;
        if !self.closed && (s < 0.0 || s > len) {
            // Straight extension along the end tangent.
            let base = if s < 0.0 { 0.0 } else { len };
            let e = self.sample_spline_inner(base);
            let (sn, cs) = e.heading.sin_cos();
            let d = s - base;
            return PathPoint {
                s,
                x: e.x + d * cs,
                y: e.y + d * sn,
                heading: e.heading,
                curvature: 0.0,
            };
        }
        self.sample_spline_inner(s)
    }

    fn sample_spline_inner(&self, s: f64) -> PathPoint {
        let (i, tau) = self.seg_tau_of_s(s.clamp(0.0, self.length));
        let (p, d, dd) = self.segs[i].eval(tau);
        let sp2 = d[0] * d[0] + d[1] * d[1];
        let curvature = if sp2 > 0.0 {
            (d[0] * dd[1] - d[1] * dd[0]) / (sp2 * sp2.sqrt())
        } else {
            0.0
        };
        PathPoint {
            s,
            x: p[0],
            y: p[1],
            heading: d[1].atan2(d[0]),
            curvature,
        }
    }

    /// Number of table intervals (closed: knots 0..n are distinct, n wraps to 0).
    fn n_intervals(&self) -> usize {
        self.table.len() - 1
    }

    /// Table knot for an unwrapped index (closed paths wrap; open clamp).
    fn knot(&self, k: i64) -> (Knot, f64) {
        let n = self.n_intervals() as i64;
        if self.closed {
            let w = k.rem_euclid(n);
            let laps = (k - w) / n;
            let kn = self.table[w as usize];
            (kn, laps as f64)
        } else {
            (self.table[k.clamp(0, n) as usize], 0.0)
        }
    }

    fn knot_d2(&self, k: i64, x: f64, y: f64) -> f64 {
        let (kn, _) = self.knot(k);
        (kn.x - x).powi(2) + (kn.y - y).powi(2)
    }

    /// Minimises the distance to `(x, y)` on the parameter bracket around knot
    /// `k` and returns the candidate (with straight extensions at open ends).
    fn refine(&self, k: i64, x: f64, y: f64) -> Cand {
        let n = self.n_intervals() as i64;
        let (lo_k, hi_k) = if self.closed {
            (k - 1, k + 1)
        } else {
            ((k - 1).max(0), (k + 1).min(n))
        };
        let tt = self.t_total;
        // Unwrapped spline parameter of knot `kk` (closed: laps add t_total).
        let t_of = |kk: i64| {
            let (kn, laps) = self.knot(kk);
            kn.t + laps * tt
        };
        let (lo, hi) = (t_of(lo_k), t_of(hi_k));
        // Evaluate at unwrapped t.
        let ev = |t: f64| {
            let tw = if self.closed { t.rem_euclid(tt) } else { t };
            let (i, tau) = self.locate_t(tw);
            self.segs[i].eval(tau)
        };
        let g = |t: f64| {
            let (p, d, dd) = ev(t);
            let (rx, ry) = (p[0] - x, p[1] - y);
            (
                rx * d[0] + ry * d[1],
                d[0] * d[0] + d[1] * d[1] + rx * dd[0] + ry * dd[1],
            )
        };
        let (glo, _) = g(lo);
        let (ghi, _) = g(hi);
        let t_star = if glo >= 0.0 {
            lo
        } else if ghi <= 0.0 {
            hi
        } else {
            // Safeguarded Newton (rtsafe) on g(t) = 0 with g(lo) < 0 < g(hi).
            let (mut a, mut b) = (lo, hi);
            let mut t = t_of(k).clamp(a, b);
            for _ in 0..60 {
                let (gv, gd) = g(t);
                if gv == 0.0 {
                    break;
                }
                if gv < 0.0 {
                    a = t;
                } else {
                    b = t;
                }
                let newton = t - gv / gd;
                let next = if gd > 0.0 && newton > a && newton < b {
                    newton
                } else {
                    0.5 * (a + b)
                };
                let done = (next - t).abs() <= 1e-14 * (1.0 + t.abs());
                t = next;
                if done || b - a <= 1e-15 * (1.0 + t.abs()) {
                    break;
                }
            }
            t
        };
        let tw = if self.closed {
            t_star.rem_euclid(tt)
        } else {
            t_star
        };
        let mut s = self.s_of_t(tw);
        if self.closed {
            s = self.wrap_s(s);
        } else if (tw <= 0.0 && glo >= 0.0) || (tw >= tt && ghi <= 0.0) {
            // Possibly beyond an open end: project onto the straight extension.
            let base = if tw <= 0.0 { 0.0 } else { self.length };
            let e = self.sample_spline_inner(base);
            let along = (x - e.x) * e.heading.cos() + (y - e.y) * e.heading.sin();
            if (base == 0.0 && along < 0.0) || (base > 0.0 && along > 0.0) {
                s = base + along;
            }
        }
        let pp = self.sample_spline(s);
        Cand {
            d2: (pp.x - x).powi(2) + (pp.y - y).powi(2),
            s,
            k,
        }
    }

    /// Best refined candidate over the local minima of the knot distances
    /// on knots `a..=b` (unwrapped); knots outside count as infinitely far,
    /// except that a closed path's full range wraps. The scan starts at knot
    /// `start` (clamped into the range; the hint's knot, where the answer
    /// usually is) and goes up to `b`, then covers `a..start`, so that the
    /// pruning of [`Self::skip_to`] works from the start. Candidates are
    /// ranked by distance, then by knot index, so the result is that of one
    /// scan from `a` keeping the first best: the order does not matter.
    fn search_range(&self, a: i64, b: i64, start: i64, x: f64, y: f64) -> Option<Cand> {
        let n = self.n_intervals() as i64;
        let full_closed = self.closed && b - a + 1 >= n;
        let d2 = |k: i64| {
            if (k < a || k > b) && !full_closed {
                f64::INFINITY
            } else {
                self.knot_d2(k, x, y)
            }
        };
        let start = start.clamp(a, b);
        let mut best: Option<Cand> = None;
        self.scan(start, b, &d2, &mut best, x, y);
        if start > a {
            self.scan(a, start - 1, &d2, &mut best, x, y);
        }
        best
    }

    /// One pass of [`Self::search_range`] over knots `lo..=hi`, `d2` giving
    /// each knot's squared distance (its neighbours' too).
    fn scan(
        &self,
        lo: i64,
        hi: i64,
        d2: &impl Fn(i64) -> f64,
        best: &mut Option<Cand>,
        x: f64,
        y: f64,
    ) {
        // Each knot's distance is computed once and slid along (prev, d, next).
        let (mut prev, mut d) = (d2(lo - 1), d2(lo));
        let mut k = lo;
        while k <= hi {
            let next = d2(k + 1);
            if d <= prev && d <= next {
                let c = self.refine(k, x, y);
                if best.is_none_or(|bc| c.d2 < bc.d2 || (c.d2 == bc.d2 && c.k < bc.k)) {
                    *best = Some(c);
                }
            }
            if let Some(m) = best.and_then(|bc| self.skip_to(k, hi, d, bc.d2)) {
                // Knots k + 1 ..= m − 1 cannot beat the best: resume at m.
                (prev, d) = (d2(m - 1), d2(m));
                k = m;
                continue;
            }
            (prev, d) = (d, next);
            k += 1;
        }
    }

    /// Exact pruning of the knot scan of [`Self::search_range`]. The path is
    /// parameterised by arc length, so no point at arc length `s` is nearer
    /// than `√d_k − |s − s_k|` (a chord is never longer than its arc). Once a
    /// candidate at squared distance `best` exists, every knot `j` whose
    /// refinement bracket `[s_{j−1}, s_{j+1}]` lies within `√d_k − √best` of
    /// knot `k` is worse than it. Returns the first knot `m ≤ b` after such a
    /// run of at least two knots (the scan resumes there with `d_{m−1}`), or
    /// `None`. The result of the scan is unchanged, in fewer distance
    /// evaluations far from the car.
    fn skip_to(&self, k: i64, b: i64, d2: f64, best: f64) -> Option<i64> {
        if d2 <= 4.0 * best {
            return None;
        }
        let reach = d2.sqrt() - best.sqrt();
        let (kn, laps) = self.knot(k);
        let s_k = kn.s + laps * self.length;
        // Margin for the arc-length table's round-off.
        let target = s_k + reach - 1e-9 * (1.0 + s_k.abs());
        // `j`: the last knot at or before `target`, so s_j ≤ target; knots
        // up to j − 1 have their whole bracket before `target`.
        let j = self.knot_index_unwrapped(target);
        let m = j.min(b);
        (m > k + 2).then_some(m)
    }

    fn knot_index_unwrapped(&self, s: f64) -> i64 {
        let n = self.n_intervals() as i64;
        let (laps, sw) = if self.closed {
            let l = (s / self.length).floor();
            (l, s - l * self.length)
        } else {
            (0.0, s.clamp(0.0, self.length))
        };
        let j = self.knot_partition(sw).saturating_sub(1) as i64;
        j.min(n) + (laps as i64) * n
    }

    fn project_spline(&self, x: f64, y: f64, s_hint: Option<f64>) -> f64 {
        let n = self.n_intervals() as i64;
        let global = |this: &Self| {
            let (a, b) = if this.closed { (0, n - 1) } else { (0, n) };
            this.search_range(a, b, a, x, y).map_or(0.0, |c| c.s)
        };
        let Some(h) = s_hint else {
            return global(self);
        };
        let h = if self.closed {
            self.wrap_s(h)
        } else {
            h.clamp(0.0, self.length)
        };
        let start = self.knot_index_unwrapped(h);
        let mut w = self.window;
        loop {
            if self.closed && 2.0 * w >= self.length {
                return global(self);
            }
            let mut a = self.knot_index_unwrapped(h - w);
            let mut b = self.knot_index_unwrapped(h + w) + 1;
            if !self.closed {
                a = a.max(0);
                b = b.min(n);
                if a == 0 && b == n {
                    return global(self);
                }
            }
            let Some(c) = self.search_range(a, b, start, x, y) else {
                return global(self);
            };
            let at_edge =
                (c.k == a && (self.closed || a > 0)) || (c.k == b && (self.closed || b < n));
            if !at_edge {
                return c.s;
            }
            w *= 2.0;
        }
    }
}

/// Index in `0..n` where `x` would be if `n` items were evenly spread over
/// `[0, total]` (a starting guess for [`partition_from`]; 0 when `x` or
/// `total` is unusable).
fn even_guess(x: f64, total: f64, n: usize) -> usize {
    if n < 2 || !(x.is_finite() && total > 0.0) {
        return 0;
    }
    ((x / total) * (n - 1) as f64).clamp(0.0, (n - 1) as f64) as usize
}

/// `v.partition_point(pred)` for a predicate true on a prefix of `v`,
/// found by galloping out from `guess` (an index near the answer): a few
/// probes instead of a binary search over all of `v`, which misses the cache
/// on long paths. Same result for any `guess`.
fn partition_from<T>(v: &[T], guess: usize, pred: impl Fn(&T) -> bool) -> usize {
    let n = v.len();
    if n == 0 {
        return 0;
    }
    let guess = guess.min(n - 1);
    let mut step = 1;
    if pred(&v[guess]) {
        // The answer is in (guess, n].
        let mut lo = guess + 1;
        loop {
            let p = lo + step - 1;
            if p >= n {
                return lo + v[lo..].partition_point(&pred);
            }
            if !pred(&v[p]) {
                return lo + v[lo..p].partition_point(&pred);
            }
            lo = p + 1;
            step *= 2;
        }
    }
    // The answer is in [0, guess].
    let mut hi = guess;
    loop {
        if hi < step {
            return v[..hi].partition_point(&pred);
        }
        let p = hi - step;
        if pred(&v[p]) {
            return p + 1 + v[p + 1..hi].partition_point(&pred);
        }
        hi = p;
        step *= 2;
    }
}

/// Thomas algorithm for a tridiagonal system of size `k` (in place, result in `rhs`).
fn thomas(
    k: usize,
    sub: &[f64],
    diag: &mut [f64],
    sup: &[f64],
    rhs: &mut [f64],
) -> Result<(), VehicleError> {
    for i in 1..k {
        if diag[i - 1] == 0.0 {
            return Err(geom("spline system is singular"));
        }
        let w = sub[i] / diag[i - 1];
        diag[i] -= w * sup[i - 1];
        rhs[i] -= w * rhs[i - 1];
    }
    if diag[k - 1] == 0.0 {
        return Err(geom("spline system is singular"));
    }
    rhs[k - 1] /= diag[k - 1];
    for i in (0..k - 1).rev() {
        rhs[i] = (rhs[i] - sup[i] * rhs[i + 1]) / diag[i];
    }
    Ok(())
}

/// Cyclic tridiagonal solve (Sherman–Morrison), `n >= 3`. Row `i`:
/// `sub(i) x_{i-1} + diag_i x_i + sup(i) x_{i+1} = rhs_i` with indices mod n.
#[allow(clippy::too_many_arguments)]
fn solve_cyclic(
    n: usize,
    sub: impl Fn(usize) -> f64,
    sup: impl Fn(usize) -> f64,
    diag: &mut [f64],
    rhs: &mut [f64],
    work_sub: &mut [f64],
    u: &mut [f64],
    out: &mut [f64],
) -> Result<(), VehicleError> {
    let alpha = sub(0); // corner (0, n-1)
    let beta = sup(n - 1); // corner (n-1, 0)
    let gamma = -diag[0];
    // Modified diagonal.
    diag[0] -= gamma;
    diag[n - 1] -= alpha * beta / gamma;
    // Copy sub/sup into arrays (work_sub holds sub, out temporarily holds sup).
    for i in 0..n {
        work_sub[i] = if i == 0 { 0.0 } else { sub(i) };
        out[i] = if i == n - 1 { 0.0 } else { sup(i) };
    }
    // Solve A' z = u with u = (gamma, 0, ..., alpha); then A' y = rhs.
    u.fill(0.0);
    u[0] = gamma;
    u[n - 1] = alpha;
    // Thomas with shared factorisation applied to both right-hand sides.
    for i in 1..n {
        if diag[i - 1] == 0.0 {
            return Err(geom("periodic spline system is singular"));
        }
        let w = work_sub[i] / diag[i - 1];
        diag[i] -= w * out[i - 1];
        rhs[i] -= w * rhs[i - 1];
        u[i] -= w * u[i - 1];
    }
    if diag[n - 1] == 0.0 {
        return Err(geom("periodic spline system is singular"));
    }
    rhs[n - 1] /= diag[n - 1];
    u[n - 1] /= diag[n - 1];
    for i in (0..n - 1).rev() {
        rhs[i] = (rhs[i] - out[i] * rhs[i + 1]) / diag[i];
        u[i] = (u[i] - out[i] * u[i + 1]) / diag[i];
    }
    // v = (1, 0, ..., beta/gamma)
    let vy = rhs[0] + beta / gamma * rhs[n - 1];
    let vz = u[0] + beta / gamma * u[n - 1];
    let denom = 1.0 + vz;
    if denom == 0.0 {
        return Err(geom("periodic spline system is singular"));
    }
    let f = vy / denom;
    for i in 0..n {
        out[i] = rhs[i] - f * u[i];
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_range() {
        use std::f64::consts::PI;
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
        assert!((wrap_angle(0.1 + 4.0 * PI) - 0.1).abs() < 1e-12);
    }

    /// The galloping search from the evenly-spaced guess finds the same
    /// knot as a binary search over the whole table, on paths whose knots
    /// are far from evenly spaced too, and at the knots themselves.
    #[test]
    fn knot_partition_equals_a_binary_search() {
        // Waypoint gaps from 1 mm to 20 m: the guess is off by hundreds of knots.
        let mut uneven = vec![[0.0, 0.0]];
        let mut x = 0.0;
        for i in 0..60 {
            x += if i % 7 == 0 {
                20.0
            } else {
                0.001 * (1 + i % 5) as f64
            };
            uneven.push([x, (0.3 * i as f64).sin()]);
        }
        let circle: Vec<[f64; 2]> = (0..40)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 40.0;
                [3.0 * a.cos(), 3.0 * a.sin()]
            })
            .collect();
        let paths = [
            Path::from_waypoints(&uneven, false),
            Path::from_waypoints(&circle, true),
            Path::from_fn(|t| [t, 0.5 * (t / 3.0).sin()], 0.0, 120.0, 600, false),
        ];
        for p in paths {
            let p = p.unwrap_or_else(|e| panic!("{e}"));
            let mut queries: Vec<f64> = p.table.iter().map(|k| k.s).collect();
            let len = p.length();
            queries.extend((0..=2000).map(|i| -1.0 + (len + 2.0) * i as f64 / 2000.0));
            queries.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, len]);
            for &s in &queries {
                let want = p.table.partition_point(|k| k.s <= s);
                assert_eq!(p.knot_partition(s), want, "s = {s}");
            }
            // Any guess, on the segments' parameters too (`locate_t`).
            let ts: Vec<f64> = p.segs.iter().map(|g| g.t0).collect();
            for (i, &s) in queries.iter().enumerate() {
                let t = s / len * p.t_total;
                let want = p.segs.partition_point(|g| g.t0 <= t);
                for guess in [0, i % ts.len(), ts.len() - 1, usize::MAX] {
                    assert_eq!(partition_from(&p.segs, guess, |g| g.t0 <= t), want);
                }
            }
        }
    }

    /// The knot scan without [`Path::skip_to`]'s pruning (as it was).
    fn search_range_unpruned(p: &Path, a: i64, b: i64, x: f64, y: f64) -> Option<Cand> {
        let n = p.n_intervals() as i64;
        let full_closed = p.closed && b - a + 1 >= n;
        let d2 = |k: i64| {
            if (k < a || k > b) && !full_closed {
                f64::INFINITY
            } else {
                p.knot_d2(k, x, y)
            }
        };
        let mut best: Option<Cand> = None;
        for k in a..=b {
            if d2(k) <= d2(k - 1) && d2(k) <= d2(k + 1) {
                let c = p.refine(k, x, y);
                if best.is_none_or(|bc| c.d2 < bc.d2) {
                    best = Some(c);
                }
            }
        }
        best
    }

    /// The pruned scan finds the same candidate, bit for bit, as the full
    /// scan: over whole paths and windows, for points near and far, on an
    /// open S-road, a closed figure-eight (the branches cross) and a hairpin.
    #[test]
    fn pruned_knot_scan_finds_the_same_candidate() {
        let eight: Vec<[f64; 2]> = (0..80)
            .map(|i| {
                let t = i as f64 * std::f64::consts::TAU / 80.0;
                [6.0 * t.sin(), 3.0 * (2.0 * t).sin()]
            })
            .collect();
        let mut hairpin: Vec<[f64; 2]> = (0..20).map(|i| [i as f64 * 0.5, 0.0]).collect();
        hairpin.extend((0..=20).map(|i| {
            let a = -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * i as f64 / 20.0;
            [10.0 + 1.2 * a.cos(), 1.2 + 1.2 * a.sin()]
        }));
        hairpin.extend((0..20).map(|i| [9.5 - i as f64 * 0.5, 2.4]));
        let paths = [
            Path::from_fn(|t| [t, 2.0 * (t / 4.0).sin()], 0.0, 80.0, 300, false),
            Path::from_waypoints(&eight, true),
            Path::from_waypoints(&hairpin, false),
        ];
        for p in paths {
            let p = p.unwrap_or_else(|e| panic!("{e}"));
            let n = p.n_intervals() as i64;
            let whole = if p.closed { (0, n - 1) } else { (0, n) };
            // A deterministic cloud around the path: 0 to 4 m off it.
            for i in 0..400 {
                let q = p.sample(p.length() * ((i as f64 * 0.618_034) % 1.0));
                let off = 4.0 * ((i as f64 * 0.414_213) % 1.0) - 2.0;
                let (x, y) = (q.x - off * q.heading.sin(), q.y + off * q.heading.cos());
                let hint = p.knot_index_unwrapped(q.s);
                for (a, b) in [whole, (hint - 160, hint + 160), (hint - 20, hint + 300)] {
                    let (a, b) = if p.closed {
                        (a, b)
                    } else {
                        (a.max(0), b.min(n))
                    };
                    let got = p.search_range(a, b, hint, x, y).map(|c| (c.d2, c.s, c.k));
                    let from_a = p.search_range(a, b, a, x, y).map(|c| (c.d2, c.s, c.k));
                    assert_eq!(from_a, got);
                    let want = search_range_unpruned(&p, a, b, x, y).map(|c| (c.d2, c.s, c.k));
                    assert_eq!(got, want, "point ({x}, {y}), knots {a}..={b}");
                }
            }
        }
    }

    /// `seg_tau_of_s` inverts the arc length to round-off although its
    /// Newton iteration stops after the first step below 1e-8 of the
    /// interval (no verifying pass): the arc length of the τ it returns,
    /// by the independent route `s_of_t` (table knot + quadrature), is `s`.
    #[test]
    fn seg_tau_of_s_inverts_the_arc_length_to_round_off() {
        let p = Path::from_fn(|t| [t, 2.0 * (t / 2.0).sin()], 0.0, 60.0, 120, false)
            .unwrap_or_else(|e| panic!("{e}"));
        let len = p.length();
        let mut worst: f64 = 0.0;
        for i in 0..=5000 {
            let s = len * i as f64 / 5000.0;
            let (seg, tau) = p.seg_tau_of_s(s);
            let back = p.s_of_t(p.segs[seg].t0 + tau);
            worst = worst.max((back - s).abs());
        }
        assert!(worst <= 1e-13 * len, "worst arc-length error {worst} m");
    }

    #[test]
    fn periodic_spline_through_square_is_symmetric() {
        let p = Path::from_waypoints(&[[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]], true)
            .unwrap_or_else(|e| panic!("{e}"));
        // Interpolates the points and is ccw.
        let q = p.sample(p.length() / 4.0);
        assert!((q.x).abs() < 1e-9 && (q.y - 1.0).abs() < 1e-9);
        assert!(p.sample(0.3).curvature > 0.0);
    }
}
