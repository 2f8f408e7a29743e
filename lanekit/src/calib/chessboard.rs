//! Chessboard inner-corner detection on grey images, with sub-pixel refinement.
//!
//! Coordinates: pixels, `u` to the right, `v` down, pixel centres at integer
//! coordinates (the top-left pixel's centre is `[0.0, 0.0]`), as OpenCV.
//!
//! Input: an 8-bit grey image. For parity with OpenCV's
//! `cvtColor(COLOR_BGR2GRAY)` convert colour photos with
//! [`crate::color::to_gray`] (the `image` crate's `to_luma8` uses Rec. 709
//! weights, not OpenCV's Rec. 601): on the Udacity photos the corners then
//! agree with OpenCV 5.1 to 0.008 px (max) / 0.001 px (mean), against 0.04 /
//! 0.006 px with `to_luma8`.
//!
//! # Choice: written here, not taken from a crate
//!
//! The maintained crate evaluated was `calib-targets` 0.16.1 (MIT OR
//! Apache-2.0, with `calib-targets-chessboard` on top of the ChESS corner
//! detector). It was not used: its image front end (`chess-corners`) enables
//! the `image` crate's default features, pulling about 177 packages into the
//! build (AV1/AVIF encoders, EXR, TIFF, ...) plus the ChArUco, ArUco,
//! puzzle-board and printing crates that lanekit does not need; and it could
//! not be evaluated on these photos within the time box. The classical
//! detector below needs only `image`, is deterministic, and is tested against
//! OpenCV 5.1 on the Udacity `camera_cal` photos (`tests/chessboard.rs`).
//!
//! # Method
//!
//! 1. Saddle response: the negative Hessian determinant `Ixy² − Ixx·Iyy` of
//!    the Gaussian-smoothed image (σ = [`ChessboardConfig::sigma`]), positive
//!    at X-junctions, near zero on straight edges, negative on blobs;
//!    non-maximum suppression in a `(2·nms_radius+1)²` window, candidates
//!    below [`ChessboardConfig::response_fraction`] of the strongest dropped,
//!    a quadratic fit of the response for the sub-pixel start.
//! 2. Each candidate must look like a chessboard corner: on a circle of
//!    radius [`ChessboardConfig::ring_radius`] around it the intensity,
//!    thresholded at the mid-level, changes exactly four times, with opposite
//!    sectors of the same colour and a contrast of at least
//!    [`ChessboardConfig::min_contrast`] grey levels.
//! 3. Grid growth from a seed (candidates in decreasing response order): the
//!    nearest neighbour and the nearest non-collinear neighbour give the two
//!    grid directions; every empty grid cell next to the grown grid is
//!    predicted by linear extrapolation along its row or column (which
//!    follows perspective and lens distortion locally) and filled with the
//!    nearest unused candidate within [`ChessboardConfig::match_tolerance`]
//!    of the local step.
//! 4. Incomplete outer rows or columns are pruned while the grid is larger
//!    than the pattern (false corners on the paper's edge next to the
//!    board); a complete line beyond the pattern means a larger board and
//!    rejects the seed. The grid must then be complete and exactly `pattern` (in either
//!    orientation), and at least half of every outer square (half a step
//!    beyond every outer corner) must lie inside the image; otherwise the
//!    next seed is tried, and after all, the image is rejected: `Ok(None)`
//!    for a board cut off by the image border or no board, an error naming
//!    both sizes for a whole board of another size; never a mis-detection.
//! 5. The corners are ordered (see [`find_chessboard_corners`]) and refined
//!    by [`corner_subpix`], the gradient-orthogonality iteration of
//!    `cv2.cornerSubPix`.

use image::GrayImage;

use crate::LaneError;

/// Most inner corners along one side of a board ([`ChessboardConfig::pattern`]).
pub const MAX_PATTERN_SIDE: usize = 1000;

