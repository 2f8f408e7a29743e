//! Camera mounting, ground-plane mapping, the bird's-eye metric grid, the
//! 4-point homography and the 2-D rotation matrix.
//!
//! Frames: vehicle frame ISO (x forward, y left, z up, metres; origin on the
//! ground, by default under the rear axle centre); camera optical frame (z
//! forward, x right, y down); pixels `u` right, `v` down, centres at integers.

use crate::camera::CameraModel;
use crate::LaneError;
use nalgebra::{Matrix2x3, Matrix3, SMatrix, SVector, Vector3};

/// Where the camera sits on the car and how it is turned.
///
/// Orientation: starting from a camera looking straight ahead along the vehicle
/// x axis with its image rows horizontal, the camera body is rotated
/// `R_body = Rz(yaw) · Ry(pitch) · Rx(roll)` (ISO Tait–Bryan z-y'-x'', about
/// vehicle axes): `yaw` positive turns the view to the left, `pitch` positive
/// tilts it down towards the road, `roll` positive lowers the right side of the
/// camera (rotation about the forward axis, ISO sign).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraMount {
    /// Camera centre ahead of the vehicle origin, m.
    pub x: f64,
    /// Camera centre left of the vehicle origin, m.
    pub y: f64,
    /// Camera centre above the ground, m (> 0).
    pub height: f64,
    /// Roll about the forward axis, rad (positive: right side down).
    pub roll: f64,
    /// Pitch, rad (positive: looking down).
    pub pitch: f64,
    /// Yaw, rad (positive: looking left).
    pub yaw: f64,
}

impl Default for CameraMount {
    /// A 1:10 car camera: 0.25 m ahead of the rear axle, 0.15 m high, 15° down.
    fn default() -> Self {
        Self {
            x: 0.25,
            y: 0.0,
            height: 0.15,
            roll: 0.0,
            pitch: 15f64.to_radians(),
            yaw: 0.0,
        }
    }
}

impl CameraMount {
    /// Checks: all fields finite, `height > 0`, |roll|, |pitch| < 90°, |yaw| ≤ 180°.
    pub fn validate(&self) -> Result<(), LaneError> {
        let f = [self.x, self.y, self.height, self.roll, self.pitch, self.yaw];
        if !f.iter().all(|v| v.is_finite()) {
            return Err(LaneError::InvalidConfig(
                "camera mount fields must be finite".into(),
            ));
        }
        if self.height <= 0.0 {
            return Err(LaneError::InvalidConfig(format!(
                "camera mount height {} m must be > 0",
                self.height
            )));
        }
        let half = std::f64::consts::FRAC_PI_2;
        if self.roll.abs() >= half || self.pitch.abs() >= half {
            return Err(LaneError::InvalidConfig(format!(
                "camera mount roll {} and pitch {} rad must be within ±π/2",
                self.roll, self.pitch
            )));
        }
        if self.yaw.abs() > std::f64::consts::PI {
            return Err(LaneError::InvalidConfig(format!(
                "camera mount yaw {} rad must be within ±π",
                self.yaw
            )));
        }
        Ok(())
    }

    /// Rotation `R` taking optical-frame vectors to the vehicle frame, and the
    /// camera centre `t` in the vehicle frame (m): `p_vehicle = R p_optical + t`.
    pub fn camera_to_vehicle(&self) -> (Matrix3<f64>, Vector3<f64>) {
        // Optical axes expressed in the vehicle frame for the neutral camera:
        // x_opt = -y_veh, y_opt = -z_veh, z_opt = x_veh.
        let r0 = Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
        let (sr, cr) = self.roll.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        let (sy, cy) = self.yaw.sin_cos();
        let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
        let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
        let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
        (rz * ry * rx * r0, Vector3::new(self.x, self.y, self.height))
    }

    /// Vehicle-frame point (m) to the optical frame (m).
    pub fn vehicle_to_camera_point(&self, p: [f64; 3]) -> [f64; 3] {
        let (r, t) = self.camera_to_vehicle();
        let q = r.transpose() * (Vector3::new(p[0], p[1], p[2]) - t);
        [q.x, q.y, q.z]
    }

    /// Ground point `(x, y, 0)` of the vehicle frame (m) to the distorted pixel.
    /// `None` when the point is behind the camera plane or not finite. The pixel
    /// may lie outside the image (it is not clipped); far outside the calibrated
    /// field of view the distortion polynomial is not meaningful.
    pub fn ground_to_pixel(&self, cam: &CameraModel, x: f64, y: f64) -> Option<[f64; 2]> {
        cam.project(self.vehicle_to_camera_point([x, y, 0.0]))
    }

