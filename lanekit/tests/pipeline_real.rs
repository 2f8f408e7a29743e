//! The pipeline on the real Udacity dashcam photos with the per-dataset
//! presets: both lines found on every image, a plausible lane width, the
//! centre line between the two lines, and golden bird's-eye overlays.
//!
//! Golden images live in `tests/golden/` (downscaled to half size). Set
//! `LANEKIT_REGENERATE_GOLDEN=1` to rewrite them after an intended change;
//! otherwise each overlay must match its golden image within ±1 grey level,
//! with at most 0.5 % of the pixels differing by more.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use image::RgbImage;
use lanekit::pipeline::{draw_overlay, LanePipeline, PipelineConfig};
use lanekit::search::LaneStatus;
use lanekit::warp::read_image;

fn data_dir(set: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../data/udacity")
        .join(set)
        .join("test_images")
}

fn images(set: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(data_dir(set))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    v.sort();
    v
}

fn half(img: &RgbImage) -> RgbImage {
    let (w, h) = (img.width() / 2, img.height() / 2);
    RgbImage::from_fn(w, h, |u, v| {
        let mut acc = [0u32; 3];
        for (du, dv) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let p = img.get_pixel(2 * u + du, 2 * v + dv).0;
            for c in 0..3 {
                acc[c] += u32::from(p[c]);
            }
        }
        image::Rgb(acc.map(|a| ((a + 2) / 4) as u8))
    })
}

fn check_golden(name: &str, overlay: &RgbImage) {
    let small = half(overlay);
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(format!("{name}.png"));
    if std::env::var("LANEKIT_REGENERATE_GOLDEN").is_ok_and(|v| v == "1") {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        small.save(&path).unwrap();
        return;
    }
    let golden = image::open(&path)
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e} (run with LANEKIT_REGENERATE_GOLDEN=1)",
                path.display()
            )
        })
        .to_rgb8();
    assert_eq!(golden.dimensions(), small.dimensions(), "{name}");
    let bad = golden
        .as_raw()
        .iter()
        .zip(small.as_raw())
        .filter(|(a, b)| a.abs_diff(**b) > 1)
        .count();
    let frac = bad as f64 / golden.as_raw().len() as f64;
    assert!(
        frac <= 0.005,
        "{name}: {:.3} % of the overlay differs from the golden image",
        100.0 * frac
    );
}

fn run_set(set: &str, cfg: PipelineConfig, expect: usize) {
    let files = images(set);
    assert_eq!(files.len(), expect, "{set}: test images");
    let mut pipe = LanePipeline::new(cfg).unwrap();
    for f in &files {
        let name = f.file_stem().unwrap().to_string_lossy().to_string();
        let img = read_image(f, pipe.config().order).unwrap();
        pipe.reset();
        // Highway photos: 25 m/s, so the region of interest spans the whole
        // bird's-eye image (far edge clamp(25 + 25 * 1, 20, 35) = 35 m).
        let est = pipe.process(&img, 25.0).unwrap().clone();
        println!(
            "{set}/{name}: {:?} conf {:.2} width {:.2} m offset {:+.3} m heading {:+.2} deg curvature {:+.5} 1/m px {}/{}",
            est.status,
            est.confidence,
            est.lane_width,
            est.lateral_offset,
            est.heading_error.to_degrees(),
            est.curvature,
            est.left_pixels,
            est.right_pixels
        );
        if let Ok(dir) = std::env::var("LANEKIT_DEBUG_DIR") {
            draw_overlay(&pipe)
                .save(Path::new(&dir).join(format!("{name}_overlay.png")))
                .unwrap();
        }
        assert_eq!(
            est.status,
            LaneStatus::Ok,
            "{set}/{name}: both lines must be found: {est:?}"
        );
        assert!(
            (3.0..=4.5).contains(&est.lane_width),
            "{set}/{name}: lane width {}",
            est.lane_width
        );
        let (l, r, c) = (est.left.unwrap(), est.right.unwrap(), est.center.unwrap());
        let map = pipe.metric_map();
        let h = pipe.binary().height() as f64;
        for v in [
            h - 1.0,
            0.5 * (h + pipe.roi_top_row() as f64),
            pipe.roi_top_row() as f64,
        ] {
            let x = map.row_to_x(v);
            assert!(
                r.eval(x) < c.eval(x) && c.eval(x) < l.eval(x),
                "{set}/{name}: centre not between the lines at x = {x}"
            );
        }
        check_golden(
            &format!("{}_{name}", set.replace("CarND-", "").to_lowercase()),
            &draw_overlay(&pipe),
        );
    }
}

#[test]
fn udacity_advanced_all_eight_photos() {
    run_set(
        "CarND-Advanced-Lane-Lines",
        PipelineConfig::udacity_advanced(),
        8,
    );
}

#[test]
fn udacity_p1_all_six_photos() {
    run_set("CarND-LaneLines-P1", PipelineConfig::udacity_p1(), 6);
}