/// Detector configuration. All lengths in pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct ChessboardConfig {
    /// Number of inner corners `(columns, rows)`, e.g. `(9, 6)` for a board
    /// of 10 × 7 squares. Each in `2..=`[`MAX_PATTERN_SIDE`].
    pub pattern: (usize, usize),
    /// Half size of the sub-pixel refinement window, px (the window is
    /// `2·subpix_window + 1` pixels wide; OpenCV's `winSize`). At least 1.
    pub subpix_window: u32,
    /// Maximum number of sub-pixel iterations (at least 1).
    pub max_iter: usize,
    /// Sub-pixel stopping threshold: the iteration stops when a corner moves
    /// less than `eps` px in one step (non-negative, finite).
    pub eps: f64,
    /// Standard deviation of the Gaussian smoothing before the saddle
    /// response, px (in `[0.5, 10]`).
    pub sigma: f64,
    /// Non-maximum suppression half window, px (at least 1).
    pub nms_radius: u32,
    /// Radius of the circle sampled by the chessboard-corner test, px (at least 2).
    pub ring_radius: f64,
    /// Minimum grey-level contrast (max − min on the test circle), 0–255.
    pub min_contrast: f64,
    /// Relative saddle-response threshold: candidates below this fraction of
    /// the image's strongest response are dropped (in `[0, 1)`).
    pub response_fraction: f64,
    /// Grid-growth matching tolerance, as a fraction of the local grid step
    /// (in `(0, 0.5]`).
    pub match_tolerance: f64,
    /// Maximum number of seeds tried before the image is rejected (at least 1).
    pub max_seeds: usize,
    /// At most this many candidates (the strongest) enter grid growth, which
    /// bounds the work on textured images (at least `pattern.0 · pattern.1`).
    pub max_candidates: usize,
}

impl Default for ChessboardConfig {
    fn default() -> Self {
        Self {
            pattern: (9, 6),
            subpix_window: 5,
            max_iter: 30,
            eps: 1e-3,
            sigma: 1.5,
            nms_radius: 4,
            ring_radius: 5.0,
            min_contrast: 30.0,
            response_fraction: 0.01,
            match_tolerance: 0.3,
            max_seeds: 60,
            max_candidates: 1000,
        }
    }
}

impl ChessboardConfig {
    /// Checks every field against the rule in its documentation.
    pub fn validate(&self) -> Result<(), LaneError> {
        let bad = |m: &str| Err(LaneError::InvalidConfig(format!("ChessboardConfig: {m}")));
        let side = 2..=MAX_PATTERN_SIDE;
        if !(side.contains(&self.pattern.0) && side.contains(&self.pattern.1)) {
            return Err(LaneError::Calibration(format!(
                "chessboard pattern {}x{} inner corners: each side must be in 2..={MAX_PATTERN_SIDE} (MAX_PATTERN_SIDE)",
                self.pattern.0, self.pattern.1
            )));
        }
        if self.subpix_window < 1 {
            return bad("subpix_window must be at least 1");
        }
        if self.max_iter < 1 {
            return bad("max_iter must be at least 1");
        }
        if !(self.eps.is_finite() && self.eps >= 0.0) {
            return bad("eps must be finite and non-negative");
        }
        if !(self.sigma.is_finite() && (0.5..=10.0).contains(&self.sigma)) {
            return bad("sigma must be in [0.5, 10]");
        }
        if self.nms_radius < 1 {
            return bad("nms_radius must be at least 1");
        }
        if !(self.ring_radius.is_finite() && self.ring_radius >= 2.0) {
            return bad("ring_radius must be at least 2");
        }
        if !(self.min_contrast.is_finite() && self.min_contrast >= 0.0) {
            return bad("min_contrast must be finite and non-negative");
        }
        if !(self.response_fraction.is_finite() && (0.0..1.0).contains(&self.response_fraction)) {
            return bad("response_fraction must be in [0, 1)");
        }
        if !(self.match_tolerance.is_finite()
            && self.match_tolerance > 0.0
            && self.match_tolerance <= 0.5)
        {
            return bad("match_tolerance must be in (0, 0.5]");
        }
        if self.max_seeds < 1 {
            return bad("max_seeds must be at least 1");
        }
        if self.max_candidates < self.pattern.0.saturating_mul(self.pattern.1) {
            return bad("max_candidates must be at least pattern.0 * pattern.1");
        }
        Ok(())
    }
}

