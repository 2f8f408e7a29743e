//! Intrinsic calibration from several views of a planar board.
//!
//! Algorithm:
//! 1. per view, the homography board plane `(X, Y)` (m) → pixel by the
//!    normalised DLT (Hartley normalisation of both point sets, SVD);
//! 2. Zhang's closed form with zero skew: the constraints `v₁₂ᵀ b = 0`,
//!    `(v₁₁ − v₂₂)ᵀ b = 0` on `B = K⁻ᵀ K⁻¹` (5 unknowns), solved by SVD on
//!    homographies pre-conditioned by the image size, then `K` from `B`; when
//!    that gives no real `K` (or a principal point outside the image), OpenCV's
//!    fallback: principal point at the image centre and only `fx`, `fy`;
//! 3. per view `R = [r₁ r₂ r₁×r₂]`, `t` from `K⁻¹ H`, `R` orthonormalised by SVD;
//!    distortion starts at zero;
//! 4. Levenberg–Marquardt over the free intrinsics `fx, fy, cx, cy, k1, k2, p1,
//!    p2, k3` (skew fixed at 0; see [`CalibrationFlags`]) and 6 pose parameters per
//!    view (Rodrigues vector, translation), with Marquardt scaling (the damping
//!    term is `λ·diag(JᵀJ)`), `λ` divided by 10 after an accepted step and
//!    multiplied by 10 after a rejected one. The Jacobian is analytic in the
//!    intrinsics and a central difference in each view's pose. Views share only
//!    the intrinsics, so `JᵀJ` is block-arrow shaped: it is assembled view by
//!    view from the small per-view blocks (never forming the full Jacobian), and
//!    the damped `(9 + 6·views)²` system is solved by dense Cholesky (LU
//!    fallback), which is cheap at the sizes calibration uses (≤ ~50 views).
//! 5. views whose RMS exceeds `outlier_rms_factor ×` the median view RMS (and
//!    0.5 px) are rejected and the rest refitted, until none is rejected.
//!
//! The model is exactly [`CameraModel::project`]: residuals are computed by it.
//! Pixel coordinates: `u` right, `v` down, origin at the centre of the top-left
//! pixel (OpenCV's convention). Board frame: `X`, `Y` on the board, `Z = 0`.

use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};

use crate::camera::{CameraInfo, CameraIntrinsics, CameraModel, Distortion};
use crate::LaneError;

/// Which distortion terms are held fixed (at zero) during refinement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CalibrationFlags {
    /// Hold `k3` at 0 (OpenCV's `CALIB_FIX_K3`).
    pub fix_k3: bool,
    /// Hold `p1`, `p2` at 0 (OpenCV's `CALIB_ZERO_TANGENT_DIST`).
    pub fix_tangential: bool,
    /// Hold `fy = fx` (square pixels; OpenCV's `CALIB_FIX_ASPECT_RATIO` with a
    /// unit ratio). The initial `fx = fy` is the mean of Zhang's two estimates.
    pub fix_aspect: bool,
}

/// Settings of [`calibrate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationConfig {
    /// Terms held fixed.
    pub flags: CalibrationFlags,
    /// Maximum Levenberg–Marquardt iterations per fit (≥ 1).
    pub max_iter: usize,
    /// Convergence tolerance: stop when the relative decrease of the sum of
    /// squared residuals, or the relative step size, falls below it (> 0).
    pub tol: f64,
    /// Reject views whose RMS (px) exceeds this factor times the median view RMS
    /// (and 0.5 px), then refit (> 1; `f64::INFINITY` disables rejection).
    pub outlier_rms_factor: f64,
    /// Fewest views (≥ 3) that must remain; fewer is a [`LaneError::Calibration`].
    pub min_views: usize,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            flags: CalibrationFlags::default(),
            max_iter: 100,
            tol: 1e-12,
            outlier_rms_factor: 3.0,
            min_views: 3,
        }
    }
}

impl CalibrationConfig {
    /// Checks the rules stated on each field.
    pub fn validate(&self) -> Result<(), LaneError> {
        if self.max_iter == 0 {
            return Err(LaneError::InvalidConfig("max_iter must be ≥ 1".into()));
        }
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return Err(LaneError::InvalidConfig(format!(
                "tol {} must be finite and > 0",
                self.tol
            )));
        }
        if self.outlier_rms_factor.is_nan() || self.outlier_rms_factor <= 1.0 {
            return Err(LaneError::InvalidConfig(format!(
                "outlier_rms_factor {} must be > 1",
                self.outlier_rms_factor
            )));
        }
        if self.min_views < 3 {
            return Err(LaneError::InvalidConfig(format!(
                "min_views {} must be ≥ 3",
                self.min_views
            )));
        }
        Ok(())
    }
}

