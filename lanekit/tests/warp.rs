#![allow(clippy::unwrap_used)]
//! Warp stages and the composed remap table: OpenCV parity on real photos
//! (fixtures from scripts/fixtures/opencv_geometry.py, opencv-python-headless
//! 5.1.0.95), analytic properties of the table, composed-vs-chained on a
//! full-size photo, and bad input.

use image::{GrayImage, Rgb, RgbImage};
use lanekit::camera::{CameraIntrinsics, CameraModel, Distortion};
use lanekit::geometry::{perspective_transform, BirdsEyeGrid, CameraMount};
use lanekit::warp::{
    resize, resize_gray, rotate, undistort, warp_birds_eye, warp_perspective, BirdsEye,
    GeometryChain, RemapTable,
};
use lanekit::LaneError;

mod common;
use nalgebra::{Matrix3, Vector3};
use serde_json::Value;

fn data(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn repo(path: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(path)
}

fn fixture() -> Value {
    serde_json::from_str(include_str!("data/opencv_geometry.json")).unwrap()
}

fn png(name: &str) -> RgbImage {
    image::open(data(name)).unwrap().to_rgb8()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn mat3(v: &Value) -> Matrix3<f64> {
    let r: Vec<Vec<f64>> = serde_json::from_value(v.clone()).unwrap();
    Matrix3::new(
        r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
    )
}

fn camera_from(k: &Value, d: &Value, w: u32, h: u32) -> CameraModel {
    let k = mat3(k);
    let d: Vec<f64> = serde_json::from_value(d.clone()).unwrap();
    CameraModel::new(
        CameraIntrinsics {
            fx: k[(0, 0)],
            fy: k[(1, 1)],
            cx: k[(0, 2)],
            cy: k[(1, 2)],
            skew: k[(0, 1)],
            width: w,
            height: h,
        },
        Distortion::from_array([d[0], d[1], d[2], d[3], d[4]]),
    )
    .unwrap()
}

/// Mean and max absolute difference over the pixels where `mask(u, v)` holds.
fn diff_stats(a: &RgbImage, b: &RgbImage, mask: impl Fn(u32, u32) -> bool) -> (f64, u8, usize) {
    assert_eq!(a.dimensions(), b.dimensions());
    let (mut sum, mut max, mut n) = (0u64, 0u8, 0usize);
    for (u, v, p) in a.enumerate_pixels() {
        if !mask(u, v) {
            continue;
        }
        let q = b.get_pixel(u, v);
        for c in 0..3 {
            let d = p[c].abs_diff(q[c]);
            sum += u64::from(d);
            max = max.max(d);
        }
        n += 1;
    }
    (sum as f64 / (3 * n).max(1) as f64, max, n)
}

/// Source position `s` at least `m` px inside a `w×h` source.
fn inside(s: [f64; 2], w: u32, h: u32, m: f64) -> bool {
    s[0] >= m && s[1] >= m && s[0] <= f64::from(w) - 1.0 - m && s[1] <= f64::from(h) - 1.0 - m
}

fn op<'a>(fx: &'a Value, name: &str) -> &'a Value {
    fx["ops"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["name"] == name)
        .unwrap()
}

fn check_parity(name: &str, ours: &RgbImage, cv: &RgbImage, mask: impl Fn(u32, u32) -> bool) {
    let (mean, max, n) = diff_stats(ours, cv, mask);
    println!("{name}: mean abs diff {mean:.4}, max {max}, over {n} px");
    assert!(n > 1000, "{name}: mask too small ({n})");
    assert!(mean <= 1.0, "{name}: mean abs diff {mean}");
    assert!(max <= 3, "{name}: max abs diff {max}");
}