/// Finds the inner corners of a `cfg.pattern` chessboard in a grey image.
///
/// Returns `Ok(Some(corners))` with `pattern.0 × pattern.1` corners `[u, v]`
/// (pixels, centres at integer coordinates, refined by [`corner_subpix`]) in
/// row-major order: `pattern.1` rows of `pattern.0` corners each, the first
/// row along the board's longer side when `pattern.0 > pattern.1`. The
/// labelling is consistent across views: the row direction (corner 0 → 1)
/// and the column direction (corner 0 → `pattern.0`) form a clockwise pair
/// on the image (`u` right, `v` down: their cross product is positive, as
/// `u` × `v`), and of the two labellings left by the board's 180° symmetry
/// the one whose mean row direction (over all rows, first to last corner)
/// has a positive `u` component (if zero, a positive `v` component) is used.
/// On all 17 Udacity `camera_cal` views that OpenCV 5.1 finds, this is
/// exactly `cv2.findChessboardCorners`' order (tested); in general OpenCV's
/// order may be this one or its reversal.
///
/// Returns `Ok(None)` when no complete board of that size is visible: no
/// board, or a board cut off by the image border.
///
/// # Errors
/// [`LaneError::BadImage`] for an empty image; [`LaneError::Calibration`] for
/// a pattern with fewer than 2 corners along a side, or when no board of
/// `pattern` is found but a complete board (at least 3 × 3 inner corners,
/// wholly inside the image) of another size is (the message gives both sizes);
/// [`LaneError::InvalidConfig`] for other bad configuration fields.
pub fn find_chessboard_corners(
    gray: &GrayImage,
    cfg: &ChessboardConfig,
) -> Result<Option<Vec<[f64; 2]>>, LaneError> {
    cfg.validate()?;
    let (w, h) = gray.dimensions();
    if w == 0 || h == 0 {
        return Err(LaneError::BadImage(
            "find_chessboard_corners: empty image".into(),
        ));
    }
    // About 20 bytes of working memory per pixel: bounded like a decoded file.
    crate::io::ImageLimits::default()
        .check(w, h)
        .map_err(|m| LaneError::BadImage(format!("find_chessboard_corners: {m}")))?;
    let (w, h) = (w as usize, h as usize);
    let raw: Vec<f32> = gray.as_raw().iter().map(|&p| f32::from(p)).collect();
    let img = Plane { w, h, data: raw };
    let smooth = gaussian_smooth(&img, cfg.sigma);
    let cands = candidates(&img, &smooth, cfg);
    let pts: Vec<[f64; 2]> = cands.iter().take(cfg.max_candidates).map(|c| c.p).collect();
    let max_cells = cfg
        .pattern
        .0
        .saturating_mul(cfg.pattern.1)
        .saturating_mul(3);
    let mut other: Option<(usize, usize)> = None;
    for seed in 0..pts.len().min(cfg.max_seeds) {
        let Some(grid) = grow_grid(&pts, seed, cfg.match_tolerance, max_cells) else {
            continue;
        };
        if let Some(mut ordered) = accept_grid(&grid, &pts, cfg.pattern, w, h) {
            corner_subpix(gray, &mut ordered, cfg.subpix_window, cfg.max_iter, cfg.eps)?;
            return Ok(Some(ordered));
        }
        if other.is_none() {
            other = complete_other_size(&grid, &pts, cfg.pattern, w, h);
        }
    }
    match other {
        Some((a, b)) => Err(LaneError::Calibration(format!(
            "wrong pattern size: looked for {}x{} inner corners, but a complete board of \
             {a}x{b} inner corners is visible",
            cfg.pattern.0, cfg.pattern.1
        ))),
        None => Ok(None),
    }
}

