//! Pinhole camera with OpenCV `plumb_bob` distortion and ROS `camera_info` YAML.
//!
//! Frames: pixel `u` right, `v` down, pixel centres at integer coordinates (the
//! OpenCV convention); the camera optical frame has z forward along the optical
//! axis, x right and y down. Normalised image coordinates are `(x/z, y/z)`.
//!
//! The model is OpenCV's:
//! ```text
//! r² = x² + y²
//! x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
//! y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y
//! u   = fx x_d + skew y_d + cx,   v = fy y_d + cy
//! ```
//!
//! ```
//! use lanekit::camera::{CameraModel, Distortion};
//!
//! let mut cam = CameraModel::pinhole(640, 480, 400.0, 400.0, 319.5, 239.5)?;
//! cam.distortion = Distortion { k1: -0.2, k2: 0.05, ..Distortion::default() };
//! let px = cam.project([0.5, 0.2, 2.0]).unwrap();
//! let ray = cam.unproject(px)?; // unit ray, iterative inverse of the distortion
//! assert!((ray[0] / ray[2] - 0.25).abs() < 1e-9 && (ray[1] / ray[2] - 0.1).abs() < 1e-9);
//! let yaml = cam.to_camera_info_yaml("front");
//! assert_eq!(CameraModel::from_camera_info_yaml(&yaml)?, cam);
//! # Ok::<(), lanekit::LaneError>(())
//! ```

use crate::LaneError;
use std::fmt::Write as _;

/// Maximum fixed-point iterations of [`CameraModel::undistort_normalized`]
/// (the same count as a converged `cv2.undistortPointsIter` needs in practice).
pub const UNDISTORT_FIXED_POINT_ITERS: usize = 20;
/// Maximum Newton (Gauss) refinement iterations after the fixed-point phase.
pub const UNDISTORT_NEWTON_ITERS: usize = 20;
/// Convergence tolerance of the inverse distortion: residual
/// `|distort(x) − x_d|` in normalised image units (dimensionless).
pub const UNDISTORT_TOL: f64 = 1e-12;

/// Pinhole intrinsics, pixels. `K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraIntrinsics {
    /// Focal length along `u`, px.
    pub fx: f64,
    /// Focal length along `v`, px.
    pub fy: f64,
    /// Principal point `u`, px (pixel-centre convention: the centre of a `w`-wide image is `(w − 1)/2`).
    pub cx: f64,
    /// Principal point `v`, px.
    pub cy: f64,
    /// Skew `K[0][1]`, px (0 for every real camera; note `cv2.undistort` ignores it).
    pub skew: f64,
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
}

impl Default for CameraIntrinsics {
    /// A 640×480 camera with a 90° horizontal field of view, principal point at the image centre.
    fn default() -> Self {
        Self {
            fx: 320.0,
            fy: 320.0,
            cx: 319.5,
            cy: 239.5,
            skew: 0.0,
            width: 640,
            height: 480,
        }
    }
}

impl CameraIntrinsics {
    /// The 3×3 camera matrix `K` (px).
    pub fn matrix(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::new(
            self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0,
        )
    }

    /// Pixel `(u, v)` to normalised coordinates `K⁻¹ [u v 1]` (no distortion handling).
    #[inline]
    pub fn pixel_to_normalized(&self, px: [f64; 2]) -> [f64; 2] {
        let y = (px[1] - self.cy) / self.fy;
        let x = (px[0] - self.cx - self.skew * y) / self.fx;
        [x, y]
    }

    /// Normalised coordinates to pixel `(u, v)` (`K [x y 1]`).
    #[inline]
    pub fn normalized_to_pixel(&self, xn: [f64; 2]) -> [f64; 2] {
        [
            self.fx * xn[0] + self.skew * xn[1] + self.cx,
            self.fy * xn[1] + self.cy,
        ]
    }

    /// Checks: width and height ≥ 1 and within the image limits of
    /// [`crate::io::ImageLimits`] (at most [`crate::io::MAX_IMAGE_SIDE`] px a
    /// side and [`crate::io::MAX_IMAGE_PIXELS`] pixels: undistortion maps,
    /// remap tables and synthetic frames are allocated at this size), `fx`,
    /// `fy` finite and > 0, `cx`, `cy`, `skew` finite.
    pub fn validate(&self) -> Result<(), LaneError> {
        if self.width == 0 || self.height == 0 {
            return Err(LaneError::InvalidConfig(format!(
                "camera size {}x{} must be at least 1x1",
                self.width, self.height
            )));
        }
        crate::io::ImageLimits::default()
            .check(self.width, self.height)
            .map_err(|m| LaneError::InvalidConfig(format!("camera size {m}")))?;
        if !(self.fx.is_finite() && self.fx > 0.0 && self.fy.is_finite() && self.fy > 0.0) {
            return Err(LaneError::InvalidConfig(format!(
                "focal lengths fx={} fy={} must be finite and > 0",
                self.fx, self.fy
            )));
        }
        if !(self.cx.is_finite() && self.cy.is_finite() && self.skew.is_finite()) {
            return Err(LaneError::InvalidConfig(
                "cx, cy and skew must be finite".into(),
            ));
        }
        Ok(())
    }
}