#[test]
fn channel_order_png_and_jpeg() {
    let fx = fixture();
    // The PNG inputs were written by cv2.imwrite from BGR arrays: the image
    // crate decodes them as RGB, i.e. the reversed cv2 triple.
    for name in ["adv_in", "p1_in"] {
        let meta = &fx["images"][name];
        let img = png(meta["file"].as_str().unwrap());
        for s in meta["samples_uv_bgr"].as_array().unwrap() {
            let (u, v) = (s[0].as_u64().unwrap() as u32, s[1].as_u64().unwrap() as u32);
            let bgr: Vec<u8> = serde_json::from_value(s[2].clone()).unwrap();
            assert_eq!(img.get_pixel(u, v).0, [bgr[2], bgr[1], bgr[0]]);
        }
    }
    // JPEG: the image crate's decoder is not libjpeg (pixels differ by a few
    // levels), but the per-channel means agree with cv2's reversed to < 1 level.
    for (path, meta) in fx["jpeg_means_bgr"].as_object().unwrap() {
        let img = image::open(repo(path)).unwrap().to_rgb8();
        let size: Vec<u32> = serde_json::from_value(meta["size"].clone()).unwrap();
        assert_eq!((img.width(), img.height()), (size[0], size[1]));
        let mut sum = [0f64; 3];
        for p in img.pixels() {
            for c in 0..3 {
                sum[c] += f64::from(p[c]);
            }
        }
        let n = f64::from(img.width() * img.height());
        let rgb = sum.map(|s| s / n);
        let bgr: Vec<f64> = serde_json::from_value(meta["mean_bgr"].clone()).unwrap();
        // Discriminating: blue and red means differ by more than the tolerance.
        assert!((bgr[0] - bgr[2]).abs() > 5.0);
        for c in 0..3 {
            assert!(
                (rgb[c] - bgr[2 - c]).abs() < 1.0,
                "{path}: {rgb:?} vs reversed {bgr:?}"
            );
        }
    }
}

#[test]
fn resize_parity_with_opencv() {
    let fx = fixture();
    for name in [
        "adv_in_resize_160x120",
        "adv_in_resize_416x234",
        "p1_in_resize_200x150",
    ] {
        let o = op(&fx, name);
        let input = png(fx["images"][o["input"].as_str().unwrap()]["file"]
            .as_str()
            .unwrap());
        let cv = png(o["file"].as_str().unwrap());
        let (w, h) = (
            o["params"]["width"].as_u64().unwrap() as u32,
            o["params"]["height"].as_u64().unwrap() as u32,
        );
        let ours = resize(&input, w, h).unwrap();
        check_parity(name, &ours, &cv, |_, _| true);
        // Grey twin agrees with the colour version channel by channel.
        let g = GrayImage::from_fn(input.width(), input.height(), |u, v| {
            image::Luma([input.get_pixel(u, v)[1]])
        });
        let rg = resize_gray(&g, w, h).unwrap();
        assert!(rg
            .enumerate_pixels()
            .all(|(u, v, p)| p[0] == ours.get_pixel(u, v)[1]));
    }
}

#[test]
fn rotate_parity_with_opencv() {
    let fx = fixture();
    for name in ["adv_in_rotate_10", "p1_in_rotate_m7"] {
        let o = op(&fx, name);
        let input = png(fx["images"][o["input"].as_str().unwrap()]["file"]
            .as_str()
            .unwrap());
        let cv = png(o["file"].as_str().unwrap());
        let ang = f(&o["params"]["angle_deg"]);
        let ours = rotate(&input, ang).unwrap();
        let (w, h) = input.dimensions();
        // Inverse rotation about the centre (independent closed form).
        let (c, s) = (ang.to_radians().cos(), ang.to_radians().sin());
        let (cx, cy) = (f64::from(w - 1) / 2.0, f64::from(h - 1) / 2.0);
        let src = |u: u32, v: u32| {
            let (du, dv) = (f64::from(u) - cx, f64::from(v) - cy);
            [cx + c * du - s * dv, cy + s * du + c * dv]
        };
        check_parity(name, &ours, &cv, |u, v| inside(src(u, v), w, h, 2.0));
    }
}

#[test]
fn undistort_parity_with_opencv() {
    let fx = fixture();
    let o = op(&fx, "adv_in_undistort");
    let input = png("opencv_geometry_adv_in.png");
    let cv = png(o["file"].as_str().unwrap());
    let (w, h) = input.dimensions();
    let cam = camera_from(&o["params"]["K"], &o["params"]["D"], w, h);
    let ours = undistort(&input, &cam).unwrap();
    check_parity("undistort", &ours, &cv, |u, v| {
        inside(cam.distort_pixel([f64::from(u), f64::from(v)]), w, h, 2.0)
    });
}