/// `Some((long, short))` when the grown grid is a complete rectangle of at
/// least 3 × 3 corners, of another size than `pattern`, with its outer
/// squares at least half inside the image: a whole board of another size.
fn complete_other_size(
    grid: &Grid,
    pts: &[[f64; 2]],
    pattern: (usize, usize),
    w: usize,
    h: usize,
) -> Option<(usize, usize)> {
    let imin = grid.keys().map(|k| k.0).min()?;
    let imax = grid.keys().map(|k| k.0).max()?;
    let jmin = grid.keys().map(|k| k.1).min()?;
    let jmax = grid.keys().map(|k| k.1).max()?;
    let gw = (imax - imin + 1) as usize;
    let gh = (jmax - jmin + 1) as usize;
    let (long, short) = (gw.max(gh), gw.min(gh));
    if grid.len() != gw * gh
        || short < 3
        || (long, short) == (pattern.0.max(pattern.1), pattern.0.min(pattern.1))
    {
        return None;
    }
    let m: Vec<Vec<[f64; 2]>> = (0..gh)
        .map(|j| {
            (0..gw)
                .map(|i| pts[grid[&(imin + i as i64, jmin + j as i64)]])
                .collect()
        })
        .collect();
    outer_inside(&m, w, h).then_some((long, short))
}

/// Whether at least half of every outer square (half a step beyond every
/// outer corner) lies inside the `w × h` image; `m` is rows × columns, each
/// at least 2.
fn outer_inside(m: &[Vec<[f64; 2]>], w: usize, h: usize) -> bool {
    let rows = m.len();
    let cols = m.first().map_or(0, |r| r.len());
    if rows < 2 || cols < 2 {
        return false;
    }
    let inside = |p: [f64; 2]| {
        p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= (w - 1) as f64 && p[1] <= (h - 1) as f64
    };
    // Half a step beyond `a`, away from its inner neighbour `b`.
    let beyond = |a: [f64; 2], b: [f64; 2]| [1.5 * a[0] - 0.5 * b[0], 1.5 * a[1] - 0.5 * b[1]];
    for row in m {
        if !inside(beyond(row[0], row[1])) || !inside(beyond(row[cols - 1], row[cols - 2])) {
            return false;
        }
    }
    let columns = m[0]
        .iter()
        .zip(&m[1])
        .zip(m[rows - 1].iter().zip(&m[rows - 2]));
    for ((&a, &b), (&y, &z)) in columns {
        if !inside(beyond(a, b)) || !inside(beyond(y, z)) {
            return false;
        }
    }
    true
}

