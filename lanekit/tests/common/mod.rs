//! Test helpers shared by the lanekit integration tests.
#![allow(dead_code)]
#![allow(clippy::unwrap_used)]

use lanekit::camera::{CameraIntrinsics, CameraModel, Distortion};

/// The Udacity "Advanced Lane Lines" calibration at 1280x720 (a strong barrel
/// lens). `scripts/fixtures/opencv_geometry.py` uses the same numbers
/// (`K_UDACITY`, `D_UDACITY`) for the OpenCV fixtures.
pub fn udacity_camera() -> CameraModel {
    CameraModel::new(
        CameraIntrinsics {
            fx: 1156.94,
            fy: 1152.13,
            cx: 665.95,
            cy: 388.79,
            skew: 0.0,
            width: 1280,
            height: 720,
        },
        Distortion {
            k1: -0.2376,
            k2: -0.0854,
            p1: -0.00079,
            p2: -0.000116,
            k3: 0.1057,
        },
    )
    .unwrap()
}