#[test]
fn warp_perspective_parity_with_opencv() {
    let fx = fixture();
    let o = op(&fx, "adv_in_warp");
    let input = png("opencv_geometry_adv_in.png");
    let cv = png(o["file"].as_str().unwrap());
    let p = &o["params"];
    let pts = |v: &Value| -> [[f64; 2]; 4] {
        let r: Vec<[f64; 2]> = serde_json::from_value(v.clone()).unwrap();
        [r[0], r[1], r[2], r[3]]
    };
    let h = perspective_transform(&pts(&p["src"]), &pts(&p["dst"])).unwrap();
    let hcv = mat3(&p["H"]);
    assert!((h - hcv).abs().max() <= 1e-9 * hcv.abs().max());
    let (w, hh) = (
        p["width"].as_u64().unwrap() as u32,
        p["height"].as_u64().unwrap() as u32,
    );
    let ours = warp_perspective(&input, &h, w, hh).unwrap();
    let hi = h.try_inverse().unwrap();
    let (sw, sh) = input.dimensions();
    check_parity("warp_perspective", &ours, &cv, |u, v| {
        let q = hi * Vector3::new(f64::from(u), f64::from(v), 1.0);
        inside([q.x / q.z, q.y / q.z], sw, sh, 2.0)
    });
}

#[test]
fn remap_identity_and_shifts_are_exact() {
    let img = RgbImage::from_fn(37, 23, |u, v| {
        Rgb([(u * 7 + v) as u8, (v * 11) as u8, ((u * v) % 256) as u8])
    });
    let id = RemapTable::from_fn(37, 23, 37, 23, |u, v| Some([u, v])).unwrap();
    assert_eq!(id.remap(&img).unwrap(), img);
    // Integer shift: exact copy, with 0 where the source is missing.
    let sh = RemapTable::from_fn(37, 23, 37, 23, |u, v| Some([u + 3.0, v - 2.0])).unwrap();
    let out = sh.remap(&img).unwrap();
    for (u, v, p) in out.enumerate_pixels() {
        let expect = if u + 3 < 37 && v >= 2 {
            *img.get_pixel(u + 3, v - 2)
        } else {
            Rgb([0, 0, 0])
        };
        assert_eq!(*p, expect, "{u},{v}");
    }
    // Half-pixel shift: the rounded (half up) mean of two neighbours.
    let half = RemapTable::from_fn(36, 23, 37, 23, |u, v| Some([u + 0.5, v])).unwrap();
    let out = half.remap(&img).unwrap();
    for (u, v, p) in out.enumerate_pixels() {
        for c in 0..3 {
            let a = u32::from(img.get_pixel(u, v)[c]);
            let b = u32::from(img.get_pixel(u + 1, v)[c]);
            assert_eq!(u32::from(p[c]), (a + b).div_ceil(2));
        }
    }
    // A quarter of a pixel past the last column blends with the black border.
    let edge = RemapTable::from_fn(1, 1, 37, 23, |_, _| Some([36.25, 5.0])).unwrap();
    let p = edge.remap(&img).unwrap();
    for c in 0..3 {
        let a = f64::from(img.get_pixel(36, 5)[c]) * 0.75;
        assert!((f64::from(p.get_pixel(0, 0)[c]) - a).abs() <= 0.5 + 1e-9);
    }
    assert_eq!(edge.valid_pixels(), 1);
    // Gray and fused channel paths agree with the colour path.
    let gray = GrayImage::from_fn(37, 23, |u, v| image::Luma([img.get_pixel(u, v)[2]]));
    let t =
        RemapTable::from_fn(30, 20, 37, 23, |u, v| Some([u * 1.17 + 0.3, v * 0.9 + 1.7])).unwrap();
    let rgb = t.remap(&img).unwrap();
    let g = t.remap_gray(&gray).unwrap();
    let mut fused = GrayImage::new(30, 20);
    t.remap_map_into(&img, |p| p[2], &mut fused).unwrap();
    for (u, v, p) in g.enumerate_pixels() {
        assert_eq!(p[0], rgb.get_pixel(u, v)[2]);
        assert_eq!(fused.get_pixel(u, v)[0], p[0]);
    }
}