/// Refines corner positions in place to sub-pixel accuracy, as
/// `cv2.cornerSubPix(gray, corners, (half_window, half_window), (-1, -1),
/// (EPS | COUNT, max_iter, eps))`.
///
/// For each corner `q` the iteration solves, over the `(2·half_window+1)²`
/// window around the current estimate (bilinear samples, Gaussian weights
/// `exp(−(x/half_window)² − (y/half_window)²)`), the least-squares condition
/// that every image gradient `g(p)` is orthogonal to `p − q`; it stops after
/// `max_iter` steps or when a step is shorter than `eps` px. A corner that
/// would leave the image or move farther than `half_window` from its start
/// keeps its starting position (as OpenCV). Pixels, centres at integer
/// coordinates.
///
/// # Errors
/// [`LaneError::BadImage`] for an empty image; [`LaneError::InvalidConfig`]
/// for `half_window == 0`, `max_iter == 0`, a negative or non-finite `eps`,
/// or a non-finite corner.
pub fn corner_subpix(
    gray: &GrayImage,
    corners: &mut [[f64; 2]],
    half_window: u32,
    max_iter: usize,
    eps: f64,
) -> Result<(), LaneError> {
    let (w, h) = gray.dimensions();
    if w == 0 || h == 0 {
        return Err(LaneError::BadImage("corner_subpix: empty image".into()));
    }
    if half_window == 0 || max_iter == 0 || !(eps.is_finite() && eps >= 0.0) {
        return Err(LaneError::InvalidConfig(
            "corner_subpix: half_window and max_iter must be at least 1, eps finite and >= 0"
                .into(),
        ));
    }
    if corners
        .iter()
        .any(|c| !(c[0].is_finite() && c[1].is_finite()))
    {
        return Err(LaneError::InvalidConfig(
            "corner_subpix: non-finite corner".into(),
        ));
    }
    let img = Plane {
        w: w as usize,
        h: h as usize,
        data: gray.as_raw().iter().map(|&p| f32::from(p)).collect(),
    };
    let win = half_window as i64;
    let side = (2 * win + 1) as usize;
    let mut mask = vec![0.0f64; side * side];
    for i in 0..side {
        let y = (i as f64 - win as f64) / win as f64;
        for j in 0..side {
            let x = (j as f64 - win as f64) / win as f64;
            mask[i * side + j] = (-y * y).exp() * (-x * x).exp();
        }
    }
    // Patch of (side+2)^2 bilinear samples around the current estimate.
    let ps = side + 2;
    let mut patch = vec![0.0f64; ps * ps];
    for c in corners.iter_mut() {
        let start = *c;
        let mut cur = start;
        for _ in 0..max_iter {
            for (pi, row) in patch.chunks_mut(ps).enumerate() {
                let y = cur[1] + pi as f64 - (win + 1) as f64;
                for (pj, v) in row.iter_mut().enumerate() {
                    let x = cur[0] + pj as f64 - (win + 1) as f64;
                    *v = img.bilinear_clamped(x, y);
                }
            }
            let (mut a, mut b, mut cc, mut bb1, mut bb2) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for i in 0..side {
                let py = i as f64 - win as f64;
                for j in 0..side {
                    let px = j as f64 - win as f64;
                    let k = (i + 1) * ps + (j + 1);
                    let gx = patch[k + 1] - patch[k - 1];
                    let gy = patch[k + ps] - patch[k - ps];
                    let m = mask[i * side + j];
                    let gxx = gx * gx * m;
                    let gxy = gx * gy * m;
                    let gyy = gy * gy * m;
                    a += gxx;
                    b += gxy;
                    cc += gyy;
                    bb1 += gxx * px + gxy * py;
                    bb2 += gxy * px + gyy * py;
                }
            }
            let det = a * cc - b * b;
            if det.abs() <= f64::EPSILON * (a * cc).abs().max(1e-300) {
                break;
            }
            let dx = (cc * bb1 - b * bb2) / det;
            let dy = (a * bb2 - b * bb1) / det;
            let next = [cur[0] + dx, cur[1] + dy];
            let step2 = dx * dx + dy * dy;
            cur = next;
            if cur[0] < 0.0
                || cur[1] < 0.0
                || cur[0] >= img.w as f64
                || cur[1] >= img.h as f64
                || step2 <= eps * eps
            {
                break;
            }
        }
        let moved =
            (cur[0] - start[0]).abs() > win as f64 || (cur[1] - start[1]).abs() > win as f64;
        let outside =
            cur[0] < 0.0 || cur[1] < 0.0 || cur[0] >= img.w as f64 || cur[1] >= img.h as f64;
        if !moved && !outside && cur[0].is_finite() && cur[1].is_finite() {
            *c = cur;
        }
    }
    Ok(())
}

/// A single-channel floating-point image, row-major.
struct Plane {
    w: usize,
    h: usize,
    data: Vec<f32>,
}

impl Plane {
    fn at(&self, x: usize, y: usize) -> f64 {
        f64::from(self.data[y * self.w + x])
    }

    /// Bilinear sample with the border replicated.
    fn bilinear_clamped(&self, x: f64, y: f64) -> f64 {
        let xm = (self.w - 1) as f64;
        let ym = (self.h - 1) as f64;
        let x = x.clamp(0.0, xm);
        let y = y.clamp(0.0, ym);
        let x0 = x.floor();
        let y0 = y.floor();
        let fx = x - x0;
        let fy = y - y0;
        let (x0, y0) = (x0 as usize, y0 as usize);
        let x1 = (x0 + 1).min(self.w - 1);
        let y1 = (y0 + 1).min(self.h - 1);
        let top = self.at(x0, y0) * (1.0 - fx) + self.at(x1, y0) * fx;
        let bot = self.at(x0, y1) * (1.0 - fx) + self.at(x1, y1) * fx;
        top * (1.0 - fy) + bot * fy
    }
}

