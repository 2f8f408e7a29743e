//! Lane-detection benchmarks: the full per-frame chain of
//! `lanekit::pipeline::LanePipeline::process` and its stages, on the two
//! frame sets of `benches/python/lane_pipeline.py`.
//!
//! - `lane_pipeline_synthetic_f1tenth_640x480_{windows,tracking}`: a frame
//!   rendered by the synthetic camera (1:10 car on a 10 m-radius left
//!   curve), `PipelineConfig::synthetic_f1tenth()` (200x220 bird's-eye);
//!   the tracker is reset every frame (worst case: sliding windows) or left
//!   to track (search around the previous fit);
//! - `lane_pipeline_udacity_1280x720_windows`: the Udacity `test1.jpg`
//!   photo, `PipelineConfig::udacity_advanced()` (640x360 bird's-eye, HLS S
//!   and L), and `..._640x480_windows` the same photo resized to 640x480;
//! - `..._staged`: the same frames through `LanePipeline::process_staged`,
//!   the stage-by-stage reference the fused per-frame path is tested against;
//! - the stages alone on the synthetic frame and the Udacity photo: the
//!   remap gather, channel extraction, Gaussian blur, opening, sliding
//!   windows, and the concentric-arc fit of the frame's line pixels by rows
//!   (`fit_concentric_weighted`, `ArcFitMethod::Rows`) and per point
//!   (`ArcFitMethod::Pointwise`).
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use lanekit::arc::{fit_concentric_weighted, ArcFitMethod, ArcFitOptions};
use lanekit::color::channel_into;
use lanekit::filter::{gaussian_blur_into, open_into, FilterScratch};
use lanekit::pipeline::{LanePipeline, PipelineConfig};
use lanekit::search::{sliding_windows_into, SlidingResult};
use lanekit::synth::{curved_road, RoadStyle, SynthCamera, SynthConfig};
use lanekit::warp::{read_image, resize, GrayImage, RgbImage};
use lanekit::ChannelOrder;

/// The stages of one pipeline on one frame, each timed alone.
fn bench_stages(
    c: &mut Criterion,
    name: &str,
    pipe: &mut LanePipeline,
    frame: &RgbImage,
    speed: f64,
) {
    pipe.reset();
    pipe.process(frame, speed).unwrap();
    let (w, h) = pipe.binary().dimensions();
    let mut birds = RgbImage::new(w, h);
    c.bench_function(&format!("lane_stage_remap_{name}"), |b| {
        b.iter(|| {
            pipe.table()
                .remap_into(black_box(frame), &mut birds)
                .unwrap()
        })
    });
    let th = pipe.config().threshold;
    let order = pipe.config().order;
    let mut plane = GrayImage::new(w, h);
    c.bench_function(&format!("lane_stage_channel_{name}"), |b| {
        b.iter(|| channel_into(black_box(&birds), order, th.channel, &mut plane).unwrap())
    });
    let mut blurred = GrayImage::new(w, h);
    let mut scratch = FilterScratch::new();
    c.bench_function(&format!("lane_stage_blur_{name}"), |b| {
        b.iter(|| {
            gaussian_blur_into(
                black_box(&plane),
                th.blur_ksize,
                th.blur_sigma,
                &mut scratch,
                &mut blurred,
            )
            .unwrap()
        })
    });
    let mut opened = GrayImage::new(w, h);
    let binary = pipe.binary().clone();
    c.bench_function(&format!("lane_stage_open_{name}"), |b| {
        b.iter(|| open_into(black_box(&binary), th.open_ksize, &mut scratch, &mut opened).unwrap())
    });
    let cfg = pipe.config().windows;
    let row_top = pipe.roi_top_row();
    let mut out = SlidingResult::default();
    c.bench_function(&format!("lane_stage_sliding_windows_{name}"), |b| {
        b.iter(|| {
            sliding_windows_into(black_box(&binary), &cfg, row_top, &mut out).unwrap();
            black_box(out.left_pixels.len())
        })
    });
    // The arc fit of this frame's line pixels, weighted by the intensity
    // (as the tracker weights them), row by row and point by point.
    let map = *pipe.metric_map();
    let intensity = pipe.intensity();
    let t = th.threshold;
    let points = |px: &[[u32; 2]]| -> Vec<[f64; 3]> {
        px.iter()
            .map(|p| {
                let i = intensity.get_pixel(p[0], p[1]).0[0];
                [
                    map.row_to_x(f64::from(p[1])),
                    map.col_to_y(f64::from(p[0])),
                    f64::from(i.saturating_sub(t).max(1)),
                ]
            })
            .collect()
    };
    let (lp, rp) = pipe.tracker().line_pixels();
    let (l, r) = (points(lp), points(rp));
    let opts = ArcFitOptions {
        trim_floor: 0.5 * pipe.config().tracker.search_margin_px as f64 * map.dy_per_col.abs(),
        ..ArcFitOptions::default()
    };
    c.bench_function(&format!("lane_stage_arc_fit_rows_{name}"), |b| {
        b.iter(|| {
            black_box(
                fit_concentric_weighted(black_box(&l), &r, f64::NAN, &opts)
                    .unwrap()
                    .width,
            )
        })
    });
    let pointwise = ArcFitOptions {
        method: ArcFitMethod::Pointwise,
        ..opts
    };
    c.bench_function(&format!("lane_stage_arc_fit_pointwise_{name}"), |b| {
        b.iter(|| {
            black_box(
                fit_concentric_weighted(black_box(&l), &r, f64::NAN, &pointwise)
                    .unwrap()
                    .width,
            )
        })
    });
}