fn udacity_camera_640() -> CameraModel {
    common::udacity_camera().scaled(640, 480).unwrap()
}

fn udacity_homography_chain() -> GeometryChain {
    // The classic Udacity trapezoid (1280x720), scaled to 640x480.
    let s = [0.5, 480.0 / 720.0];
    let src = [
        [585.0, 455.0],
        [705.0, 455.0],
        [1130.0, 720.0],
        [190.0, 720.0],
    ]
    .map(|p| [(p[0] + 0.5) * s[0] - 0.5, (p[1] + 0.5) * s[1] - 0.5]);
    let dst = [[80.0, 0.0], [240.0, 0.0], [240.0, 479.0], [80.0, 479.0]];
    GeometryChain {
        resize: Some((640, 480)),
        rotate_deg: 10.0,
        undistort: Some(udacity_camera_640()),
        birds_eye: BirdsEye::Homography {
            h: perspective_transform(&src, &dst).unwrap(),
            width: 320,
            height: 480,
        },
    }
}

/// Pixels that are away from the black borders in both images (interpolation
/// across an intermediate border differs between one and four resamplings).
fn interior<'a>(a: &'a RgbImage, b: &'a RgbImage) -> impl Fn(u32, u32) -> bool + 'a {
    let (w, h) = a.dimensions();
    move |u, v| {
        let lo = |x: u32| x.saturating_sub(2);
        for vv in lo(v)..=(v + 2).min(h - 1) {
            for uu in lo(u)..=(u + 2).min(w - 1) {
                if a.get_pixel(uu, vv).0 == [0, 0, 0] || b.get_pixel(uu, vv).0 == [0, 0, 0] {
                    return false;
                }
            }
        }
        true
    }
}

/// Mean abs difference of `a(u, v)` against `b(u + dx, v + dy)` over the interior.
fn shifted_mean(a: &RgbImage, b: &RgbImage, dx: i64, dy: i64) -> f64 {
    let m = interior(a, b);
    let (w, h) = a.dimensions();
    let (mut sum, mut n) = (0u64, 0u64);
    for v in 3..h - 3 {
        for u in 3..w - 3 {
            let (ub, vb) = ((i64::from(u) + dx) as u32, (i64::from(v) + dy) as u32);
            if !(m(u, v) && m(ub, vb)) {
                continue;
            }
            for c in 0..3 {
                sum += u64::from(a.get_pixel(u, v)[c].abs_diff(b.get_pixel(ub, vb)[c]));
            }
            n += 3;
        }
    }
    sum as f64 / n.max(1) as f64
}

/// Composed and chained differ by interpolation only: small mean difference,
/// and no misalignment (a one-pixel shift in any direction is clearly worse).
fn assert_close_and_aligned(name: &str, composed: &RgbImage, chained: &RgbImage, mean_max: f64) {
    let (mean, max, n) = diff_stats(composed, chained, interior(composed, chained));
    println!("{name}: composed vs chained mean abs diff {mean:.3}, max {max}, over {n} px");
    assert!(n > 1000, "{name}: interior too small: {n}");
    assert!(mean <= mean_max, "{name}: mean abs diff {mean}");
    let m0 = shifted_mean(composed, chained, 0, 0);
    for (dx, dy) in [(-1, 0), (1, 0), (0, -1), (0, 1)] {
        let ms = shifted_mean(composed, chained, dx, dy);
        println!("{name}: shifted by ({dx}, {dy}): {ms:.3}");
        assert!(
            m0 < 0.85 * ms,
            "{name}: shift ({dx},{dy}) fits better: {ms} vs {m0}"
        );
    }
}