/// Separable Gaussian smoothing, border replicated.
fn gaussian_smooth(img: &Plane, sigma: f64) -> Plane {
    let r = (3.0 * sigma).ceil() as i64;
    let mut k: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f64 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= s);
    let (w, h) = (img.w as i64, img.h as i64);
    let mut tmp = vec![0.0f32; img.data.len()];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (i, kv) in k.iter().enumerate() {
                let xx = (x + i as i64 - r).clamp(0, w - 1);
                acc += kv * img.at(xx as usize, y as usize);
            }
            tmp[(y * w + x) as usize] = acc as f32;
        }
    }
    let mut out = vec![0.0f32; img.data.len()];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (i, kv) in k.iter().enumerate() {
                let yy = (y + i as i64 - r).clamp(0, h - 1);
                acc += kv * f64::from(tmp[(yy * w + x) as usize]);
            }
            out[(y * w + x) as usize] = acc as f32;
        }
    }
    Plane {
        w: img.w,
        h: img.h,
        data: out,
    }
}

/// A corner candidate: position (px) and saddle response.
struct Candidate {
    p: [f64; 2],
    score: f64,
}

/// Saddle-response maxima that pass the chessboard-corner ring test, in
/// decreasing response order (ties by position, so deterministic).
fn candidates(raw: &Plane, smooth: &Plane, cfg: &ChessboardConfig) -> Vec<Candidate> {
    let (w, h) = (smooth.w, smooth.h);
    let mut resp = vec![0.0f64; w * h];
    let mut max_r = 0.0f64;
    if w < 3 || h < 3 {
        return Vec::new();
    }
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let c = smooth.at(x, y);
            let ixx = smooth.at(x + 1, y) - 2.0 * c + smooth.at(x - 1, y);
            let iyy = smooth.at(x, y + 1) - 2.0 * c + smooth.at(x, y - 1);
            let ixy = 0.25
                * (smooth.at(x + 1, y + 1) - smooth.at(x + 1, y - 1) - smooth.at(x - 1, y + 1)
                    + smooth.at(x - 1, y - 1));
            let s = ixy * ixy - ixx * iyy;
            resp[y * w + x] = s;
            max_r = max_r.max(s);
        }
    }
    if max_r <= 0.0 {
        return Vec::new();
    }
    let thr = cfg.response_fraction * max_r;
    let nr = cfg.nms_radius as usize;
    let margin = (cfg.ring_radius.ceil() as usize + 2).max(nr);
    let mut out = Vec::new();
    if w <= 2 * margin || h <= 2 * margin {
        return out;
    }
    for y in margin..h - margin {
        for x in margin..w - margin {
            let s = resp[y * w + x];
            if s <= thr {
                continue;
            }
            let mut is_max = true;
            'nms: for yy in y - nr..=(y + nr).min(h - 1) {
                for xx in x - nr..=(x + nr).min(w - 1) {
                    let o = resp[yy * w + xx];
                    // Strict maximum; ties resolved towards the first in raster order.
                    if o > s || (o == s && (yy, xx) < (y, x)) {
                        is_max = false;
                        break 'nms;
                    }
                }
            }
            if !is_max {
                continue;
            }
            // Quadratic sub-pixel peak of the response.
            let fx =
                |dx: i64, dy: i64| resp[((y as i64 + dy) as usize) * w + (x as i64 + dx) as usize];
            let dxx = fx(1, 0) - 2.0 * s + fx(-1, 0);
            let dyy = fx(0, 1) - 2.0 * s + fx(0, -1);
            let ox = if dxx < 0.0 {
                (0.5 * (fx(-1, 0) - fx(1, 0)) / dxx).clamp(-0.5, 0.5)
            } else {
                0.0
            };
            let oy = if dyy < 0.0 {
                (0.5 * (fx(0, -1) - fx(0, 1)) / dyy).clamp(-0.5, 0.5)
            } else {
                0.0
            };
            let p = [x as f64 + ox, y as f64 + oy];
            if ring_test(raw, p, cfg.ring_radius, cfg.min_contrast) {
                out.push(Candidate { p, score: s });
            }
        }
    }
    out.sort_by(|a, b| {
        b.score
            .total_cmp(&a.score)
            .then(a.p[1].total_cmp(&b.p[1]))
            .then(a.p[0].total_cmp(&b.p[0]))
    });
    out
}

