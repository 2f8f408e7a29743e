//! Extrinsic (mounting) calibration for the bird's-eye view.
//!
//! From one image of a board lying flat on the ground at a known position in the
//! vehicle frame (ISO: x forward, y left, z up, origin on the ground), recover the
//! camera's [`CameraMount`] (position, height, roll, pitch, yaw, lanekit's
//! convention `R_body = Rz(yaw)·Ry(pitch)·Rx(roll)`, pitch positive looking down):
//!
//! 1. undistort the corners to normalised coordinates with the calibrated camera;
//! 2. homography ground `(x, y)` → normalised image by the normalised DLT,
//!    decomposed into `R`, `t` (the ground plane's pose in the optical frame);
//! 3. `R`, `t` converted to the mount (ZYX Euler angles of `R_body`);
//! 4. Levenberg–Marquardt (Marquardt scaling, central-difference Jacobian) on the
//!    six mount parameters, minimising the pixel reprojection error computed by
//!    [`CameraMount::ground_to_pixel`] itself.

use nalgebra::{DMatrix, DVector, Matrix3};

use super::intrinsics::{
    find_homography, levenberg_marquardt, pose_from_homography, rotation_from_vec,
};
use crate::camera::CameraModel;
use crate::geometry::{ground_homography, CameraMount};
use crate::LaneError;

fn mount_from(p: &[f64]) -> CameraMount {
    CameraMount {
        x: p[0],
        y: p[1],
        height: p[2],
        roll: p[3],
        pitch: p[4],
        yaw: p[5],
    }
}

/// Recovers the camera's mount from one view of a ground board.
///
/// `image_points`: the corners' distorted pixels `(u, v)`; `board_on_ground`: the
/// same corners' positions `(x, y)` on the ground (m, vehicle frame, `z = 0`).
/// Returns the mount and the RMS reprojection error (px).
/// Errors ([`LaneError::Calibration`]): fewer than 4 corners, count mismatch,
/// non-finite values, corners that cannot be undistorted, a degenerate
/// configuration (collinear corners), or a pose with the camera below the ground
/// or outside [`CameraMount::validate`]'s range. Invalid camera:
/// [`LaneError::InvalidConfig`].
pub fn mount_from_ground_board(
    camera: &CameraModel,
    image_points: &[[f64; 2]],
    board_on_ground: &[[f64; 2]],
) -> Result<(CameraMount, f64), LaneError> {
    camera.validate()?;
    let n = image_points.len();
    if n != board_on_ground.len() {
        return Err(LaneError::Calibration(format!(
            "ground board: {n} image corners but {} ground positions",
            board_on_ground.len()
        )));
    }
    if n < 4 {
        return Err(LaneError::Calibration(format!(
            "ground board: too few corners ({n}), at least 4 needed"
        )));
    }
    if !image_points
        .iter()
        .chain(board_on_ground)
        .all(|p| p[0].is_finite() && p[1].is_finite())
    {
        return Err(LaneError::Calibration(
            "ground board: non-finite corner coordinates".into(),
        ));
    }
    let mut xn = Vec::with_capacity(n);
    for px in image_points {
        let d = camera.intrinsics.pixel_to_normalized(*px);
        xn.push(camera.undistort_normalized(d).map_err(|e| {
            LaneError::Calibration(format!(
                "ground board: corner {px:?} not undistortable: {e}"
            ))
        })?);
    }
    let h = find_homography(board_on_ground, &xn)
        .map_err(|e| LaneError::Calibration(format!("ground board: {e}")))?;
    let nf = n as f64;
    let centre = board_on_ground
        .iter()
        .fold([0.0, 0.0], |a, p| [a[0] + p[0] / nf, a[1] + p[1] / nf]);
    let pose = pose_from_homography(&Matrix3::identity(), &h, centre)
        .ok_or_else(|| LaneError::Calibration("ground board: degenerate homography".into()))?;
    // p_cam = R p_veh + t  =>  camera_to_vehicle rotation Rᵀ, centre −Rᵀ t.
    let r = rotation_from_vec(pose.rotation);
    let rcv = r.transpose();
    let c = -(rcv * nalgebra::Vector3::from(pose.translation));
    let r0 = Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
    let rb = rcv * r0.transpose();
    let pitch = (-rb[(2, 0)]).clamp(-1.0, 1.0).asin();
    let roll = rb[(2, 1)].atan2(rb[(2, 2)]);
    let yaw = rb[(1, 0)].atan2(rb[(0, 0)]);
    let mut params = vec![c.x, c.y, c.z, roll, pitch, yaw];
    if c.z.is_nan() || c.z <= 0.0 {
        return Err(LaneError::Calibration(format!(
            "ground board: recovered camera height {} m is not above the ground",
            c.z
        )));
    }
    let m = 2 * n;
    let resid = |p: &[f64], out: &mut [f64]| -> bool {
        let mt = mount_from(p);
        for (k, (g, px)) in board_on_ground.iter().zip(image_points).enumerate() {
            match mt.ground_to_pixel(camera, g[0], g[1]) {
                Some(q) => {
                    out[2 * k] = q[0] - px[0];
                    out[2 * k + 1] = q[1] - px[1];
                }
                None => return false,
            }
        }
        true
    };
    let normal = |p: &[f64], r: &[f64], jtj: &mut DMatrix<f64>, g: &mut DVector<f64>| -> bool {
        let mut j = DMatrix::<f64>::zeros(m, 6);
        let mut rp = vec![0.0; m];
        let mut rm = vec![0.0; m];
        for d in 0..6 {
            let h = 1e-7;
            let mut q = p.to_vec();
            q[d] += h;
            let a = resid(&q, &mut rp);
            q[d] -= 2.0 * h;
            let b = resid(&q, &mut rm);
            if !(a && b) {
                return false;
            }
            for i in 0..m {
                j[(i, d)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        *jtj = j.transpose() * &j;
        *g = j.transpose() * DVector::from_column_slice(r);
        true
    };
    let free = [0, 1, 2, 3, 4, 5];
    levenberg_marquardt(&mut params, &free, m, 100, 1e-14, &resid, &normal)?;
    let mount = mount_from(&params);
    mount.validate().map_err(|e| {
        LaneError::Calibration(format!("ground board: recovered mount invalid: {e}"))
    })?;
    let mut r = vec![0.0; m];
    if !resid(&params, &mut r) {
        return Err(LaneError::Calibration(
            "ground board: corners behind the recovered camera".into(),
        ));
    }
    let rms = (r.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    Ok((mount, rms))
}

/// [`mount_from_ground_board`] followed by [`ground_homography`]: the mount, the
/// homography taking an ideal (undistorted) pixel to the ground `(x, y)` (m,
/// vehicle frame) that lanekit's bird's-eye warp uses, and the RMS (px).
pub fn ground_homography_from_board(
    camera: &CameraModel,
    image_points: &[[f64; 2]],
    board_on_ground: &[[f64; 2]],
) -> Result<(CameraMount, Matrix3<f64>, f64), LaneError> {
    let (mount, rms) = mount_from_ground_board(camera, image_points, board_on_ground)?;
    let h = ground_homography(camera, &mount)?;
    Ok((mount, h, rms))
}