#[test]
fn composed_table_matches_chained_stages_on_a_photo() {
    let img = image::open(repo(
        "data/udacity/CarND-Advanced-Lane-Lines/test_images/test1.jpg",
    ))
    .unwrap()
    .to_rgb8();
    let chain = udacity_homography_chain();
    let table = chain.build_table(img.width(), img.height()).unwrap();
    assert_eq!((table.width(), table.height()), (320, 480));
    assert_eq!(table.src_size(), (1280, 720));
    let mut composed = RgbImage::new(320, 480);
    table.remap_into(&img, &mut composed).unwrap();
    let chained = chain.apply_stages(&img).unwrap();
    // Measured 2.8: one bilinear sample of the 1280x720 frame against four
    // resamplings (the 2:1 resize averages pixel pairs; the chained warp blurs).
    assert_close_and_aligned("homography chain", &composed, &chained, 3.5);

    // Metric (mount) bird's-eye straight from the distorted image, 5° rotation.
    let cam = udacity_camera_640();
    let chain = GeometryChain {
        resize: Some((640, 480)),
        rotate_deg: 5.0,
        undistort: None,
        birds_eye: BirdsEye::Mount {
            camera: cam,
            mount: CameraMount {
                x: 1.5,
                y: 0.0,
                height: 1.4,
                roll: 0.0,
                pitch: 0.06,
                yaw: 0.0,
            },
            grid: BirdsEyeGrid {
                x_near: 5.0,
                x_far: 15.0,
                y_left: 3.0,
                y_right: -3.0,
                px_per_m: 25.0,
            },
        },
    };
    let table = chain.build_table(1280, 720).unwrap();
    let composed = table.remap(&img).unwrap();
    let chained = chain.apply_stages(&img).unwrap();
    assert_close_and_aligned("mount chain", &composed, &chained, 3.5);
}