/// The chessboard-corner test: exactly four dark/bright changes on a circle,
/// opposite sectors alike, enough contrast.
fn ring_test(img: &Plane, p: [f64; 2], r: f64, min_contrast: f64) -> bool {
    const N: usize = 32;
    let mut s = [0.0f64; N];
    for (k, v) in s.iter_mut().enumerate() {
        let a = k as f64 * std::f64::consts::TAU / N as f64;
        *v = img.bilinear_clamped(p[0] + r * a.cos(), p[1] + r * a.sin());
    }
    let (mn, mx) = s
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    if mx - mn < min_contrast {
        return false;
    }
    let mid = 0.5 * (mn + mx);
    let bits: Vec<bool> = s.iter().map(|&v| v > mid).collect();
    let changes = (0..N).filter(|&k| bits[k] != bits[(k + 1) % N]).count();
    if changes != 4 {
        return false;
    }
    let agree = (0..N / 2).filter(|&k| bits[k] == bits[k + N / 2]).count();
    agree * 4 >= N / 2 * 3
}

type Grid = std::collections::BTreeMap<(i64, i64), usize>;

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

/// Grows a grid of candidate indices from `seed`; `None` when the seed has
/// no two non-collinear neighbours.
/// Growth stops (and the seed is rejected) beyond `max_cells` cells.
fn grow_grid(pts: &[[f64; 2]], seed: usize, tol: f64, max_cells: usize) -> Option<Grid> {
    let s = pts[seed];
    let mut by_dist: Vec<(f64, usize)> = pts
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != seed)
        .map(|(i, p)| (norm(sub(*p, s)), i))
        .collect();
    by_dist.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let &(d1, n1) = by_dist.first()?;
    if d1 <= 0.0 {
        return None;
    }
    let v1 = sub(pts[n1], s);
    let &(_, n2) = by_dist.iter().skip(1).find(|&&(d, i)| {
        let v = sub(pts[i], s);
        let c = (v[0] * v1[0] + v[1] * v1[1]) / (d * d1);
        c.abs() < 0.5 && d < 2.5 * d1
    })?;
    let v2 = sub(pts[n2], s);
    let mut grid = Grid::new();
    let mut used = vec![false; pts.len()];
    grid.insert((0, 0), seed);
    used[seed] = true;
    grid.insert((1, 0), n1);
    used[n1] = true;
    grid.insert((0, 1), n2);
    used[n2] = true;
    let dirs = [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)];
    loop {
        let mut added = false;
        let cells: Vec<(i64, i64)> = grid.keys().copied().collect();
        for (i, j) in cells {
            for &(di, dj) in &dirs {
                let target = (i + di, j + dj);
                if grid.contains_key(&target) {
                    continue;
                }
                let p1 = pts[grid[&(i, j)]];
                let step = if let Some(&k2) = grid.get(&(i - di, j - dj)) {
                    sub(p1, pts[k2])
                } else {
                    // A lateral neighbour's step in the same direction.
                    let lat = [(dj, di), (-dj, -di)];
                    let mut st = None;
                    for &(li, lj) in &lat {
                        if let (Some(&a), Some(&b)) = (
                            grid.get(&(i + li, j + lj)),
                            grid.get(&(i + li + di, j + lj + dj)),
                        ) {
                            st = Some(sub(pts[b], pts[a]));
                            break;
                        }
                    }
                    match st {
                        Some(v) => v,
                        None => {
                            let base = if di != 0 { v1 } else { v2 };
                            let sg = (di + dj) as f64;
                            [base[0] * sg, base[1] * sg]
                        }
                    }
                };
                let pred = [p1[0] + step[0], p1[1] + step[1]];
                let radius = tol * norm(step);
                let mut best: Option<(f64, usize)> = None;
                for (k, p) in pts.iter().enumerate() {
                    if used[k] {
                        continue;
                    }
                    let d = norm(sub(*p, pred));
                    if d < radius && best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, k));
                    }
                }
                if let Some((_, k)) = best {
                    grid.insert(target, k);
                    used[k] = true;
                    added = true;
                }
            }
        }
        if grid.len() > max_cells {
            return None;
        }
        if !added {
            break;
        }
    }
    Some(grid)
}