/// OpenCV `plumb_bob` distortion coefficients (dimensionless, normalised image
/// coordinates). `Default` is all zeros (no distortion).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Distortion {
    /// Radial r² coefficient.
    pub k1: f64,
    /// Radial r⁴ coefficient.
    pub k2: f64,
    /// First tangential coefficient.
    pub p1: f64,
    /// Second tangential coefficient.
    pub p2: f64,
    /// Radial r⁶ coefficient.
    pub k3: f64,
}

impl Distortion {
    /// `true` when every coefficient is exactly zero.
    pub fn is_zero(&self) -> bool {
        self.k1 == 0.0 && self.k2 == 0.0 && self.p1 == 0.0 && self.p2 == 0.0 && self.k3 == 0.0
    }

    /// Coefficients in OpenCV order `[k1, k2, p1, p2, k3]`.
    pub fn to_array(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// From OpenCV order `[k1, k2, p1, p2, k3]`.
    pub fn from_array(d: [f64; 5]) -> Self {
        Self {
            k1: d[0],
            k2: d[1],
            p1: d[2],
            p2: d[3],
            k3: d[4],
        }
    }

    /// Checks that every coefficient is finite.
    pub fn validate(&self) -> Result<(), LaneError> {
        if self.to_array().iter().all(|c| c.is_finite()) {
            Ok(())
        } else {
            Err(LaneError::InvalidConfig(
                "distortion coefficients must be finite".into(),
            ))
        }
    }
}

/// A calibrated camera: intrinsics plus distortion.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct CameraModel {
    /// Pinhole intrinsics (px) and image size.
    pub intrinsics: CameraIntrinsics,
    /// Lens distortion (OpenCV plumb_bob).
    pub distortion: Distortion,
}

impl CameraModel {
    /// A validated camera model.
    pub fn new(intrinsics: CameraIntrinsics, distortion: Distortion) -> Result<Self, LaneError> {
        let m = Self {
            intrinsics,
            distortion,
        };
        m.validate()?;
        Ok(m)
    }

    /// Checks the intrinsics and the distortion (see their `validate`).
    pub fn validate(&self) -> Result<(), LaneError> {
        self.intrinsics.validate()?;
        self.distortion.validate()
    }

    /// An ideal pinhole camera (no skew, no distortion); all values in px.
    pub fn pinhole(
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    ) -> Result<Self, LaneError> {
        Self::new(
            CameraIntrinsics {
                fx,
                fy,
                cx,
                cy,
                skew: 0.0,
                width,
                height,
            },
            Distortion::default(),
        )
    }

    /// Applies the plumb_bob distortion to normalised coordinates `(x, y)`.
    #[inline]
    pub fn distort_normalized(&self, xn: [f64; 2]) -> [f64; 2] {
        distort(&self.distortion, xn)
    }