fn synthetic_frame() -> RgbImage {
    let style = RoadStyle::f1tenth();
    let road = curved_road(10.0, -2.0, 12.0, &style).unwrap();
    let mut cam = SynthCamera::new(SynthConfig::f1tenth_default(), road.ground().unwrap()).unwrap();
    cam.render([0.0, 0.05, 0.02]).unwrap()
}

fn udacity_photo() -> RgbImage {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/udacity/CarND-Advanced-Lane-Lines/test_images/test1.jpg"
    );
    read_image(path, ChannelOrder::Bgr).unwrap()
}

fn bench_synthetic(c: &mut Criterion) {
    let frame = synthetic_frame();
    let mut pipe = LanePipeline::new(PipelineConfig::synthetic_f1tenth()).unwrap();
    c.bench_function("lane_pipeline_synthetic_f1tenth_640x480_windows", |b| {
        b.iter(|| {
            pipe.reset();
            black_box(pipe.process(black_box(&frame), 1.0).unwrap().lateral_offset)
        })
    });
    c.bench_function("lane_pipeline_synthetic_f1tenth_640x480_staged", |b| {
        b.iter(|| {
            pipe.reset();
            black_box(
                pipe.process_staged(black_box(&frame), 1.0)
                    .unwrap()
                    .lateral_offset,
            )
        })
    });
    pipe.reset();
    pipe.process(&frame, 1.0).unwrap();
    c.bench_function("lane_pipeline_synthetic_f1tenth_640x480_tracking", |b| {
        b.iter(|| black_box(pipe.process(black_box(&frame), 1.0).unwrap().lateral_offset))
    });
    bench_stages(c, "synthetic", &mut pipe, &frame, 1.0);
}

fn bench_udacity(c: &mut Criterion) {
    let photo = udacity_photo();
    let mut pipe = LanePipeline::new(PipelineConfig::udacity_advanced()).unwrap();
    c.bench_function("lane_pipeline_udacity_1280x720_windows", |b| {
        b.iter(|| {
            pipe.reset();
            black_box(
                pipe.process(black_box(&photo), 25.0)
                    .unwrap()
                    .lateral_offset,
            )
        })
    });
    c.bench_function("lane_pipeline_udacity_1280x720_staged", |b| {
        b.iter(|| {
            pipe.reset();
            black_box(
                pipe.process_staged(black_box(&photo), 25.0)
                    .unwrap()
                    .lateral_offset,
            )
        })
    });
    bench_stages(c, "udacity", &mut pipe, &photo, 25.0);
    let frame = resize(&photo, 640, 480).unwrap();
    let mut cfg = PipelineConfig::udacity_advanced();
    cfg.input_width = 640;
    cfg.input_height = 480;
    let mut small = LanePipeline::new(cfg).unwrap();
    c.bench_function("lane_pipeline_udacity_640x480_windows", |b| {
        b.iter(|| {
            small.reset();
            black_box(
                small
                    .process(black_box(&frame), 25.0)
                    .unwrap()
                    .lateral_offset,
            )
        })
    });
}

criterion_group!(benches, bench_synthetic, bench_udacity);
criterion_main!(benches);