    /// Ground point to the ideal (undistorted) pixel with the same `K`.
    pub fn ground_to_ideal_pixel(&self, cam: &CameraModel, x: f64, y: f64) -> Option<[f64; 2]> {
        cam.project_ideal(self.vehicle_to_camera_point([x, y, 0.0]))
    }

    /// Distorted pixel to the ground point `(x, y)` (m, vehicle frame) where its
    /// ray meets `z = 0`. `None` when the ray does not go down (at or above the
    /// horizon), when it meets the ground more than 10 km away, or when the
    /// pixel cannot be undistorted.
    pub fn pixel_to_ground(&self, cam: &CameraModel, px: [f64; 2]) -> Option<[f64; 2]> {
        let ray = cam.unproject(px).ok()?;
        self.ray_to_ground(ray)
    }

    /// Ideal (undistorted) pixel to the ground point; `None` as in
    /// [`pixel_to_ground`](Self::pixel_to_ground).
    pub fn ideal_pixel_to_ground(&self, cam: &CameraModel, px: [f64; 2]) -> Option<[f64; 2]> {
        let xn = cam.intrinsics.pixel_to_normalized(px);
        self.ray_to_ground([xn[0], xn[1], 1.0])
    }

    /// Optical-frame ray (any length) to the ground point; `None` at/above the horizon.
    pub fn ray_to_ground(&self, ray: [f64; 3]) -> Option<[f64; 2]> {
        let (r, t) = self.camera_to_vehicle();
        let d = r * Vector3::new(ray[0], ray[1], ray[2]);
        let n = d.norm();
        if !(n.is_finite() && n > 0.0) {
            return None;
        }
        let d = d / n;
        // Ground must be reached within 10 km: s = height / -d_z ≤ 1e4.
        if -d.z * 1e4 <= t.z {
            return None;
        }
        let s = -t.z / d.z;
        let g = t + d * s;
        Some([g.x, g.y])
    }
}

/// The metric grid of the bird's-eye image: ground rectangle `x ∈ [x_near,
/// x_far]` ahead, `y ∈ [y_right, y_left]` (m, vehicle frame), sampled at
/// `px_per_m`. Row 0 is at `x_far`, the last row at `x_near`; column 0 is at
/// `y_left` and columns go right (y decreasing). Pixel `(u, v)` is the centre of
/// the cell `y = y_left − (u + 0.5)/px_per_m`, `x = x_far − (v + 0.5)/px_per_m`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BirdsEyeGrid {
    /// Near edge, m ahead of the vehicle origin.
    pub x_near: f64,
    /// Far edge, m ahead (> `x_near`).
    pub x_far: f64,
    /// Left edge, m (> `y_right`).
    pub y_left: f64,
    /// Right edge, m (negative to the right of the vehicle).
    pub y_right: f64,
    /// Resolution, pixels per metre (> 0).
    pub px_per_m: f64,
}

/// Largest bird's-eye image side accepted by [`BirdsEyeGrid::validate`], px.
pub const MAX_GRID_SIDE: u32 = 8192;

impl Default for BirdsEyeGrid {
    /// 0.3 m to 2.3 m ahead, ±0.6 m, 100 px/m (a 120×200 image): a 1:10 car's lane.
    fn default() -> Self {
        Self {
            x_near: 0.3,
            x_far: 2.3,
            y_left: 0.6,
            y_right: -0.6,
            px_per_m: 100.0,
        }
    }
}

impl BirdsEyeGrid {
    /// Checks: finite, `x_far > x_near`, `y_left > y_right`, `px_per_m > 0`, both
    /// image sides in `1..=MAX_GRID_SIDE`.
    pub fn validate(&self) -> Result<(), LaneError> {
        let f = [
            self.x_near,
            self.x_far,
            self.y_left,
            self.y_right,
            self.px_per_m,
        ];
        if !f.iter().all(|v| v.is_finite()) {
            return Err(LaneError::InvalidConfig(
                "bird's-eye grid fields must be finite".into(),
            ));
        }
        if self.x_far <= self.x_near || self.y_left <= self.y_right || self.px_per_m <= 0.0 {
            return Err(LaneError::InvalidConfig(format!(
                "bird's-eye grid needs x_far > x_near, y_left > y_right, px_per_m > 0: {self:?}"
            )));
        }
        let w = ((self.y_left - self.y_right) * self.px_per_m).round();
        let h = ((self.x_far - self.x_near) * self.px_per_m).round();
        if !(1.0..=f64::from(MAX_GRID_SIDE)).contains(&w)
            || !(1.0..=f64::from(MAX_GRID_SIDE)).contains(&h)
        {
            return Err(LaneError::InvalidConfig(format!(
                "bird's-eye grid gives a {w}x{h} image; each side must be 1..={MAX_GRID_SIDE}"
            )));
        }
        Ok(())
    }