#[test]
fn mount_birds_eye_maps_ground_points_to_grid_pixels() {
    // Render a camera image of a ground dot with a pinhole model, warp it to the
    // grid and find the dot at the grid pixel of its ground position.
    let cam = CameraModel::pinhole(320, 240, 250.0, 250.0, 159.5, 119.5).unwrap();
    let mount = CameraMount {
        x: 0.5,
        y: 0.0,
        height: 1.2,
        roll: 0.0,
        pitch: 0.25,
        yaw: 0.0,
    };
    let grid = BirdsEyeGrid {
        x_near: 3.0,
        x_far: 13.0,
        y_left: 3.0,
        y_right: -3.0,
        px_per_m: 10.0,
    };
    let (gx, gy) = (7.05, 0.85);
    let img = RgbImage::from_fn(320, 240, |u, v| {
        match mount.pixel_to_ground(&cam, [f64::from(u), f64::from(v)]) {
            Some(g) if (g[0] - gx).abs() < 0.3 && (g[1] - gy).abs() < 0.3 => Rgb([255, 255, 255]),
            _ => Rgb([0, 0, 0]),
        }
    });
    let be = warp_birds_eye(&img, &cam, &mount, &grid).unwrap();
    let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
    for (u, v, p) in be.enumerate_pixels() {
        let w = f64::from(p[0]) / 255.0;
        su += w * f64::from(u);
        sv += w * f64::from(v);
        n += w;
    }
    let expect = grid.ground_to_pixel(gx, gy);
    assert!(
        (su / n - expect[0]).abs() < 0.5 && (sv / n - expect[1]).abs() < 0.5,
        "{} {} vs {expect:?}",
        su / n,
        sv / n
    );
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let empty = RgbImage::new(0, 0);
    let cam = CameraModel::pinhole(64, 48, 50.0, 50.0, 31.5, 23.5).unwrap();
    assert!(matches!(
        resize(&empty, 10, 10),
        Err(LaneError::BadImage(_))
    ));
    assert!(matches!(rotate(&empty, 10.0), Err(LaneError::BadImage(_))));
    assert!(matches!(
        undistort(&empty, &cam),
        Err(LaneError::BadImage(_))
    ));
    assert!(matches!(
        warp_perspective(&empty, &Matrix3::identity(), 10, 10),
        Err(LaneError::BadImage(_))
    ));
    let img = RgbImage::new(64, 48);
    assert!(resize(&img, 0, 10).is_err());
    assert!(rotate(&img, f64::NAN).is_err());
    // Image size different from the camera's.
    assert!(matches!(
        undistort(&RgbImage::new(60, 48), &cam),
        Err(LaneError::BadImage(_))
    ));
    // Singular or non-finite homography.
    assert!(matches!(
        warp_perspective(&img, &Matrix3::zeros(), 10, 10),
        Err(LaneError::Geometry(_))
    ));
    let mut nan = Matrix3::identity();
    nan[(0, 1)] = f64::NAN;
    assert!(matches!(
        warp_perspective(&img, &nan, 10, 10),
        Err(LaneError::Geometry(_))
    ));
    // remap with the wrong source or output size.
    let t = RemapTable::from_fn(10, 10, 64, 48, |u, v| Some([u, v])).unwrap();
    let mut out = RgbImage::new(10, 10);
    assert!(matches!(
        t.remap_into(&RgbImage::new(64, 47), &mut out),
        Err(LaneError::BadImage(_))
    ));
    assert!(matches!(
        t.remap_into(&empty, &mut out),
        Err(LaneError::BadImage(_))
    ));
    assert!(matches!(
        t.remap_into(&img, &mut RgbImage::new(9, 10)),
        Err(LaneError::BadImage(_))
    ));
    assert!(matches!(
        t.remap_gray_into(&GrayImage::new(64, 47), &mut GrayImage::new(10, 10)),
        Err(LaneError::BadImage(_))
    ));
    assert!(RemapTable::from_fn(0, 10, 64, 48, |u, v| Some([u, v])).is_err());
    assert!(RemapTable::from_fn(10, 10, 1, 48, |u, v| Some([u, v])).is_err());
    // NaN positions from the map give 0, not a panic.
    let t = RemapTable::from_fn(4, 4, 64, 48, |_, _| Some([f64::NAN, 1.0])).unwrap();
    assert_eq!(t.valid_pixels(), 0);

    // Chain: a camera looking at the sky sees no grid cell.
    let sky = GeometryChain {
        resize: None,
        rotate_deg: 0.0,
        undistort: None,
        birds_eye: BirdsEye::Mount {
            camera: cam,
            mount: CameraMount {
                pitch: -0.9,
                ..CameraMount::default()
            },
            grid: BirdsEyeGrid::default(),
        },
    };
    assert!(matches!(
        sky.build_table(64, 48),
        Err(LaneError::Geometry(_))
    ));
    assert!(sky.apply_stages(&img).is_err());
    // Chain configuration errors.
    let mut c = udacity_homography_chain();
    c.rotate_deg = f64::NAN;
    assert!(matches!(c.validate(), Err(LaneError::InvalidConfig(_))));
    let mut c = udacity_homography_chain();
    c.resize = Some((320, 240)); // undistort camera is 640x480
    assert!(matches!(
        c.build_table(1280, 720),
        Err(LaneError::InvalidConfig(_))
    ));
    let mut c = udacity_homography_chain();
    c.birds_eye = BirdsEye::Homography {
        h: Matrix3::zeros(),
        width: 10,
        height: 10,
    };
    assert!(matches!(
        c.build_table(1280, 720),
        Err(LaneError::Geometry(_))
    ));
    assert!(matches!(
        udacity_homography_chain().build_table(0, 0),
        Err(LaneError::InvalidConfig(_))
    ));
    assert!(udacity_homography_chain().apply_stages(&empty).is_err());
}

#[test]
fn read_image_channel_orders() {
    let fx = fixture();
    let meta = &fx["images"]["adv_in"];
    let path = data(meta["file"].as_str().unwrap());
    let bgr = lanekit::warp::read_image(&path, lanekit::ChannelOrder::Bgr).unwrap();
    let rgb = lanekit::warp::read_image(&path, lanekit::ChannelOrder::Rgb).unwrap();
    for s in meta["samples_uv_bgr"].as_array().unwrap() {
        let (u, v) = (s[0].as_u64().unwrap() as u32, s[1].as_u64().unwrap() as u32);
        let cv: Vec<u8> = serde_json::from_value(s[2].clone()).unwrap();
        // BGR order equals cv2.imread's triple exactly (PNG is lossless).
        assert_eq!(bgr.get_pixel(u, v).0.to_vec(), cv);
        assert_eq!(rgb.get_pixel(u, v).0, [cv[2], cv[1], cv[0]]);
    }
    assert!(matches!(
        lanekit::warp::read_image(data("no_such_file.png"), lanekit::ChannelOrder::Bgr),
        Err(LaneError::Io(_))
    ));
}