    /// Inverse of [`distort_normalized`](Self::distort_normalized).
    ///
    /// Algorithm and convergence: first OpenCV's `undistortPoints` fixed-point
    /// iteration `x ← (x_d − Δ_tan(x)) / radial(x)` for at most
    /// [`UNDISTORT_FIXED_POINT_ITERS`] iterations (stopping early when the
    /// residual is below [`UNDISTORT_TOL`]), then Newton steps with the analytic
    /// 2×2 Jacobian for at most [`UNDISTORT_NEWTON_ITERS`] iterations until
    /// `|distort(x) − x_d|∞ ≤ 1e-12`. The fixed point converges when the
    /// distortion is a contraction around the solution (moderate distortion,
    /// inside the calibrated field of view); Newton then converges quadratically.
    /// Returns [`LaneError::Numerical`] when the residual is still above the
    /// tolerance, or when the solution found lies beyond the fold of the
    /// distortion polynomial (radial factor or Jacobian determinant ≤ 0: a point
    /// outside the region where the lens model is invertible);
    /// [`LaneError::Geometry`] for non-finite input.
    pub fn undistort_normalized(&self, xd: [f64; 2]) -> Result<[f64; 2], LaneError> {
        if !(xd[0].is_finite() && xd[1].is_finite()) {
            return Err(LaneError::Geometry(format!(
                "undistort: non-finite point {xd:?}"
            )));
        }
        let d = &self.distortion;
        if d.is_zero() {
            return Ok(xd);
        }
        let resid = |x: [f64; 2]| {
            let p = distort(d, x);
            [p[0] - xd[0], p[1] - xd[1]]
        };
        let norm = |r: [f64; 2]| r[0].abs().max(r[1].abs());
        let mut x = xd;
        let mut best = x;
        let mut best_r = norm(resid(x));
        for _ in 0..UNDISTORT_FIXED_POINT_ITERS {
            if best_r <= UNDISTORT_TOL {
                break;
            }
            let r2 = x[0] * x[0] + x[1] * x[1];
            let radial = 1.0 + ((d.k3 * r2 + d.k2) * r2 + d.k1) * r2;
            if !(radial.is_finite() && radial.abs() > 1e-12) {
                break;
            }
            let dx = 2.0 * d.p1 * x[0] * x[1] + d.p2 * (r2 + 2.0 * x[0] * x[0]);
            let dy = d.p1 * (r2 + 2.0 * x[1] * x[1]) + 2.0 * d.p2 * x[0] * x[1];
            let nx = [(xd[0] - dx) / radial, (xd[1] - dy) / radial];
            if !(nx[0].is_finite() && nx[1].is_finite()) {
                break;
            }
            x = nx;
            let r = norm(resid(x));
            if r < best_r {
                best_r = r;
                best = x;
            }
        }
        // Newton refinement from the best fixed-point iterate.
        let mut x = best;
        let mut r = resid(x);
        for _ in 0..UNDISTORT_NEWTON_ITERS {
            if norm(r) <= UNDISTORT_TOL {
                break;
            }
            let j = distort_jacobian(d, x);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if !(det.is_finite() && det.abs() > 1e-300) {
                break;
            }
            let sx = (j[1][1] * r[0] - j[0][1] * r[1]) / det;
            let sy = (-j[1][0] * r[0] + j[0][0] * r[1]) / det;
            let nx = [x[0] - sx, x[1] - sy];
            if !(nx[0].is_finite() && nx[1].is_finite()) {
                break;
            }
            x = nx;
            r = resid(x);
        }
        if norm(r) <= UNDISTORT_TOL {
            // Accept only a solution on the physical branch: the radial factor
            // and the Jacobian determinant positive (distortion locally
            // invertible and orientation preserving there).
            let r2 = x[0] * x[0] + x[1] * x[1];
            let radial = 1.0 + ((d.k3 * r2 + d.k2) * r2 + d.k1) * r2;
            let j = distort_jacobian(d, x);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if radial > 0.0 && det > 0.0 {
                Ok(x)
            } else {
                Err(LaneError::Numerical(format!(
                    "undistort of normalised point {xd:?}: the only solution found {x:?} lies \
                     beyond the fold of the distortion polynomial"
                )))
            }
        } else {
            Err(LaneError::Numerical(format!(
                "undistort of normalised point {xd:?} did not converge (residual {:.3e})",
                norm(r)
            )))
        }
    }

    /// Projects a point in the optical frame (m) to a distorted pixel `(u, v)`
    /// (= `cv2.projectPoints` with zero rotation and translation). `None` when the
    /// point is behind or on the camera plane (`z ≤ 0`) or not finite.
    pub fn project(&self, p_cam: [f64; 3]) -> Option<[f64; 2]> {
        let [x, y, z] = p_cam;
        if !(x.is_finite() && y.is_finite() && z.is_finite()) || z <= 0.0 {
            return None;
        }
        let xd = self.distort_normalized([x / z, y / z]);
        let px = self.intrinsics.normalized_to_pixel(xd);
        (px[0].is_finite() && px[1].is_finite()).then_some(px)
    }

    /// `true` when the distortion is locally invertible and orientation
    /// preserving at the normalised point (radial factor and Jacobian
    /// determinant > 0): the point lies before the fold of the polynomial.
    pub fn distortion_invertible_at(&self, xn: [f64; 2]) -> bool {
        let d = &self.distortion;
        if d.is_zero() {
            return true;
        }
        let r2 = xn[0] * xn[0] + xn[1] * xn[1];
        let radial = 1.0 + ((d.k3 * r2 + d.k2) * r2 + d.k1) * r2;
        let j = distort_jacobian(d, xn);
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        radial > 0.0 && det > 0.0
    }

    /// As [`project`](Self::project) but also `None` beyond the fold of the
    /// distortion polynomial (see [`distortion_invertible_at`](Self::distortion_invertible_at)),
    /// where a strong lens model would map far-off points back into the image.
    pub fn project_checked(&self, p_cam: [f64; 3]) -> Option<[f64; 2]> {
        let [x, y, z] = p_cam;
        if !(x.is_finite() && y.is_finite() && z.is_finite()) || z <= 0.0 {
            return None;
        }
        let xn = [x / z, y / z];
        if !self.distortion_invertible_at(xn) {
            return None;
        }
        let px = self
            .intrinsics
            .normalized_to_pixel(self.distort_normalized(xn));
        (px[0].is_finite() && px[1].is_finite()).then_some(px)
    }

    /// As [`distort_pixel`](Self::distort_pixel), `None` for non-finite results
    /// or beyond the fold of the distortion polynomial.
    pub fn distort_pixel_checked(&self, px: [f64; 2]) -> Option<[f64; 2]> {
        let xn = self.intrinsics.pixel_to_normalized(px);
        if !(xn[0].is_finite() && xn[1].is_finite() && self.distortion_invertible_at(xn)) {
            return None;
        }
        let p = self
            .intrinsics
            .normalized_to_pixel(self.distort_normalized(xn));
        (p[0].is_finite() && p[1].is_finite()).then_some(p)
    }