    /// Image width, px: `round((y_left − y_right) px_per_m)` (0 for an invalid grid).
    pub fn width(&self) -> u32 {
        side((self.y_left - self.y_right) * self.px_per_m)
    }

    /// Image height, px: `round((x_far − x_near) px_per_m)` (0 for an invalid grid).
    pub fn height(&self) -> u32 {
        side((self.x_far - self.x_near) * self.px_per_m)
    }

    /// Bird's-eye pixel `(u, v)` to the ground point `[x, y]` (m, vehicle frame).
    #[inline]
    pub fn pixel_to_ground(&self, u: f64, v: f64) -> [f64; 2] {
        [
            self.x_far - (v + 0.5) / self.px_per_m,
            self.y_left - (u + 0.5) / self.px_per_m,
        ]
    }

    /// Ground point `(x, y)` (m) to the bird's-eye pixel `[u, v]`.
    #[inline]
    pub fn ground_to_pixel(&self, x: f64, y: f64) -> [f64; 2] {
        [
            (self.y_left - y) * self.px_per_m - 0.5,
            (self.x_far - x) * self.px_per_m - 0.5,
        ]
    }

    /// The affine map bird's-eye pixel → ground `[x, y, 1]` as a 3×3 matrix.
    pub fn pixel_to_ground_matrix(&self) -> Matrix3<f64> {
        let s = 1.0 / self.px_per_m;
        Matrix3::new(
            0.0,
            -s,
            self.x_far - 0.5 * s,
            -s,
            0.0,
            self.y_left - 0.5 * s,
            0.0,
            0.0,
            1.0,
        )
    }
}

fn side(v: f64) -> u32 {
    let r = v.round();
    if r.is_finite() && r >= 1.0 && r <= f64::from(u32::MAX) {
        r as u32
    } else {
        0
    }
}

/// The homography taking the four `src` points to the four `dst` points (px),
/// normalised so that `H[2][2] = 1` (= `cv2.getPerspectiveTransform`).
///
/// Solves OpenCV's 8×8 linear system (with `h33 = 1`) by LU with full
/// pivoting. Errors ([`LaneError::Geometry`]): a non-finite coordinate, three
/// collinear points among `src` or among `dst` (the map is then degenerate), or
/// a singular system.
pub fn perspective_transform(
    src: &[[f64; 2]; 4],
    dst: &[[f64; 2]; 4],
) -> Result<Matrix3<f64>, LaneError> {
    for p in src.iter().chain(dst.iter()) {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(LaneError::Geometry(format!(
                "perspective_transform: non-finite point {p:?}"
            )));
        }
    }
    for (name, pts) in [("src", src), ("dst", dst)] {
        if let Some(tri) = collinear_triple(pts) {
            return Err(LaneError::Geometry(format!(
                "perspective_transform: {name} points {tri:?} are collinear (or coincide)"
            )));
        }
    }
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for i in 0..4 {
        let [x, y] = src[i];
        let [u, v] = dst[i];
        a[(i, 0)] = x;
        a[(i, 1)] = y;
        a[(i, 2)] = 1.0;
        a[(i, 6)] = -x * u;
        a[(i, 7)] = -y * u;
        a[(i + 4, 3)] = x;
        a[(i + 4, 4)] = y;
        a[(i + 4, 5)] = 1.0;
        a[(i + 4, 6)] = -x * v;
        a[(i + 4, 7)] = -y * v;
        b[i] = u;
        b[i + 4] = v;
    }
    let h = a
        .full_piv_lu()
        .solve(&b)
        .ok_or_else(|| LaneError::Geometry("perspective_transform: singular system".into()))?;
    if !h.iter().all(|v| v.is_finite()) {
        return Err(LaneError::Geometry(
            "perspective_transform: non-finite solution".into(),
        ));
    }
    Ok(Matrix3::new(
        h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0,
    ))
}