/// Checks a grown grid against the pattern and orders its corners; `None`
/// when it is not a complete `pattern` board fully inside the image.
fn accept_grid(
    grid: &Grid,
    pts: &[[f64; 2]],
    pattern: (usize, usize),
    w: usize,
    h: usize,
) -> Option<Vec<[f64; 2]>> {
    let (cols, rows) = pattern;
    let (long, short) = (cols.max(rows) as i64, cols.min(rows) as i64);
    let mut grid = grid.clone();
    // Prune incomplete outer rows or columns (false corners just outside the
    // board, e.g. on the paper's edge) while the grid is larger than the
    // pattern; a complete outer line beyond the pattern means a larger board.
    loop {
        let imin = grid.keys().map(|k| k.0).min()?;
        let imax = grid.keys().map(|k| k.0).max()?;
        let jmin = grid.keys().map(|k| k.1).min()?;
        let jmax = grid.keys().map(|k| k.1).max()?;
        let gw = imax - imin + 1;
        let gh = jmax - jmin + 1;
        // Which dimension must shrink: the grid's longer side maps to the pattern's longer side.
        let (wlim, hlim) = if gw >= gh {
            (long, short)
        } else {
            (short, long)
        };
        let mut sides: Vec<(usize, bool, i64)> = Vec::new(); // (count, is_column, index)
        if gw > wlim {
            for i in [imin, imax] {
                sides.push((grid.keys().filter(|k| k.0 == i).count(), true, i));
            }
        }
        if gh > hlim {
            for j in [jmin, jmax] {
                sides.push((grid.keys().filter(|k| k.1 == j).count(), false, j));
            }
        }
        let Some(&(count, is_col, idx)) = sides.iter().min_by_key(|s| s.0) else {
            break;
        };
        let full = if is_col { gh } else { gw } as usize;
        if count >= full {
            return None;
        }
        grid.retain(|k, _| if is_col { k.0 != idx } else { k.1 != idx });
    }
    let imin = grid.keys().map(|k| k.0).min()?;
    let imax = grid.keys().map(|k| k.0).max()?;
    let jmin = grid.keys().map(|k| k.1).min()?;
    let jmax = grid.keys().map(|k| k.1).max()?;
    let gw = (imax - imin + 1) as usize;
    let gh = (jmax - jmin + 1) as usize;
    if grid.len() != gw * gh || gw * gh != cols.saturating_mul(rows) {
        return None;
    }
    let at = |i: usize, j: usize| -> [f64; 2] { pts[grid[&(imin + i as i64, jmin + j as i64)]] };
    // Cell (c, r) of the pattern → grid cell.
    let transpose = if gw == cols && gh == rows {
        false
    } else if gw == rows && gh == cols {
        true
    } else {
        return None;
    };
    let mut m: Vec<Vec<[f64; 2]>> = (0..rows)
        .map(|r| {
            (0..cols)
                .map(|c| if transpose { at(r, c) } else { at(c, r) })
                .collect()
        })
        .collect();
    // Handedness: row direction × column direction > 0 (u right, v down).
    let rd = sub(m[0][1], m[0][0]);
    let cd = sub(m[1][0], m[0][0]);
    if rd[0] * cd[1] - rd[1] * cd[0] < 0.0 {
        m.iter_mut().for_each(|row| row.reverse());
    }
    // 180° ambiguity: the mean row direction points right (then down); the
    // mean over all rows changes sign exactly under the 180° relabelling.
    let rdir = m.iter().fold([0.0, 0.0], |acc, row| {
        let d = sub(row[cols - 1], row[0]);
        [acc[0] + d[0], acc[1] + d[1]]
    });
    if rdir[0] < 0.0 || (rdir[0] == 0.0 && rdir[1] < 0.0) {
        m.reverse();
        m.iter_mut().for_each(|row| row.reverse());
    }
    if !outer_inside(&m, w, h) {
        return None;
    }
    Some(m.into_iter().flatten().collect())
}