    /// Projects a point in the optical frame (m) to the ideal (undistorted) pixel
    /// with the same `K`. `None` for `z ≤ 0` or non-finite input.
    pub fn project_ideal(&self, p_cam: [f64; 3]) -> Option<[f64; 2]> {
        let [x, y, z] = p_cam;
        if !(x.is_finite() && y.is_finite() && z.is_finite()) || z <= 0.0 {
            return None;
        }
        Some(self.intrinsics.normalized_to_pixel([x / z, y / z]))
    }

    /// Back-projects a distorted pixel to a unit ray in the optical frame
    /// (z > 0). Errors as [`undistort_normalized`](Self::undistort_normalized).
    pub fn unproject(&self, px: [f64; 2]) -> Result<[f64; 3], LaneError> {
        let xn = self.undistort_normalized(self.intrinsics.pixel_to_normalized(px))?;
        let n = (xn[0] * xn[0] + xn[1] * xn[1] + 1.0).sqrt();
        Ok([xn[0] / n, xn[1] / n, 1.0 / n])
    }

    /// Distorted pixel to the ideal (undistorted) pixel with the same `K`
    /// (= `cv2.undistortPoints(pts, K, D, P=K)` run to convergence).
    pub fn undistort_pixel(&self, px: [f64; 2]) -> Result<[f64; 2], LaneError> {
        let xn = self.undistort_normalized(self.intrinsics.pixel_to_normalized(px))?;
        Ok(self.intrinsics.normalized_to_pixel(xn))
    }

    /// Ideal (undistorted) pixel to the distorted pixel with the same `K`
    /// (what the undistortion remap samples). Never fails; non-finite in, non-finite out.
    #[inline]
    pub fn distort_pixel(&self, px: [f64; 2]) -> [f64; 2] {
        let xn = self.intrinsics.pixel_to_normalized(px);
        self.intrinsics
            .normalized_to_pixel(self.distort_normalized(xn))
    }

    /// Intrinsics for the image resized to `width × height` (distortion is
    /// unchanged: it acts on normalised coordinates). Half-pixel convention as
    /// `cv2.resize`: with `s = new / old`, `fx' = s fx`, `cx' = (cx + 0.5) s − 0.5`
    /// (same for `y`), `skew' = s_x skew`.
    pub fn scaled(&self, width: u32, height: u32) -> Result<Self, LaneError> {
        self.validate()?;
        if width == 0 || height == 0 {
            return Err(LaneError::InvalidConfig(format!(
                "scaled: target size {width}x{height} must be at least 1x1"
            )));
        }
        let k = &self.intrinsics;
        let sx = f64::from(width) / f64::from(k.width);
        let sy = f64::from(height) / f64::from(k.height);
        Self::new(
            CameraIntrinsics {
                fx: k.fx * sx,
                fy: k.fy * sy,
                cx: (k.cx + 0.5) * sx - 0.5,
                cy: (k.cy + 0.5) * sy - 0.5,
                skew: k.skew * sx,
                width,
                height,
            },
            self.distortion,
        )
    }

    /// Parses a ROS `camera_info` YAML (as written by the ROS `camera_calibration`
    /// package); see [`CameraInfo::from_yaml`] for the accepted subset.
    pub fn from_camera_info_yaml(text: &str) -> Result<Self, LaneError> {
        Ok(CameraInfo::from_yaml(text)?.camera)
    }

    /// Writes a ROS `camera_info` YAML (identity rectification, projection `[K | 0]`).
    pub fn to_camera_info_yaml(&self, camera_name: &str) -> String {
        CameraInfo::from_camera(*self, camera_name).to_yaml()
    }

    /// Reads a ROS `camera_info` YAML file: a regular file (no FIFO or
    /// device, see [`crate::io`]) of at most [`MAX_CAMERA_INFO_BYTES`] bytes
    /// ([`LaneError::Io`] otherwise, or on read failure).
    pub fn load_camera_info(path: impl AsRef<std::path::Path>) -> Result<Self, LaneError> {
        let p = path.as_ref();
        let text = crate::io::read_text(p, MAX_CAMERA_INFO_BYTES)
            .map_err(|e| LaneError::Io(format!("reading {}: {e}", p.display())))?;
        Self::from_camera_info_yaml(&text)
    }

    /// Writes a ROS `camera_info` YAML file ([`LaneError::Io`] on write failure).
    pub fn save_camera_info(
        &self,
        path: impl AsRef<std::path::Path>,
        camera_name: &str,
    ) -> Result<(), LaneError> {
        let p = path.as_ref();
        std::fs::write(p, self.to_camera_info_yaml(camera_name))
            .map_err(|e| LaneError::Io(format!("writing {}: {e}", p.display())))
    }
}

/// Largest ROS `camera_info` YAML file [`CameraModel::load_camera_info`]
/// reads, bytes (1 MiB; a real one is about 1 kB).
pub const MAX_CAMERA_INFO_BYTES: u64 = 1 << 20;

#[inline]
fn distort(d: &Distortion, xn: [f64; 2]) -> [f64; 2] {
    let [x, y] = xn;
    let r2 = x * x + y * y;
    let radial = 1.0 + ((d.k3 * r2 + d.k2) * r2 + d.k1) * r2;
    [
        x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x),
        y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y,
    ]
}