/// Pose of a board in the camera's optical frame: `p_cam = R(rotation)·p_board + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewPose {
    /// Rodrigues rotation vector (axis × angle), rad.
    pub rotation: [f64; 3],
    /// Board origin in the optical frame (x right, y down, z forward), in the
    /// unit of the object points (m for [`board_points`]).
    pub translation: [f64; 3],
}

impl ViewPose {
    /// Board point to the optical frame.
    pub fn transform(&self, p: [f64; 3]) -> [f64; 3] {
        let r = rotation_from_vec(self.rotation);
        let q = r * Vector3::new(p[0], p[1], p[2]) + Vector3::from(self.translation);
        [q.x, q.y, q.z]
    }
}

/// Result of [`calibrate`].
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Calibrated camera (skew 0), image size as given.
    pub camera: CameraModel,
    /// Pose of each input view; `None` for rejected views.
    pub poses: Vec<Option<ViewPose>>,
    /// RMS reprojection error of each view, px. For a rejected view: its RMS in
    /// the last fit that included it (or of its homography fit if it was
    /// rejected before refinement).
    pub view_rms_px: Vec<f64>,
    /// RMS reprojection error over all accepted views' points, px.
    pub rms_px: f64,
    /// Indices of the rejected views, ascending.
    pub rejected: Vec<usize>,
    /// Levenberg–Marquardt iterations of the final fit.
    pub iterations: usize,
    /// `true` when the final fit met the tolerance (or no step could decrease
    /// the cost any further) within `max_iter`; `false` otherwise.
    pub converged: bool,
}

impl Calibration {
    /// The calibration as a ROS `CameraInfo` (save it with [`CameraInfo::to_yaml`]).
    pub fn camera_info(&self, camera_name: &str) -> CameraInfo {
        CameraInfo::from_camera(self.camera, camera_name)
    }
}

/// Inner corners of a `(cols, rows)` chessboard with squares of `square` m:
/// row-major (`x` fastest), `(i·square, j·square, 0)`, the same order as
/// OpenCV's `findChessboardCorners`.
pub fn board_points(pattern: (usize, usize), square: f64) -> Vec<[f64; 3]> {
    let (cols, rows) = pattern;
    let mut v = Vec::with_capacity(cols * rows);
    for j in 0..rows {
        for i in 0..cols {
            v.push([i as f64 * square, j as f64 * square, 0.0]);
        }
    }
    v
}

pub(crate) fn rotation_from_vec(w: [f64; 3]) -> Matrix3<f64> {
    Rotation3::from_scaled_axis(Vector3::from(w)).into_inner()
}

pub(crate) fn vec_from_rotation(r: &Matrix3<f64>) -> [f64; 3] {
    let w = Rotation3::from_matrix_unchecked(*r).scaled_axis();
    [w.x, w.y, w.z]
}

/// Nearest rotation (Frobenius) to `m`, by SVD; `None` if `m` is not finite.
pub(crate) fn orthonormalise(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    let svd = m.svd(true, true);
    let u = svd.u?;
    let vt = svd.v_t?;
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        let mut u2 = u;
        u2.column_mut(2).neg_mut();
        r = u2 * vt;
    }
    Some(r)
}

