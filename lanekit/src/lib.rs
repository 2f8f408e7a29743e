//! Monocular classical lane detection.
//!
//! The seed's pipeline, every stage a public free function over concrete
//! image types (`image::RgbImage` for 3-channel 8-bit frames in either BGR or
//! RGB order, `image::GrayImage` for single channels and binary masks), plus
//! [`pipeline::LanePipeline`], which runs the whole chain per frame from one
//! precomputed lookup table and preallocated buffers.
//!
//! Frames and units:
//! - image pixels: `u` to the right, `v` down, origin at the top-left pixel centre;
//! - camera optical frame: z forward along the optical axis, x right, y down;
//! - vehicle frame (ISO): x forward, y left, z up, metres; angles in radians,
//!   positive counter-clockwise (left).
//!
//! Modules:
//! - [`camera`]: intrinsics, plumb_bob distortion, ROS `camera_info` YAML;
//! - [`geometry`]: camera mounting, ground homography, bird's-eye metric grid,
//!   4-point homography, 2-D rotation matrix;
//! - [`warp`]: resize, rotate, undistort, perspective warp and the composed
//!   fixed-point remap table;
//! - [`color`]: BGR/RGB to HSV/HLS/grey with OpenCV 8-bit semantics;
//! - [`filter`]: Gaussian blur, binary threshold, morphology;
//! - [`search`]: histogram, sliding windows, polynomial fit, the per-frame detector, speed-adaptive ROI;
//! - [`tracker`]: the lane tracker, an extended Kalman filter on a clothoid lane model
//!   predicted from odometry (state at the rear axle, with its covariance);
//! - [`pipeline`]: the configured per-frame chain and the [`search::LaneEstimate`] output;
//! - [`setup`]: configuring the pipeline for any camera: lane metrics, bird's-eye
//!   geometry from a mount or four points, and the geometry found in one frame of a
//!   straight road ([`setup::birds_eye_from_straight_road`]);
//! - [`synth`]: a synthetic camera rendering flat roads (the ground truth of the tests);
//! - [`calib`]: chessboard detection, intrinsic and extrinsic (mounting) calibration;
//! - [`io`]: bounded, non-blocking reading of input files (images, camera_info YAML).

pub mod arc;
pub mod calib;
pub mod camera;
pub mod color;
pub mod contrast;
mod error;
pub mod filter;
mod fused;
pub mod geometry;
pub mod io;
pub mod pipeline;
pub mod search;
pub mod setup;
pub mod synth;
pub mod tracker;
pub mod warp;

pub use error::LaneError;

/// Order of the three channels of an 8-bit colour image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum ChannelOrder {
    /// Blue, green, red: what OpenCV (`cv2.imread`, `cv2.VideoCapture`) produces.
    #[default]
    Bgr,
    /// Red, green, blue: what the `image` crate decodes.
    Rgb,
}

// The crate README's example, compiled and run with the doc tests (the README is
// the crate's page on crates.io; this item is not part of the API).
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