/// Returns the first triple of (nearly) collinear points: twice the triangle
/// area below `1e-9 ×` the squared largest side of the quadrilateral.
fn collinear_triple(p: &[[f64; 2]; 4]) -> Option<[usize; 3]> {
    let mut scale: f64 = 0.0;
    for i in 0..4 {
        for j in 0..4 {
            let d = (p[i][0] - p[j][0]).powi(2) + (p[i][1] - p[j][1]).powi(2);
            scale = scale.max(d);
        }
    }
    if scale == 0.0 {
        return Some([0, 1, 2]);
    }
    for tri in [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]] {
        let [a, b, c] = tri.map(|k| p[k]);
        let area2 = ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])).abs();
        if area2 <= 1e-9 * scale {
            return Some(tri);
        }
    }
    None
}

/// The 2×3 affine matrix of a rotation by `angle_deg` degrees (positive =
/// counter-clockwise in the displayed image, i.e. with `v` down) about `center`
/// (px), scaled by `scale` (= `cv2.getRotationMatrix2D`):
/// `[[α, β, (1−α) cx − β cy], [−β, α, β cx + (1−α) cy]]`, `α = s cos θ`, `β = s sin θ`.
/// It maps source pixels to destination pixels. Non-finite input gives a
/// non-finite matrix (checked by the callers that use it).
pub fn rotation_matrix_2d(center: [f64; 2], angle_deg: f64, scale: f64) -> Matrix2x3<f64> {
    let a = angle_deg * std::f64::consts::PI / 180.0;
    let alpha = a.cos() * scale;
    let beta = a.sin() * scale;
    let [cx, cy] = center;
    Matrix2x3::new(
        alpha,
        beta,
        (1.0 - alpha) * cx - beta * cy,
        -beta,
        alpha,
        beta * cx + (1.0 - alpha) * cy,
    )
}

/// The homography taking an ideal (undistorted) pixel of `cam` to the ground
/// point `(x, y)` (m, vehicle frame) for the camera on `mount`:
/// `[x y 1]ᵀ ∝ H [u v 1]ᵀ`, normalised so that `H[2][2] = 1` when possible.
/// The homogeneous `w` of `H [u v 1]ᵀ` is positive exactly for pixels whose ray
/// meets the ground in front of the camera (`w ≤ 0`: on or above the horizon).
/// Errors: invalid camera or mount ([`LaneError::InvalidConfig`]), singular map
/// ([`LaneError::Geometry`]).
pub fn ground_homography(
    cam: &CameraModel,
    mount: &CameraMount,
) -> Result<Matrix3<f64>, LaneError> {
    cam.validate()?;
    mount.validate()?;
    let (r, t) = mount.camera_to_vehicle();
    let rt = r.transpose();
    // Ground (x, y, 1) -> optical: R^T (x e1 + y e2 - t).
    let m = Matrix3::from_columns(&[
        rt.column(0).into_owned(),
        rt.column(1).into_owned(),
        -(rt * t),
    ]);
    let g2p = cam.intrinsics.matrix() * m;
    let p2g = g2p
        .try_inverse()
        .ok_or_else(|| LaneError::Geometry("ground_homography: singular map".into()))?;
    // With H = g2p⁻¹ exactly, H·[u v 1]ᵀ = g / z_cam for a ground point g at
    // depth z_cam, so w > 0 exactly for pixels whose ray meets the ground in
    // front of the camera; scaling by |h33| keeps that sign.
    let mut h = p2g;
    let s = h[(2, 2)];
    if s.is_finite() && s.abs() > 1e-300 {
        h /= s.abs();
    }
    if !h.iter().all(|v| v.is_finite()) {
        return Err(LaneError::Geometry(
            "ground_homography: non-finite result".into(),
        ));
    }
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neutral_mount_axes() {
        let m = CameraMount {
            x: 0.0,
            y: 0.0,
            height: 1.0,
            roll: 0.0,
            pitch: 0.0,
            yaw: 0.0,
        };
        let (r, _) = m.camera_to_vehicle();
        // optical z (forward) -> vehicle x
        let z = r * Vector3::new(0.0, 0.0, 1.0);
        assert!((z - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-15);
        let x = r * Vector3::new(1.0, 0.0, 0.0);
        assert!((x - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-15);
    }
}