fn normalising_transform(p: &[[f64; 2]]) -> Matrix3<f64> {
    let n = p.len() as f64;
    let (mx, my) = p
        .iter()
        .fold((0.0, 0.0), |a, q| (a.0 + q[0] / n, a.1 + q[1] / n));
    let d = p
        .iter()
        .map(|q| ((q[0] - mx).powi(2) + (q[1] - my).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    let s = if d > 1e-300 {
        std::f64::consts::SQRT_2 / d
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

/// Homography `src → dst` (`dst ∝ H src`) by the normalised DLT; `H[2][2]`
/// scaled to 1 when possible. Errors ([`LaneError::Geometry`]): fewer than 4
/// points, non-finite values, degenerate configuration.
pub fn find_homography(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<Matrix3<f64>, LaneError> {
    if src.len() != dst.len() || src.len() < 4 {
        return Err(LaneError::Geometry(format!(
            "homography needs ≥ 4 point pairs of equal count (got {} and {})",
            src.len(),
            dst.len()
        )));
    }
    if !src
        .iter()
        .chain(dst)
        .all(|p| p[0].is_finite() && p[1].is_finite())
    {
        return Err(LaneError::Geometry("homography: non-finite point".into()));
    }
    let ts = normalising_transform(src);
    let td = normalising_transform(dst);
    let n = src.len();
    let mut a = DMatrix::<f64>::zeros(2 * n.max(5), 9);
    for (k, (s, d)) in src.iter().zip(dst).enumerate() {
        let x = ts * Vector3::new(s[0], s[1], 1.0);
        let y = td * Vector3::new(d[0], d[1], 1.0);
        let (u, v) = (y.x / y.z, y.y / y.z);
        let r = 2 * k;
        a[(r, 0)] = -x.x;
        a[(r, 1)] = -x.y;
        a[(r, 2)] = -1.0;
        a[(r, 6)] = u * x.x;
        a[(r, 7)] = u * x.y;
        a[(r, 8)] = u;
        a[(r + 1, 3)] = -x.x;
        a[(r + 1, 4)] = -x.y;
        a[(r + 1, 5)] = -1.0;
        a[(r + 1, 6)] = v * x.x;
        a[(r + 1, 7)] = v * x.y;
        a[(r + 1, 8)] = v;
    }
    let h = smallest_right_singular(&a)?;
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let tdi = td
        .try_inverse()
        .ok_or_else(|| LaneError::Geometry("homography: singular normalisation".into()))?;
    let mut hm = tdi * hn * ts;
    let s = hm[(2, 2)];
    if s.abs() > 1e-12 * hm.norm() {
        hm /= s;
    } else {
        hm /= hm.norm();
    }
    if !hm.iter().all(|v| v.is_finite()) {
        return Err(LaneError::Geometry("homography: non-finite result".into()));
    }
    Ok(hm)
}

/// Right singular vector of the smallest singular value (rows ≥ cols).
fn smallest_right_singular(a: &DMatrix<f64>) -> Result<DVector<f64>, LaneError> {
    let svd = a.clone().svd(false, true);
    let vt = svd
        .v_t
        .ok_or_else(|| LaneError::Numerical("SVD failed".into()))?;
    let (imin, _) =
        svd.singular_values
            .iter()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |b, (i, &s)| if s < b.1 { (i, s) } else { b },
            );
    Ok(vt.row(imin).transpose())
}

/// Zhang's closed form (zero skew) from board→pixel homographies.
fn zhang_intrinsics(hs: &[Matrix3<f64>], size: (u32, u32)) -> Result<Matrix3<f64>, LaneError> {
    let s = f64::from(size.0.max(size.1));
    let (c0, c1) = (0.5 * f64::from(size.0), 0.5 * f64::from(size.1));
    let tn = Matrix3::new(1.0 / s, 0.0, -c0 / s, 0.0, 1.0 / s, -c1 / s, 0.0, 0.0, 1.0);
    let mut a = DMatrix::<f64>::zeros((2 * hs.len()).max(5), 5);
    let v = |h: &Matrix3<f64>, i: usize, j: usize| -> [f64; 5] {
        let (hi, hj) = (h.column(i), h.column(j));
        [
            hi[0] * hj[0],
            hi[1] * hj[1],
            hi[2] * hj[0] + hi[0] * hj[2],
            hi[2] * hj[1] + hi[1] * hj[2],
            hi[2] * hj[2],
        ]
    };
    for (k, h0) in hs.iter().enumerate() {
        let mut h = tn * h0;
        h /= h.norm();
        let v12 = v(&h, 0, 1);
        let v11 = v(&h, 0, 0);
        let v22 = v(&h, 1, 1);
        for c in 0..5 {
            a[(2 * k, c)] = v12[c];
            a[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    let mut b = smallest_right_singular(&a)?;
    if b[0] < 0.0 {
        b = -b;
    }
    let b = b;
    let (b11, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4]);
    let bad = || {
        LaneError::Calibration(
            "degenerate views: Zhang's closed form gives no real camera matrix \
             (boards need varied tilts, not all parallel to the image plane)"
                .into(),
        )
    };
    let full = if b11 > 0.0 && b22 > 0.0 {
        let v0 = -b23 / b22;
        let u0 = -b13 / b11;
        let lambda = b33 - (b13 * b13 / b11 + b23 * b23 / b22);
        let fx2 = lambda / b11;
        let fy2 = lambda / b22;
        // A principal point beyond the image is not a plausible closed form.
        (fx2 > 0.0
            && fy2 > 0.0
            && fx2.is_finite()
            && fy2.is_finite()
            && u0.abs() < 0.5
            && v0.abs() < 0.5)
            .then(|| Matrix3::new(fx2.sqrt(), 0.0, u0, 0.0, fy2.sqrt(), v0, 0.0, 0.0, 1.0))
    } else {
        None
    };
    let kn = match full {
        Some(k) => k,
        None => {
            // OpenCV's fallback (initIntrinsicParams2D): principal point at the
            // image centre, only B11 = 1/fx², B22 = 1/fy² (B33 = 1) from the same
            // two constraints per view, by linear least squares. Weakly tilted
            // views with strong distortion often defeat the 5-unknown form but
            // not this one; Levenberg–Marquardt then frees the principal point.
            let mut a2 = DMatrix::<f64>::zeros(2 * hs.len(), 2);
            let mut rhs = DVector::<f64>::zeros(2 * hs.len());
            for (k, h0) in hs.iter().enumerate() {
                let mut h = tn * h0;
                h /= h.norm();
                let v12 = v(&h, 0, 1);
                let v11 = v(&h, 0, 0);
                let v22 = v(&h, 1, 1);
                a2[(2 * k, 0)] = v12[0];
                a2[(2 * k, 1)] = v12[1];
                rhs[2 * k] = -v12[4];
                a2[(2 * k + 1, 0)] = v11[0] - v22[0];
                a2[(2 * k + 1, 1)] = v11[1] - v22[1];
                rhs[2 * k + 1] = -(v11[4] - v22[4]);
            }
            let ata = a2.transpose() * &a2;
            let atb = a2.transpose() * rhs;
            let x = ata.lu().solve(&atb).ok_or_else(bad)?;
            if !(x[0] > 0.0 && x[1] > 0.0 && x[0].is_finite() && x[1].is_finite()) {
                return Err(bad());
            }
            Matrix3::new(
                1.0 / x[0].sqrt(),
                0.0,
                0.0,
                0.0,
                1.0 / x[1].sqrt(),
                0.0,
                0.0,
                0.0,
                1.0,
            )
        }
    };
    let tni = tn.try_inverse().ok_or_else(bad)?;
    let k = tni * kn;
    Ok(k / k[(2, 2)])
}

/// Pose from a board→(ideal pixel or normalised) homography given `K`
/// (identity for normalised coordinates); the sign is chosen so that the board
/// point `front` lies in front of the camera.
pub(crate) fn pose_from_homography(
    k: &Matrix3<f64>,
    h: &Matrix3<f64>,
    front: [f64; 2],
) -> Option<ViewPose> {
    let a = k.try_inverse()? * h;
    let n1 = a.column(0).norm();
    let n2 = a.column(1).norm();
    if !(n1 > 0.0 && n2 > 0.0) {
        return None;
    }
    let mut lam = 2.0 / (n1 + n2);
    let zf = a[(2, 0)] * front[0] + a[(2, 1)] * front[1] + a[(2, 2)];
    if zf * lam < 0.0 {
        lam = -lam;
    }
    let r1 = a.column(0) * lam;
    let r2 = a.column(1) * lam;
    let r3 = r1.cross(&r2);
    let t = a.column(2) * lam;
    let r = orthonormalise(&Matrix3::from_columns(&[r1, r2, r3]))?;
    let w = vec_from_rotation(&r);
    let tr = [t[0], t[1], t[2]];
    (w.iter().chain(&tr).all(|v| v.is_finite())).then_some(ViewPose {
        rotation: w,
        translation: tr,
    })
}

/// Parameters `[fx, fy, cx, cy, k1, k2, p1, p2, k3]`.
const NI: usize = 9;

/// Camera of parameters `p`; with `square`, `fy = fx` (`p[1]` is ignored).
fn camera_from(p: &[f64], size: (u32, u32), square: bool) -> CameraModel {
    CameraModel {
        intrinsics: CameraIntrinsics {
            fx: p[0],
            fy: if square { p[0] } else { p[1] },
            cx: p[2],
            cy: p[3],
            skew: 0.0,
            width: size.0,
            height: size.1,
        },
        distortion: Distortion {
            k1: p[4],
            k2: p[5],
            p1: p[6],
            p2: p[7],
            k3: p[8],
        },
    }
}

fn pose_from(p: &[f64]) -> ViewPose {
    ViewPose {
        rotation: [p[0], p[1], p[2]],
        translation: [p[3], p[4], p[5]],
    }
}

/// Residuals `projected − observed` of one view (2 per point) into `out`;
/// `false` when a point does not project (behind the camera, not finite).
fn view_residuals(
    cam: &CameraModel,
    pose: &ViewPose,
    obj: &[[f64; 3]],
    img: &[[f64; 2]],
    out: &mut [f64],
) -> bool {
    let r = rotation_from_vec(pose.rotation);
    let t = Vector3::from(pose.translation);
    for (k, (o, m)) in obj.iter().zip(img).enumerate() {
        let q = r * Vector3::new(o[0], o[1], o[2]) + t;
        match cam.project([q.x, q.y, q.z]) {
            Some(px) => {
                out[2 * k] = px[0] - m[0];
                out[2 * k + 1] = px[1] - m[1];
            }
            None => return false,
        }
    }
    true
}

/// Outcome of [`levenberg_marquardt`].
pub(crate) struct LmResult {
    pub iterations: usize,
    pub converged: bool,
}

/// Normal equations of a least-squares problem at `p` with residuals `r`:
/// fills `JᵀJ` and `Jᵀr` (columns in `free` order); `false` when undefined.
pub(crate) type NormalFn<'a> =
    dyn Fn(&[f64], &[f64], &mut DMatrix<f64>, &mut DVector<f64>) -> bool + 'a;

/// Levenberg–Marquardt with Marquardt scaling on `params[free]`.
/// `resid(p, r)` fills the residuals (returns `false` when undefined);
/// `normal` assembles `JᵀJ` and `Jᵀr` (so that callers can exploit block
/// structure); the damped system is solved by Cholesky (LU fallback).
pub(crate) fn levenberg_marquardt(
    params: &mut [f64],
    free: &[usize],
    m: usize,
    max_iter: usize,
    tol: f64,
    resid: &dyn Fn(&[f64], &mut [f64]) -> bool,
    normal: &NormalFn<'_>,
) -> Result<LmResult, LaneError> {
    let n = free.len();
    let mut r = vec![0.0; m];
    if !resid(params, &mut r) {
        return Err(LaneError::Calibration(
            "initial estimate puts board points behind the camera".into(),
        ));
    }
    let mut cost: f64 = r.iter().map(|v| v * v).sum();
    let mut jtj = DMatrix::<f64>::zeros(n, n);
    let mut g = DVector::<f64>::zeros(n);
    let mut lambda = 1e-3;
    let mut trial = params.to_vec();
    let mut rt = vec![0.0; m];
    let mut converged = false;
    let mut it = 0;
    while it < max_iter {
        it += 1;
        if !normal(params, &r, &mut jtj, &mut g) {
            break;
        }
        if g.amax() <= 1e-15 * (1.0 + cost) {
            converged = true;
            break;
        }
        let dmax = jtj.diagonal().amax().max(1e-300);
        let mut accepted = false;
        while lambda < 1e16 {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-12 * dmax);
            }
            let delta = match a.clone().cholesky() {
                Some(c) => c.solve(&(-&g)),
                None => match a.lu().solve(&(-&g)) {
                    Some(d) => d,
                    None => {
                        lambda *= 10.0;
                        continue;
                    }
                },
            };
            trial.copy_from_slice(params);
            for (k, &i) in free.iter().enumerate() {
                trial[i] += delta[k];
            }
            let ok = delta.iter().all(|v| v.is_finite()) && resid(&trial, &mut rt);
            let ct: f64 = if ok {
                rt.iter().map(|v| v * v).sum()
            } else {
                f64::INFINITY
            };
            if ct.is_finite() && ct <= cost {
                let pn: f64 = free
                    .iter()
                    .map(|&i| params[i] * params[i])
                    .sum::<f64>()
                    .sqrt();
                let small_step = delta.norm() <= tol.sqrt() * (pn + tol.sqrt());
                let small_dec = cost - ct <= tol * cost;
                params.copy_from_slice(&trial);
                r.copy_from_slice(&rt);
                cost = ct;
                lambda = (lambda / 10.0).max(1e-15);
                accepted = true;
                if small_step || small_dec {
                    converged = true;
                }
                break;
            }
            lambda *= 10.0;
        }
        if !accepted {
            // No step decreases the cost: stationary to machine precision.
            converged = true;
            break;
        }
        if converged {
            break;
        }
    }
    Ok(LmResult {
        iterations: it,
        converged,
    })
}

fn rms(r: &[f64]) -> f64 {
    if r.is_empty() {
        return 0.0;
    }
    (r.iter().map(|v| v * v).sum::<f64>() / (r.len() / 2).max(1) as f64).sqrt()
}

struct Fit {
    params: Vec<f64>,
    view_rms: Vec<f64>,
    rms: f64,
    lm: LmResult,
}

/// Refines intrinsics and the poses of `views` (indices into `image_points`).
fn refine(
    image_points: &[Vec<[f64; 2]>],
    obj: &[[f64; 3]],
    size: (u32, u32),
    views: &[usize],
    init_intr: &[f64; NI],
    init_poses: &[ViewPose],
    cfg: &CalibrationConfig,
) -> Result<Fit, LaneError> {
    let nv = views.len();
    let np = obj.len();
    let m = 2 * np * nv;
    let mut params = init_intr.to_vec();
    for p in init_poses {
        params.extend_from_slice(&p.rotation);
        params.extend_from_slice(&p.translation);
    }
    let square = cfg.flags.fix_aspect;
    let mut free: Vec<usize> = if square {
        vec![0, 2, 3, 4, 5]
    } else {
        vec![0, 1, 2, 3, 4, 5]
    };
    if !cfg.flags.fix_tangential {
        free.extend([6, 7]);
    }
    if !cfg.flags.fix_k3 {
        free.push(8);
    }
    let nfi = free.len();
    free.extend(NI..NI + 6 * nv);
    let resid = |p: &[f64], r: &mut [f64]| -> bool {
        let cam = camera_from(p, size, square);
        views.iter().enumerate().all(|(k, &v)| {
            let pose = pose_from(&p[NI + 6 * k..NI + 6 * k + 6]);
            view_residuals(
                &cam,
                &pose,
                obj,
                &image_points[v],
                &mut r[2 * np * k..2 * np * (k + 1)],
            )
        })
    };
    // Jacobian of view k (2·np rows; columns: free intrinsics, then its 6 pose
    // parameters). Views share only the intrinsics, so JᵀJ is block-arrow
    // shaped and is assembled view by view from these small blocks.
    let view_jac = |p: &[f64], k: usize, j: &mut DMatrix<f64>| -> bool {
        j.fill(0.0);
        let v = views[k];
        let cam = camera_from(p, size, square);
        let (fx, fy) = (p[0], if square { p[0] } else { p[1] });
        let mut rp = vec![0.0; 2 * np];
        let mut rm = vec![0.0; 2 * np];
        {
            let pv = &p[NI + 6 * k..NI + 6 * k + 6];
            let pose = pose_from(pv);
            let rot = rotation_from_vec(pose.rotation);
            let t = Vector3::from(pose.translation);
            let row0 = 0;
            // Intrinsics, analytic.
            for (i, o) in obj.iter().enumerate() {
                let q = rot * Vector3::new(o[0], o[1], o[2]) + t;
                if q.z <= 0.0 {
                    return false;
                }
                let (x, y) = (q.x / q.z, q.y / q.z);
                let xd = cam.distort_normalized([x, y]);
                let r2 = x * x + y * y;
                let du = [
                    xd[0],
                    0.0,
                    1.0,
                    0.0,
                    fx * x * r2,
                    fx * x * r2 * r2,
                    fx * 2.0 * x * y,
                    fx * (r2 + 2.0 * x * x),
                    fx * x * r2 * r2 * r2,
                ];
                let dv = [
                    if square { xd[1] } else { 0.0 },
                    xd[1],
                    0.0,
                    1.0,
                    fy * y * r2,
                    fy * y * r2 * r2,
                    fy * (r2 + 2.0 * y * y),
                    fy * 2.0 * x * y,
                    fy * y * r2 * r2 * r2,
                ];
                for (c, &fi) in free[..nfi].iter().enumerate() {
                    j[(row0 + 2 * i, c)] = du[fi];
                    j[(row0 + 2 * i + 1, c)] = dv[fi];
                }
            }
            // Pose, central differences.
            for d in 0..6 {
                let h = 1e-6;
                let mut pp: [f64; 6] = [pv[0], pv[1], pv[2], pv[3], pv[4], pv[5]];
                pp[d] += h;
                let ok1 = view_residuals(&cam, &pose_from(&pp), obj, &image_points[v], &mut rp);
                pp[d] -= 2.0 * h;
                let ok2 = view_residuals(&cam, &pose_from(&pp), obj, &image_points[v], &mut rm);
                if !(ok1 && ok2) {
                    return false;
                }
                let c = nfi + d;
                for i in 0..2 * np {
                    j[(row0 + i, c)] = (rp[i] - rm[i]) / (2.0 * h);
                }
            }
        }
        true
    };
    let normal = |p: &[f64], r: &[f64], jtj: &mut DMatrix<f64>, g: &mut DVector<f64>| -> bool {
        jtj.fill(0.0);
        g.fill(0.0);
        let nl = nfi + 6;
        let mut jl = DMatrix::<f64>::zeros(2 * np, nl);
        let glob = |c: usize, k: usize| if c < nfi { c } else { c + 6 * k };
        for k in 0..nv {
            if !view_jac(p, k, &mut jl) {
                return false;
            }
            let rl = DVector::from_column_slice(&r[2 * np * k..2 * np * (k + 1)]);
            let a = jl.transpose() * &jl;
            let b = jl.transpose() * rl;
            for c1 in 0..nl {
                g[glob(c1, k)] += b[c1];
                for c2 in 0..nl {
                    jtj[(glob(c1, k), glob(c2, k))] += a[(c1, c2)];
                }
            }
        }
        true
    };
    let lm = levenberg_marquardt(
        &mut params,
        &free,
        m,
        cfg.max_iter,
        cfg.tol,
        &resid,
        &normal,
    )?;
    let mut r = vec![0.0; m];
    if !resid(&params, &mut r) {
        return Err(LaneError::Calibration(
            "refinement left board points behind the camera".into(),
        ));
    }
    let view_rms = (0..nv)
        .map(|k| rms(&r[2 * np * k..2 * np * (k + 1)]))
        .collect();
    // Observability of the intrinsics: relative standard deviation of fx and fy
    // for a 1 px residual; a singular or ill-conditioned system means the views
    // cannot determine the camera.
    let mut jtj = DMatrix::<f64>::zeros(free.len(), free.len());
    let mut g = DVector::<f64>::zeros(free.len());
    if normal(&params, &r, &mut jtj, &mut g) {
        let cov = jtj.try_inverse();
        let rel = cov.map(|c| {
            let sx = c[(0, 0)].abs().sqrt() / params[0];
            // Free-parameter order: fx, fy (unless square), cx, ...
            let sy = if square {
                sx
            } else {
                c[(1, 1)].abs().sqrt() / params[1]
            };
            sx.max(sy)
        });
        match rel {
            Some(s) if s.is_finite() && s < 0.05 => {}
            _ => {
                return Err(LaneError::Calibration(format!(
                    "degenerate views: the focal length is not determined by these {nv} views \
                     (relative std {:.3e} at 1 px noise); tilt the board in varied directions",
                    rel.unwrap_or(f64::INFINITY)
                )))
            }
        }
    }
    Ok(Fit {
        rms: rms(&r),
        params,
        view_rms,
        lm,
    })
}

fn median(v: &[f64]) -> f64 {
    let mut s: Vec<f64> = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Calibrates a camera from `image_points[view][corner]` (distorted pixels) of a
/// planar board whose corners are `object_points` (board frame, `Z = 0`, any
/// length unit; the poses come out in that unit), for images of `image_size`
/// `(width, height)` px.
///
/// Errors ([`LaneError::Calibration`], the message names the problem): fewer
/// than `cfg.min_views` views (before or after outlier rejection), a view whose
/// corner count differs from `object_points`, fewer than 4 corners, non-finite
/// coordinates, non-planar object points, degenerate views (no real camera
/// matrix, or the focal length not determined). Invalid `cfg`:
/// [`LaneError::InvalidConfig`]. Failure to converge within `max_iter` is
/// reported as `converged = false`.
pub fn calibrate(
    image_points: &[Vec<[f64; 2]>],
    object_points: &[[f64; 3]],
    image_size: (u32, u32),
    cfg: &CalibrationConfig,
) -> Result<Calibration, LaneError> {
    cfg.validate()?;
    let nviews = image_points.len();
    if nviews < cfg.min_views {
        return Err(LaneError::Calibration(format!(
            "too few views: {nviews} given, at least {} needed",
            cfg.min_views
        )));
    }
    if image_size.0 == 0 || image_size.1 == 0 {
        return Err(LaneError::Calibration(format!(
            "image size {image_size:?} must be non-zero"
        )));
    }
    let np = object_points.len();
    if np < 4 {
        return Err(LaneError::Calibration(format!(
            "too few board points: {np}, at least 4 needed"
        )));
    }
    if !object_points
        .iter()
        .all(|p| p.iter().all(|v| v.is_finite()))
    {
        return Err(LaneError::Calibration("non-finite object point".into()));
    }
    if object_points.iter().any(|p| p[2] != 0.0) {
        return Err(LaneError::Calibration(
            "object points must be planar with Z = 0 (a flat board)".into(),
        ));
    }
    for (v, img) in image_points.iter().enumerate() {
        if img.len() != np {
            return Err(LaneError::Calibration(format!(
                "view {v} has {} corners, the board has {np}",
                img.len()
            )));
        }
        if !img.iter().all(|p| p[0].is_finite() && p[1].is_finite()) {
            return Err(LaneError::Calibration(format!(
                "view {v} has non-finite corner coordinates"
            )));
        }
    }
    let obj2: Vec<[f64; 2]> = object_points.iter().map(|p| [p[0], p[1]]).collect();
    let mut hs = Vec::with_capacity(nviews);
    let mut h_rms = Vec::with_capacity(nviews);
    for (v, img) in image_points.iter().enumerate() {
        let h = find_homography(&obj2, img)
            .map_err(|e| LaneError::Calibration(format!("view {v}: {e}")))?;
        let mut s = 0.0;
        for (o, m) in obj2.iter().zip(img) {
            let q = h * Vector3::new(o[0], o[1], 1.0);
            s += (q.x / q.z - m[0]).powi(2) + (q.y / q.z - m[1]).powi(2);
        }
        h_rms.push((s / np as f64).sqrt());
        hs.push(h);
    }
    // Views that a homography cannot explain (shuffled corners, gross errors)
    // are rejected before the closed form: homography RMS above
    // max(3·outlier_rms_factor·median, 20 px); lens distortion alone leaves a few px.
    let med_h = median(&h_rms);
    let mut rejected: Vec<usize> = (0..nviews)
        .filter(|&v| {
            h_rms[v] > (3.0 * cfg.outlier_rms_factor * med_h).max(20.0) || !h_rms[v].is_finite()
        })
        .collect();
    let mut view_rms_px = h_rms.clone();
    let mut rounds = 0;
    loop {
        let views: Vec<usize> = (0..nviews).filter(|v| !rejected.contains(v)).collect();
        if views.len() < cfg.min_views {
            return Err(LaneError::Calibration(format!(
                "too few views: {} left after rejecting outlier views {rejected:?}, at least {} needed",
                views.len(),
                cfg.min_views
            )));
        }
        let hv: Vec<Matrix3<f64>> = views.iter().map(|&v| hs[v]).collect();
        let k = zhang_intrinsics(&hv, image_size)?;
        let mut poses = Vec::with_capacity(views.len());
        let n = obj2.len() as f64;
        let centre = obj2
            .iter()
            .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
        for &h in &hv {
            poses.push(pose_from_homography(&k, &h, centre).ok_or_else(|| {
                LaneError::Calibration("degenerate view: no pose from its homography".into())
            })?);
        }
        let (fx0, fy0) = if cfg.flags.fix_aspect {
            let f = 0.5 * (k[(0, 0)] + k[(1, 1)]);
            (f, f)
        } else {
            (k[(0, 0)], k[(1, 1)])
        };
        let intr = [fx0, fy0, k[(0, 2)], k[(1, 2)], 0.0, 0.0, 0.0, 0.0, 0.0];
        let fit = refine(
            image_points,
            object_points,
            image_size,
            &views,
            &intr,
            &poses,
            cfg,
        )?;
        for (k, &v) in views.iter().enumerate() {
            view_rms_px[v] = fit.view_rms[k];
        }
        let med = median(&fit.view_rms);
        let thr = (cfg.outlier_rms_factor * med).max(0.5);
        let new_bad: Vec<usize> = views
            .iter()
            .enumerate()
            .filter(|(k, _)| fit.view_rms[*k] > thr)
            .map(|(_, &v)| v)
            .collect();
        rounds += 1;
        if new_bad.is_empty() || rounds > nviews {
            let camera = camera_from(&fit.params, image_size, cfg.flags.fix_aspect);
            let mut out_poses = vec![None; nviews];
            for (k, &v) in views.iter().enumerate() {
                out_poses[v] = Some(pose_from(&fit.params[NI + 6 * k..NI + 6 * k + 6]));
            }
            rejected.sort_unstable();
            return Ok(Calibration {
                camera,
                poses: out_poses,
                view_rms_px,
                rms_px: fit.rms,
                rejected,
                iterations: fit.lm.iterations,
                converged: fit.lm.converged,
            });
        }
        rejected.extend(new_bad);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn homography_recovers_known_map() {
        let h = Matrix3::new(2.0, 0.1, 5.0, -0.2, 1.5, 3.0, 0.001, 0.002, 1.0);
        let src: Vec<[f64; 2]> = (0..12)
            .map(|i| [f64::from(i % 4) * 10.0, f64::from(i / 4) * 7.0])
            .collect();
        let dst: Vec<[f64; 2]> = src
            .iter()
            .map(|p| {
                let q = h * Vector3::new(p[0], p[1], 1.0);
                [q.x / q.z, q.y / q.z]
            })
            .collect();
        let e = find_homography(&src, &dst).unwrap_or_else(|_| Matrix3::zeros());
        assert!((e - h).norm() < 1e-9 * h.norm());
    }
}