/// Jacobian `∂(x_d, y_d)/∂(x, y)` of the plumb_bob model.
fn distort_jacobian(d: &Distortion, xn: [f64; 2]) -> [[f64; 2]; 2] {
    let [x, y] = xn;
    let r2 = x * x + y * y;
    let radial = 1.0 + ((d.k3 * r2 + d.k2) * r2 + d.k1) * r2;
    // d radial / d r2
    let dr = d.k1 + 2.0 * d.k2 * r2 + 3.0 * d.k3 * r2 * r2;
    let dxx = radial + x * dr * 2.0 * x + 2.0 * d.p1 * y + d.p2 * 6.0 * x;
    let dxy = x * dr * 2.0 * y + 2.0 * d.p1 * x + d.p2 * 2.0 * y;
    let dyx = y * dr * 2.0 * x + d.p1 * 2.0 * x + 2.0 * d.p2 * y;
    let dyy = radial + y * dr * 2.0 * y + d.p1 * 6.0 * y + 2.0 * d.p2 * x;
    [[dxx, dxy], [dyx, dyy]]
}

/// Everything a ROS `sensor_msgs/CameraInfo` calibration file holds.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraInfo {
    /// `camera_name`.
    pub camera_name: String,
    /// Camera matrix, distortion and image size.
    pub camera: CameraModel,
    /// `distortion_model` as written (`plumb_bob`; `rational_polynomial` is accepted
    /// only with its coefficients 6..8 zero).
    pub distortion_model: String,
    /// `rectification_matrix`, row-major 3×3 (identity for a monocular camera).
    pub rectification: [f64; 9],
    /// `projection_matrix`, row-major 3×4, px.
    pub projection: [f64; 12],
}

