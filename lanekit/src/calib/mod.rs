//! Camera calibration from chessboard photos, and the camera's mounting.
//!
//! - [`chessboard`]: inner-corner detection on grey images with sub-pixel refinement;
//! - [`intrinsics`]: Zhang's closed-form initialisation and Levenberg–Marquardt
//!   refinement of the pinhole + plumb_bob model and every view's pose;
//! - [`extrinsics`]: the camera's height, pitch, roll and yaw on the car from
//!   one view of a board lying flat on the ground at a known position.

pub mod chessboard;
pub mod extrinsics;
pub mod intrinsics;

use crate::LaneError;

/// Relative difference per side within which chessboard photos count as the
/// same camera's: the image size only seeds the principal point (as in
/// OpenCV), so photos a pixel or two larger or smaller than the first (the
/// Udacity set has 1281x721 ones among 1280x720) are used as they are; the
/// first photo's size is the camera's. Anything further off (another
/// camera, a resized photo, a portrait 720x1280 among landscape 1280x720
/// ones) is an error, because its corners would be fitted with the wrong
/// principal point.
pub const PHOTO_SIZE_TOLERANCE: f64 = 0.01;

/// Checks that photo `label` of `size` (width, height px) is the size of
/// the first photo `first_label`, `first`, within [`PHOTO_SIZE_TOLERANCE`]
/// on each side. `testbed calibrate` and the Python `lane.calibrate` both
/// call this, with file names or `images[i]` as labels.
///
/// Errors: [`LaneError::Calibration`] naming both photos and sizes.
///
/// ```
/// use lanekit::calib::check_photo_size;
/// assert!(check_photo_size("a.jpg", (1280, 720), "b.jpg", (1281, 721)).is_ok());
/// let e = check_photo_size("a.jpg", (1280, 720), "b.jpg", (720, 1280)).unwrap_err();
/// assert!(e.to_string().contains("b.jpg is 720x1280"));
/// ```
pub fn check_photo_size(
    first_label: &str,
    first: (u32, u32),
    label: &str,
    size: (u32, u32),
) -> Result<(), LaneError> {
    let close = |a: u32, b: u32| f64::from(a.abs_diff(b)) <= PHOTO_SIZE_TOLERANCE * f64::from(b);
    if close(size.0, first.0) && close(size.1, first.1) {
        return Ok(());
    }
    Err(LaneError::Calibration(format!(
        "photos must all have the same size (within 1 %): {first_label} is {}x{} px, \
         {label} is {}x{} px (W x H); crop or resize them",
        first.0, first.1, size.0, size.1
    )))
}
