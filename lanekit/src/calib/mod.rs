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
