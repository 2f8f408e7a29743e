//! Lane-detection benchmarks: the full per-frame chain of
//! `lanekit::pipeline::LanePipeline::process` (one remap gather to the
//! bird's-eye image, channel + blur + threshold + opening, border-run
//! suppression, window search or search-around, fits, tracking) on 640x480
//! frames, plus the search stage alone.
//!
//! - `lane_pipeline_synthetic_f1tenth_640x480`: a frame rendered by the
//!   synthetic camera (1:10 car on a 10 m-radius left curve),
//!   `PipelineConfig::synthetic_f1tenth()` (200x180 bird's-eye); the tracker
//!   is reset every frame (worst case: sliding windows) and, separately, left
//!   to track (search around the previous fit);
//! - `lane_pipeline_udacity_640x480`: the Udacity `test1.jpg` photo resized
//!   to 640x480, `PipelineConfig::udacity_advanced()` with the input size set
//!   to 640x480 (resized to 640x360, 640x360 bird's-eye).
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use lanekit::pipeline::{LanePipeline, PipelineConfig};
use lanekit::search::{sliding_windows_into, SlidingResult};
use lanekit::synth::{curved_road, RoadStyle, SynthCamera, SynthConfig};
use lanekit::warp::{read_image, resize};
use lanekit::ChannelOrder;

fn bench_synthetic(c: &mut Criterion) {
    let style = RoadStyle::f1tenth();
    let road = curved_road(10.0, -2.0, 12.0, &style).unwrap();
    let mut cam = SynthCamera::new(SynthConfig::f1tenth_default(), road.ground().unwrap()).unwrap();
    let frame = cam.render([0.0, 0.05, 0.02]).unwrap();
    let mut pipe = LanePipeline::new(PipelineConfig::synthetic_f1tenth()).unwrap();
    c.bench_function("lane_pipeline_synthetic_f1tenth_640x480_windows", |b| {
        b.iter(|| {
            pipe.reset();
            black_box(pipe.process(black_box(&frame), 1.0).unwrap().lateral_offset)
        })
    });
    pipe.reset();
    pipe.process(&frame, 1.0).unwrap();
    c.bench_function("lane_pipeline_synthetic_f1tenth_640x480_tracking", |b| {
        b.iter(|| black_box(pipe.process(black_box(&frame), 1.0).unwrap().lateral_offset))
    });
    let binary = pipe.binary().clone();
    let cfg = pipe.config().windows;
    let mut out = SlidingResult::default();
    c.bench_function("lane_sliding_windows_200x180", |b| {
        b.iter(|| {
            sliding_windows_into(black_box(&binary), &cfg, 0, &mut out).unwrap();
            black_box(out.left_pixels.len())
        })
    });
}

fn bench_udacity(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/udacity/CarND-Advanced-Lane-Lines/test_images/test1.jpg"
    );
    let photo = read_image(path, ChannelOrder::Bgr).unwrap();
    let frame = resize(&photo, 640, 480).unwrap();
    let mut cfg = PipelineConfig::udacity_advanced();
    cfg.input_width = 640;
    cfg.input_height = 480;
    let mut pipe = LanePipeline::new(cfg).unwrap();
    c.bench_function("lane_pipeline_udacity_640x480_windows", |b| {
        b.iter(|| {
            pipe.reset();
            black_box(pipe.process(black_box(&frame), 0.0).unwrap().lateral_offset)
        })
    });
}

criterion_group!(benches, bench_synthetic, bench_udacity);
criterion_main!(benches);