impl CameraInfo {
    /// A monocular calibration: identity rectification, projection `[K | 0]`.
    pub fn from_camera(camera: CameraModel, camera_name: &str) -> Self {
        let k = &camera.intrinsics;
        Self {
            camera_name: camera_name.to_string(),
            camera,
            distortion_model: "plumb_bob".into(),
            rectification: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            projection: [
                k.fx, k.skew, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
        }
    }

    /// Parses the YAML subset the ROS `camera_calibration` package writes:
    /// top-level `key: value` scalars (`image_width`, `image_height`,
    /// `camera_name`, `distortion_model`) and matrices given as a mapping with
    /// `rows`, `cols` and `data`, where `data` is a flow list `[a, b, ...]` that may
    /// span several lines or a block list of `- a` items. `#` comments (outside
    /// quotes), blank lines, `---`/`...` document markers, single or double quoted
    /// strings, CRLF line ends and unknown keys are accepted and ignored where
    /// irrelevant. Required: `image_width`, `image_height`, `camera_matrix` (3×3);
    /// `distortion_coefficients` may be absent or empty (no distortion) and may hold
    /// 4 or 5 plumb_bob coefficients. Errors: [`LaneError::Io`] for malformed text or
    /// a missing key, [`LaneError::InvalidConfig`] for invalid values.
    pub fn from_yaml(text: &str) -> Result<Self, LaneError> {
        let doc = parse_yaml_subset(text)?;
        let scalar = |key: &str| -> Result<&str, LaneError> {
            match doc.iter().find(|(k, _)| k == key) {
                Some((_, YamlValue::Scalar(s))) => Ok(s.as_str()),
                Some(_) => Err(LaneError::Io(format!(
                    "camera_info: `{key}` must be a scalar"
                ))),
                None => Err(LaneError::Io(format!("camera_info: missing `{key}`"))),
            }
        };
        let parse_u32 = |key: &str| -> Result<u32, LaneError> {
            let s = scalar(key)?;
            s.parse::<u32>()
                .map_err(|e| LaneError::Io(format!("camera_info: `{key}: {s}`: {e}")))
        };
        let matrix = |key: &str| -> Result<Option<(usize, usize, Vec<f64>)>, LaneError> {
            match doc.iter().find(|(k, _)| k == key) {
                None => Ok(None),
                Some((_, YamlValue::Matrix { rows, cols, data })) => {
                    let (r, c) = (rows.unwrap_or(0), cols.unwrap_or(0));
                    // checked: rows and cols come from the file (2^40 x 2^40 overflows).
                    if rows.is_some() && cols.is_some() && r.checked_mul(c) != Some(data.len()) {
                        return Err(LaneError::Io(format!(
                            "camera_info: `{key}` is {r}x{c} but has {} values",
                            data.len()
                        )));
                    }
                    Ok(Some((r, c, data.clone())))
                }
                Some(_) => Err(LaneError::Io(format!(
                    "camera_info: `{key}` must be a mapping with rows, cols, data"
                ))),
            }
        };
        let width = parse_u32("image_width")?;
        let height = parse_u32("image_height")?;
        let camera_name = scalar("camera_name")
            .map(str::to_string)
            .unwrap_or_default();
        let distortion_model = scalar("distortion_model")
            .map(str::to_string)
            .unwrap_or_else(|_| "plumb_bob".into());
        let (_, _, kd) = matrix("camera_matrix")?
            .ok_or_else(|| LaneError::Io("camera_info: missing `camera_matrix`".into()))?;
        if kd.len() != 9 {
            return Err(LaneError::Io(format!(
                "camera_info: camera_matrix has {} values, expected 9",
                kd.len()
            )));
        }
        if kd[3] != 0.0 || kd[6] != 0.0 || kd[7] != 0.0 || kd[8] != 1.0 {
            return Err(LaneError::InvalidConfig(format!(
                "camera_info: camera_matrix {kd:?} is not of the form [[fx s cx] [0 fy cy] [0 0 1]]"
            )));
        }
        let dist = match matrix("distortion_coefficients")? {
            None => Vec::new(),
            Some((_, _, d)) => d,
        };
        let model = distortion_model.as_str();
        if !matches!(model, "plumb_bob" | "rational_polynomial" | "") {
            return Err(LaneError::InvalidConfig(format!(
                "camera_info: distortion_model `{model}` is not supported (plumb_bob only)"
            )));
        }
        let mut d5 = [0.0; 5];
        match dist.len() {
            0 => {}
            4 | 5 => d5[..dist.len()].copy_from_slice(&dist),
            n if n > 5 && dist[5..].iter().all(|&c| c == 0.0) => d5.copy_from_slice(&dist[..5]),
            n => {
                return Err(LaneError::InvalidConfig(format!(
                    "camera_info: {n} distortion coefficients ({model}); only plumb_bob (k1 k2 p1 p2 k3) is modelled"
                )))
            }
        }
        let camera = CameraModel::new(
            CameraIntrinsics {
                fx: kd[0],
                fy: kd[4],
                cx: kd[2],
                cy: kd[5],
                skew: kd[1],
                width,
                height,
            },
            Distortion::from_array(d5),
        )?;
        let mut info = Self::from_camera(camera, &camera_name);
        info.distortion_model = if model.is_empty() {
            "plumb_bob".into()
        } else {
            model.to_string()
        };
        if let Some((_, _, r)) = matrix("rectification_matrix")? {
            if r.len() != 9 {
                return Err(LaneError::Io(format!(
                    "camera_info: rectification_matrix has {} values, expected 9",
                    r.len()
                )));
            }
            info.rectification.copy_from_slice(&r);
        }
        if let Some((_, _, p)) = matrix("projection_matrix")? {
            if p.len() != 12 {
                return Err(LaneError::Io(format!(
                    "camera_info: projection_matrix has {} values, expected 12",
                    p.len()
                )));
            }
            info.projection.copy_from_slice(&p);
        }
        Ok(info)
    }

    /// Writes the YAML in the layout of the ROS `camera_calibration` package.
    /// Numbers use Rust's shortest round-trip formatting, so
    /// `from_yaml(to_yaml())` reproduces every value bit for bit.
    pub fn to_yaml(&self) -> String {
        fn list(v: &[f64]) -> String {
            let items: Vec<String> = v.iter().map(|x| fmt_num(*x)).collect();
            format!("[{}]", items.join(", "))
        }
        let k = &self.camera.intrinsics;
        let kd = [k.fx, k.skew, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0];
        let d = self.camera.distortion.to_array();
        let mut s = String::new();
        let _ = writeln!(s, "image_width: {}", k.width);
        let _ = writeln!(s, "image_height: {}", k.height);
        let _ = writeln!(s, "camera_name: {}", quote_if_needed(&self.camera_name));
        let _ = writeln!(
            s,
            "camera_matrix:\n  rows: 3\n  cols: 3\n  data: {}",
            list(&kd)
        );
        let _ = writeln!(
            s,
            "distortion_model: {}",
            quote_if_needed(&self.distortion_model)
        );
        let _ = writeln!(
            s,
            "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: {}",
            list(&d)
        );
        let _ = writeln!(
            s,
            "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: {}",
            list(&self.rectification)
        );
        let _ = writeln!(
            s,
            "projection_matrix:\n  rows: 3\n  cols: 4\n  data: {}",
            list(&self.projection)
        );
        s
    }
}

fn fmt_num(x: f64) -> String {
    let s = format!("{x:?}");
    // `{:?}` prints e.g. `1e-5`, `628.0`, `NaN`; YAML/ROS readers accept all but NaN/inf spelling.
    match s.as_str() {
        "NaN" => ".nan".into(),
        "inf" => ".inf".into(),
        "-inf" => "-.inf".into(),
        _ => s,
    }
}

fn quote_if_needed(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/'));
    if plain {
        return s.to_string();
    }
    // A YAML double-quoted scalar: escapes for the quote, the backslash and
    // every control character (a raw newline would end the line; found by
    // the camera-yaml fuzz target), so that the reader gets `s` back.
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if u32::from(c) < 0x20 || c == '\u{7f}' => {
                let _ = write!(out, "\\x{:02x}", u32::from(c));
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[derive(Debug, Clone)]
enum YamlValue {
    Scalar(String),
    Matrix {
        rows: Option<usize>,
        cols: Option<usize>,
        data: Vec<f64>,
    },
}

/// Removes a `#` comment that is not inside quotes (YAML: `#` starts a comment
/// at the line start or after whitespace; inside double quotes a backslash
/// escapes the next character, so `\"` does not end the string).
fn strip_comment(line: &str) -> &str {
    let mut in_s = false;
    let mut in_d = false;
    let mut escaped = false;
    let mut prev_ws = true;
    for (i, c) in line.char_indices() {
        if escaped {
            escaped = false;
            prev_ws = false;
            continue;
        }
        match c {
            '\\' if in_d => escaped = true,
            '\'' if !in_d => in_s = !in_s,
            '"' if !in_s => in_d = !in_d,
            '#' if !in_s && !in_d && prev_ws => return &line[..i],
            _ => {}
        }
        prev_ws = c.is_whitespace();
    }
    line
}

fn unquote(s: &str) -> Result<String, LaneError> {
    let s = s.trim();
    if s.len() >= 2 && s.starts_with('"') && s.ends_with('"') {
        let inner = &s[1..s.len() - 1];
        let mut out = String::new();
        let mut it = inner.chars();
        while let Some(c) = it.next() {
            if c == '\\' {
                match it.next() {
                    Some('n') => out.push('\n'),
                    Some('t') => out.push('\t'),
                    Some('r') => out.push('\r'),
                    Some('x') => {
                        let hex: String = it.by_ref().take(2).collect();
                        let c = u8::from_str_radix(&hex, 16)
                            .ok()
                            .filter(|_| hex.len() == 2)
                            .ok_or_else(|| LaneError::Io(format!("bad \\x escape in {s}")))?;
                        out.push(char::from(c));
                    }
                    Some(o) => out.push(o),
                    None => return Err(LaneError::Io(format!("bad escape in {s}"))),
                }
            } else {
                out.push(c);
            }
        }
        Ok(out)
    } else if s.len() >= 2 && s.starts_with('\'') && s.ends_with('\'') {
        Ok(s[1..s.len() - 1].replace("''", "'"))
    } else if s.starts_with('"') || s.starts_with('\'') {
        Err(LaneError::Io(format!("unterminated quoted string `{s}`")))
    } else {
        Ok(s.to_string())
    }
}

fn parse_yaml_num(s: &str) -> Result<f64, LaneError> {
    let t = unquote(s)?;
    let t = t.trim();
    match t {
        ".nan" | ".NaN" | ".NAN" => return Ok(f64::NAN),
        ".inf" | "+.inf" | ".Inf" | ".INF" => return Ok(f64::INFINITY),
        "-.inf" | "-.Inf" | "-.INF" => return Ok(f64::NEG_INFINITY),
        _ => {}
    }
    t.parse::<f64>()
        .map_err(|e| LaneError::Io(format!("camera_info: `{t}` is not a number: {e}")))
}

fn parse_flow_list(s: &str) -> Result<Vec<f64>, LaneError> {
    let t = s.trim();
    let inner = t
        .strip_prefix('[')
        .and_then(|r| r.strip_suffix(']'))
        .ok_or_else(|| LaneError::Io(format!("camera_info: malformed flow list `{t}`")))?;
    let inner = inner.trim();
    if inner.is_empty() {
        return Ok(Vec::new());
    }
    let mut parts: Vec<&str> = inner.split(',').map(str::trim).collect();
    if parts.last().is_some_and(|p| p.is_empty()) {
        parts.pop(); // trailing comma
    }
    parts.into_iter().map(parse_yaml_num).collect()
}

/// Parses the ROS camera_info YAML subset into top-level (key, value) pairs.
fn parse_yaml_subset(text: &str) -> Result<Vec<(String, YamlValue)>, LaneError> {
    // Logical lines: comments stripped, blank lines dropped, flow lists joined.
    let mut lines: Vec<(usize, String, usize)> = Vec::new(); // (indent, content, line no.)
    let raw: Vec<&str> = text.lines().collect();
    let mut i = 0;
    while i < raw.len() {
        let lno = i + 1;
        let line = strip_comment(raw[i].trim_end_matches('\r')).trim_end();
        i += 1;
        let content = line.trim_start();
        if content.is_empty() || content == "---" || content == "..." || content.starts_with('%') {
            continue;
        }
        if line.starts_with('\t') {
            return Err(LaneError::Io(format!(
                "camera_info line {lno}: tabs are not allowed for indentation"
            )));
        }
        let indent = line.len() - content.len();
        let mut joined = content.to_string();
        // A flow list may continue on the following lines until the brackets balance.
        let depth = |s: &str| s.matches('[').count() as i64 - s.matches(']').count() as i64;
        while depth(&joined) > 0 {
            if i >= raw.len() {
                return Err(LaneError::Io(format!(
                    "camera_info line {lno}: unterminated `[` list"
                )));
            }
            let next = strip_comment(raw[i].trim_end_matches('\r')).trim();
            i += 1;
            joined.push(' ');
            joined.push_str(next);
        }
        lines.push((indent, joined, lno));
    }

    let mut out: Vec<(String, YamlValue)> = Vec::new();
    let mut j = 0;
    while j < lines.len() {
        let (indent, ref content, lno) = lines[j];
        j += 1;
        if indent != 0 {
            return Err(LaneError::Io(format!(
                "camera_info line {lno}: unexpected indentation"
            )));
        }
        let (key, value) = split_key(content).ok_or_else(|| {
            LaneError::Io(format!("camera_info line {lno}: expected `key: value`"))
        })?;
        let key = unquote(key)?;
        if !value.is_empty() {
            out.push((key, YamlValue::Scalar(unquote(value)?)));
            continue;
        }
        // Nested mapping (rows, cols, data) at a deeper indentation.
        let mut rows = None;
        let mut cols = None;
        let mut data: Option<Vec<f64>> = None;
        let mut any = false;
        while j < lines.len() && lines[j].0 > 0 {
            let (sub_indent, ref sub, sub_lno) = lines[j];
            j += 1;
            any = true;
            let (k, v) = split_key(sub).ok_or_else(|| {
                LaneError::Io(format!("camera_info line {sub_lno}: expected `key: value`"))
            })?;
            match unquote(k)?.as_str() {
                "rows" => {
                    rows = Some(unquote(v)?.parse::<usize>().map_err(|e| {
                        LaneError::Io(format!("camera_info line {sub_lno}: rows: {e}"))
                    })?)
                }
                "cols" => {
                    cols = Some(unquote(v)?.parse::<usize>().map_err(|e| {
                        LaneError::Io(format!("camera_info line {sub_lno}: cols: {e}"))
                    })?)
                }
                "data" => {
                    if v.is_empty() {
                        // Block list: `- a` items, indented at least as deep as `data`.
                        let mut d = Vec::new();
                        while j < lines.len()
                            && lines[j].0 >= sub_indent
                            && lines[j].1.starts_with('-')
                        {
                            let item = lines[j].1[1..].trim();
                            d.push(parse_yaml_num(item)?);
                            j += 1;
                        }
                        data = Some(d);
                    } else {
                        data = Some(parse_flow_list(v).map_err(|e| match e {
                            LaneError::Io(m) => LaneError::Io(format!("line {sub_lno}: {m}")),
                            o => o,
                        })?);
                    }
                }
                _ => {} // unknown sub-key: ignored
            }
        }
        if !any {
            out.push((key, YamlValue::Scalar(String::new())));
        } else {
            out.push((
                key,
                YamlValue::Matrix {
                    rows,
                    cols,
                    data: data.unwrap_or_default(),
                },
            ));
        }
    }
    Ok(out)
}

/// Splits `key: value` at the first `:` followed by a space or the line end
/// (outside quotes).
fn split_key(s: &str) -> Option<(&str, &str)> {
    let bytes = s.as_bytes();
    let mut in_s = false;
    let mut in_d = false;
    for (i, &b) in bytes.iter().enumerate() {
        match b {
            b'\'' if !in_d => in_s = !in_s,
            b'"' if !in_s => in_d = !in_d,
            b':' if !in_s && !in_d && (i + 1 == bytes.len() || bytes[i + 1] == b' ') => {
                return Some((s[..i].trim(), s[i + 1..].trim()));
            }
            _ => {}
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobian_matches_finite_differences() {
        let d = Distortion {
            k1: -0.3,
            k2: 0.12,
            p1: 0.001,
            p2: -0.002,
            k3: -0.01,
        };
        let x = [0.31, -0.22];
        let j = distort_jacobian(&d, x);
        let h = 1e-6;
        for c in 0..2 {
            let mut xp = x;
            let mut xm = x;
            xp[c] += h;
            xm[c] -= h;
            let fp = distort(&d, xp);
            let fm = distort(&d, xm);
            for r in 0..2 {
                let fd = (fp[r] - fm[r]) / (2.0 * h);
                assert!(
                    (fd - j[r][c]).abs() < 1e-8,
                    "J[{r}][{c}] {} vs {fd}",
                    j[r][c]
                );
            }
        }
    }

    #[test]
    fn comment_stripping_respects_quotes() {
        assert_eq!(strip_comment("a: 'x # y' # c"), "a: 'x # y' ");
        assert_eq!(strip_comment("a: b#c"), "a: b#c");
        // Found by the camera-yaml fuzz target: an escaped quote does not end
        // a double-quoted string, so the `#` after it is not a comment.
        let line = r#"camera_name: "\"a: 'b' # c\"""#;
        assert_eq!(strip_comment(line), line);
        assert_eq!(unquote(r#""\"a: 'b' # c\"""#).unwrap(), r#""a: 'b' # c""#);
        // Also found by it: a name with a control character is written with
        // escapes and reads back unchanged.
        for name in ["\n", "a\tb\r\n", "bell \u{7}", "q\"\\#", "é ü"] {
            let q = quote_if_needed(name);
            assert!(!q.contains('\n') && !q.contains('\r'), "{q}");
            assert_eq!(unquote(strip_comment(&q)).unwrap(), name, "{q}");
        }
    }
}
