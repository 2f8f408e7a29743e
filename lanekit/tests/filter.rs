//! Gaussian blur, threshold and morphology against OpenCV 5.1 (fixtures
//! written by `scripts/fixtures/opencv_color_filter.py`: small random images
//! with odd sizes and images smaller than the kernel, and crops of real
//! photos), plus properties that need no peer library.
#![allow(clippy::unwrap_used)]

use image::GrayImage;
use lanekit::color::{channel, ColorChannel};
use lanekit::filter::{
    close, close_into, dilate, dilate_into, erode, erode_into, gaussian_blur, gaussian_blur_into,
    gaussian_kernel, gaussian_kernel_fixed, open, open_into, threshold_binary,
    threshold_binary_into, threshold_binary_mut, FilterScratch, ThresholdConfig,
};
use lanekit::{ChannelOrder, LaneError};
use serde_json::Value;

fn data(name: &str) -> String {
    format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn meta() -> Value {
    let text = std::fs::read_to_string(data("opencv_color_filter.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn gray_png(name: &str) -> GrayImage {
    image::open(data(name)).unwrap().to_luma8()
}

fn from_rows(v: &Value) -> GrayImage {
    let rows = v.as_array().unwrap();
    let h = rows.len() as u32;
    let w = rows[0].as_array().unwrap().len() as u32;
    let mut img = GrayImage::new(w, h);
    for (y, row) in rows.iter().enumerate() {
        for (x, p) in row.as_array().unwrap().iter().enumerate() {
            img.put_pixel(x as u32, y as u32, image::Luma([p.as_u64().unwrap() as u8]));
        }
    }
    img
}

fn max_diff(a: &GrayImage, b: &GrayImage) -> i32 {
    assert_eq!(a.dimensions(), b.dimensions());
    a.as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(&x, &y)| (x as i32 - y as i32).abs())
        .max()
        .unwrap_or(0)
}

/// Deterministic pseudo-random grey image (xorshift), with some flat runs.
fn random_image(w: u32, h: u32, seed: u64) -> GrayImage {
    let mut s = seed | 1;
    let mut img = GrayImage::new(w, h);
    for p in img.iter_mut() {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        *p = match s % 5 {
            0 => 0,
            1 => 255,
            _ => (s >> 24) as u8,
        };
    }
    img
}

/// Naive 2-D `k x k` min / max with pixels outside ignored (independent of the
/// separable implementation).
fn naive_minmax(img: &GrayImage, k: usize, is_min: bool) -> GrayImage {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let a = (k / 2) as i64;
    GrayImage::from_fn(img.width(), img.height(), |x, y| {
        let mut v = if is_min { 255u8 } else { 0u8 };
        for dy in 0..k as i64 {
            for dx in 0..k as i64 {
                let (sx, sy) = (x as i64 + dx - a, y as i64 + dy - a);
                if sx >= 0 && sy >= 0 && sx < w && sy < h {
                    let p = img.get_pixel(sx as u32, sy as u32).0[0];
                    v = if is_min { v.min(p) } else { v.max(p) };
                }
            }
        }
        image::Luma([v])
    })
}

#[test]
fn kernels_match_get_gaussian_kernel() {
    for case in meta()["gaussian_kernels"].as_array().unwrap() {
        let k = case["ksize"].as_u64().unwrap() as usize;
        let s = case["sigma"].as_f64().unwrap();
        let want: Vec<f64> = case["kernel"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let got = gaussian_kernel(k, s).unwrap();
        assert_eq!(got.len(), k);
        for (g, w) in got.iter().zip(&want) {
            assert!(
                (g - w).abs() <= 1e-15,
                "ksize {k} sigma {s}: {got:?} vs {want:?}"
            );
        }
        let sum: f64 = got.iter().sum();
        assert!((sum - 1.0).abs() < 1e-12, "ksize {k} sigma {s}: sum {sum}");
        // Symmetric.
        for i in 0..k {
            assert_eq!(got[i], got[k - 1 - i]);
        }
        let fixed = gaussian_kernel_fixed(k, s).unwrap();
        assert_eq!(fixed.iter().sum::<u32>(), 256, "fixed ksize {k} sigma {s}");
    }
}

#[test]
fn ksize5_default_is_binomial() {
    let k = gaussian_kernel(5, 0.0).unwrap();
    assert_eq!(
        k,
        vec![1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0]
    );
    assert_eq!(
        gaussian_kernel_fixed(5, 0.0).unwrap(),
        vec![16, 64, 96, 64, 16]
    );
    assert_eq!(gaussian_kernel(1, 0.0).unwrap(), vec![1.0]);
}

#[test]
fn small_images_match_opencv() {
    let mut worst_blur = 0;
    for case in meta()["small"].as_array().unwrap() {
        let img = from_rows(&case["input"]);
        let ops = case["ops"].as_object().unwrap();
        let mut scratch = FilterScratch::new();
        for (name, want) in ops {
            let want = from_rows(want);
            let parts: Vec<&str> = name.split('_').collect();
            let got = match parts[0] {
                "blur" => {
                    let k: usize = parts[1].parse().unwrap();
                    let s: f64 = parts[2].parse().unwrap();
                    let mut out = GrayImage::new(img.width(), img.height());
                    gaussian_blur_into(&img, k, s, &mut scratch, &mut out).unwrap();
                    assert_eq!(out, gaussian_blur(&img, k, s).unwrap());
                    worst_blur = worst_blur.max(max_diff(&out, &want));
                    continue;
                }
                "erode" => erode(&img, parts[1].parse().unwrap()).unwrap(),
                "dilate" => dilate(&img, parts[1].parse().unwrap()).unwrap(),
                "open" => open(&img, parts[1].parse().unwrap()).unwrap(),
                "close" => close(&img, parts[1].parse().unwrap()).unwrap(),
                "thresh" => threshold_binary(&img, parts[1].parse().unwrap()),
                other => panic!("unknown op {other}"),
            };
            assert_eq!(got, want, "{name} on {:?}", img.dimensions());
        }
    }
    assert_eq!(worst_blur, 0, "Gaussian blur max |diff| vs cv2");
}

#[test]
fn photos_match_opencv() {
    for p in meta()["photos"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap();
        let f = |op: &str| gray_png(&format!("opencv_color_filter_{name}_{op}.png"));
        let rgb = image::open(data(&format!("opencv_color_filter_{name}_input.png")))
            .unwrap()
            .to_rgb8();
        let o = ChannelOrder::Rgb;
        let gray = channel(&rgb, o, ColorChannel::Gray);
        let s = channel(&rgb, o, ColorChannel::HsvS);
        let v = channel(&rgb, o, ColorChannel::HsvV);
        let l = channel(&rgb, o, ColorChannel::HlsL);
        let mut sc = FilterScratch::new();
        let mut out = GrayImage::new(rgb.width(), rgb.height());
        for (src, k, sigma, op) in [
            (&s, 5, 0.0, "blur_s_5_0"),
            (&gray, 9, 2.0, "blur_gray_9_2"),
            (&v, 15, 0.0, "blur_v_15_0"),
            (&gray, 7, 0.0, "blur_gray_7_0"),
        ] {
            gaussian_blur_into(src, k, sigma, &mut sc, &mut out).unwrap();
            assert_eq!(max_diff(&out, &f(op)), 0, "{name} {op}");
        }
        let blur_s = gaussian_blur(&s, 5, 0.0).unwrap();
        let mask = threshold_binary(&blur_s, 30);
        assert_eq!(mask, f("thresh_s_30"), "{name}");
        let lmask = threshold_binary(&l, 180);
        assert_eq!(lmask, f("thresh_l_180"), "{name}");
        for k in [3, 5, 15] {
            open_into(&mask, k, &mut sc, &mut out).unwrap();
            assert_eq!(out, f(&format!("open_s_{k}")), "{name} open_s_{k}");
            open_into(&lmask, k, &mut sc, &mut out).unwrap();
            assert_eq!(out, f(&format!("open_l_{k}")), "{name} open_l_{k}");
        }
        erode_into(&gray, 5, &mut sc, &mut out).unwrap();
        assert_eq!(out, f("erode_gray_5"), "{name}");
        dilate_into(&gray, 5, &mut sc, &mut out).unwrap();
        assert_eq!(out, f("dilate_gray_5"), "{name}");
        close_into(&lmask, 5, &mut sc, &mut out).unwrap();
        assert_eq!(out, f("close_l_5"), "{name}");
        assert_eq!(open(&gray, 11).unwrap(), f("open_gray_11"), "{name}");
    }
}

#[test]
fn blur_of_constant_is_constant() {
    for (w, h) in [(1, 1), (2, 3), (17, 5), (40, 31)] {
        for c in [0u8, 1, 77, 254, 255] {
            let img = GrayImage::from_pixel(w, h, image::Luma([c]));
            for (k, s) in [
                (1, 0.0),
                (3, 0.0),
                (5, 0.0),
                (7, 0.0),
                (9, 0.0),
                (15, 3.0),
                (31, 0.0),
            ] {
                let out = gaussian_blur(&img, k, s).unwrap();
                assert!(out.iter().all(|&p| p == c), "{w}x{h} c {c} k {k}");
            }
        }
    }
}

#[test]
fn morphology_matches_naive_and_properties_hold() {
    for (w, h, seed) in [(31, 17, 1), (5, 40, 2), (64, 48, 3), (1, 12, 4)] {
        let img = random_image(w, h, seed);
        for k in [1, 3, 5, 9, 11, 21] {
            let e = erode(&img, k).unwrap();
            let d = dilate(&img, k).unwrap();
            assert_eq!(e, naive_minmax(&img, k, true), "erode {w}x{h} k {k}");
            assert_eq!(d, naive_minmax(&img, k, false), "dilate {w}x{h} k {k}");
            let o = open(&img, k).unwrap();
            let c = close(&img, k).unwrap();
            // Anti-extensive / extensive.
            assert!(o.iter().zip(img.iter()).all(|(a, b)| a <= b), "open k {k}");
            assert!(c.iter().zip(img.iter()).all(|(a, b)| a >= b), "close k {k}");
            // Idempotent.
            assert_eq!(open(&o, k).unwrap(), o, "open twice k {k}");
            assert_eq!(close(&c, k).unwrap(), c, "close twice k {k}");
        }
    }
}

#[test]
fn opening_removes_small_blobs_keeps_big() {
    let mut img = GrayImage::new(40, 30);
    for y in 5..15 {
        for x in 5..15 {
            img.put_pixel(x, y, image::Luma([255]));
        }
    }
    img.put_pixel(30, 20, image::Luma([255])); // isolated speck
    for y in 20..24 {
        img.put_pixel(25, y, image::Luma([255])); // 1-px-wide line
    }
    let o = open(&img, 5).unwrap();
    let mut want = GrayImage::new(40, 30);
    for y in 5..15 {
        for x in 5..15 {
            want.put_pixel(x, y, image::Luma([255]));
        }
    }
    assert_eq!(o, want);
}

#[test]
fn threshold_boundary_and_variants() {
    let img = GrayImage::from_fn(256, 1, |x, _| image::Luma([x as u8]));
    for t in [0u8, 29, 30, 31, 254, 255] {
        let m = threshold_binary(&img, t);
        for (x, &p) in m.iter().enumerate() {
            assert_eq!(p, if x as u32 > t as u32 { 255 } else { 0 }, "t {t} p {x}");
        }
        assert_eq!(m.get_pixel(t as u32, 0).0[0], 0, "p == t -> 0");
        let mut m2 = img.clone();
        threshold_binary_mut(&mut m2, t);
        assert_eq!(m2, m);
        let mut m3 = GrayImage::new(256, 1);
        threshold_binary_into(&img, t, &mut m3).unwrap();
        assert_eq!(m3, m);
    }
}

#[test]
fn bad_inputs_are_errors() {
    let img = random_image(10, 8, 9);
    for k in [0usize, 2, 4, 10] {
        assert!(matches!(
            gaussian_kernel(k, 0.0),
            Err(LaneError::InvalidConfig(_))
        ));
        assert!(matches!(
            gaussian_blur(&img, k, 0.0),
            Err(LaneError::InvalidConfig(_))
        ));
        assert!(matches!(erode(&img, k), Err(LaneError::InvalidConfig(_))));
        assert!(matches!(dilate(&img, k), Err(LaneError::InvalidConfig(_))));
        assert!(matches!(open(&img, k), Err(LaneError::InvalidConfig(_))));
        assert!(matches!(close(&img, k), Err(LaneError::InvalidConfig(_))));
    }
    let huge = lanekit::filter::MAX_KSIZE + 2;
    assert!(matches!(
        gaussian_kernel(huge, 0.0),
        Err(LaneError::InvalidConfig(_))
    ));
    assert!(matches!(open(&img, huge), Err(LaneError::InvalidConfig(_))));
    // The largest accepted size works (kernel much larger than the image).
    let big = lanekit::filter::MAX_KSIZE;
    let k = gaussian_kernel(big, 0.0).unwrap();
    assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    assert_eq!(
        gaussian_kernel_fixed(big, 0.0).unwrap().iter().sum::<u32>(),
        256
    );
    let flat = GrayImage::from_pixel(10, 8, image::Luma([200]));
    assert_eq!(gaussian_blur(&flat, big, 0.0).unwrap(), flat);
    assert_eq!(open(&img, big).unwrap().dimensions(), (10, 8));
    for s in [f64::NAN, f64::INFINITY] {
        assert!(matches!(
            gaussian_kernel(5, s),
            Err(LaneError::InvalidConfig(_))
        ));
        assert!(matches!(
            gaussian_blur(&img, 5, s),
            Err(LaneError::InvalidConfig(_))
        ));
    }
    let mut sc = FilterScratch::new();
    let mut wrong = GrayImage::new(8, 10);
    let bad = |r: Result<(), LaneError>| matches!(r, Err(LaneError::BadImage(_)));
    assert!(bad(gaussian_blur_into(&img, 5, 0.0, &mut sc, &mut wrong)));
    assert!(bad(open_into(&img, 5, &mut sc, &mut wrong)));
    assert!(bad(close_into(&img, 5, &mut sc, &mut wrong)));
    assert!(bad(erode_into(&img, 5, &mut sc, &mut wrong)));
    assert!(bad(dilate_into(&img, 5, &mut sc, &mut wrong)));
    assert!(bad(threshold_binary_into(&img, 5, &mut wrong)));
    // 0x0 images: documented empty result.
    let empty = GrayImage::new(0, 0);
    assert_eq!(gaussian_blur(&empty, 5, 0.0).unwrap().dimensions(), (0, 0));
    assert_eq!(open(&empty, 5).unwrap().dimensions(), (0, 0));
    assert_eq!(threshold_binary(&empty, 3).dimensions(), (0, 0));
    let mut cfg = ThresholdConfig::seed();
    cfg.open_ksize = 4;
    assert!(matches!(cfg.validate(), Err(LaneError::InvalidConfig(_))));
    cfg = ThresholdConfig::seed();
    cfg.blur_sigma = f64::NAN;
    assert!(matches!(cfg.validate(), Err(LaneError::InvalidConfig(_))));
}

#[test]
fn threshold_config_is_the_composition() {
    let rgb = image::open(data("opencv_color_filter_adv_test5_input.png"))
        .unwrap()
        .to_rgb8();
    let o = ChannelOrder::Rgb;
    for cfg in [
        ThresholdConfig::seed(),
        ThresholdConfig::monosim(),
        ThresholdConfig::udacity_daylight(),
    ] {
        cfg.validate().unwrap();
        let mut sc = FilterScratch::new();
        let mut out = GrayImage::new(rgb.width(), rgb.height());
        cfg.apply_into(&rgb, o, &mut sc, &mut out).unwrap();
        let a = threshold_binary(
            &gaussian_blur(
                &channel(&rgb, o, cfg.channel),
                cfg.blur_ksize,
                cfg.blur_sigma,
            )
            .unwrap(),
            cfg.threshold,
        );
        let mut m = a.clone();
        if let Some(sec) = cfg.second {
            let b = threshold_binary(
                &gaussian_blur(
                    &channel(&rgb, o, sec.channel),
                    cfg.blur_ksize,
                    cfg.blur_sigma,
                )
                .unwrap(),
                sec.threshold,
            );
            for (p, q) in m.iter_mut().zip(b.iter()) {
                let on = match sec.combine {
                    lanekit::filter::Combine::Or => *p != 0 || *q != 0,
                    lanekit::filter::Combine::And => *p != 0 && *q != 0,
                };
                *p = if on { 255 } else { 0 };
            }
        }
        assert_eq!(out, open(&m, cfg.open_ksize).unwrap(), "{cfg:?}");
        // Second call with the grown scratch gives the same mask.
        let mut out2 = GrayImage::new(rgb.width(), rgb.height());
        cfg.apply_into(&rgb, o, &mut sc, &mut out2).unwrap();
        assert_eq!(out2, out);
    }
}

/// Why the presets differ: on real daylight highway photos the seed's
/// `HSV S > 30` marks a large part of the asphalt, while
/// `udacity_daylight` (HLS `S > 120` or `L > 200`) keeps a few percent (the
/// markings and some bright clutter).
#[test]
fn udacity_daylight_preset_is_selective_on_real_photos() {
    for p in meta()["photos"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap();
        let rgb = image::open(data(&format!("opencv_color_filter_{name}_input.png")))
            .unwrap()
            .to_rgb8();
        let frac = |cfg: ThresholdConfig| {
            let mut out = GrayImage::new(rgb.width(), rgb.height());
            cfg.apply_into(&rgb, ChannelOrder::Rgb, &mut FilterScratch::new(), &mut out)
                .unwrap();
            out.iter().filter(|&&v| v == 255).count() as f64 / out.len() as f64
        };
        let seed = frac(ThresholdConfig::seed());
        let day = frac(ThresholdConfig::udacity_daylight());
        println!("{name}: seed {seed:.3}, udacity_daylight {day:.3}");
        assert!(seed > 0.2, "{name}: seed marks {seed}");
        // The fixtures are 1/3-1/4 scale crops, where the 3x3 opening (meant
        // for full-resolution frames) already thins the markings: only a
        // loose lower bound that rules out an empty mask.
        assert!(
            day < 0.1 && day > 0.001,
            "{name}: udacity_daylight marks {day}"
        );
    }
}
