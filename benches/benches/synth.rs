//! Synthetic camera benchmarks: one 640x480 frame per iteration from the
//! precomputed ray-to-ground table (no allocation per frame), for the
//! procedural F1TENTH road (flat and textured asphalt, with sensor noise,
//! with a dashed yellow centre line and a shadow) and for the monosim texture
//! track, each with the default (exact) renderer and the opt-in fast one
//! (`_fast`). The pose moves a little every frame so the work is not constant.
//! Table construction (once per camera) is measured separately.
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use lanekit::synth::{
    curved_road, monosim_texture, Ground, LineStyle, MarkingColor, RoadStyle, Shadow, SynthCamera,
    SynthConfig, MONOSIM_START_POSE,
};

/// Benches the default (exact) renderer as `name` and the opt-in fast one
/// as `name_fast` over the same poses (issue 14: measured, never asserted).
fn frame_bench(c: &mut Criterion, name: &str, cfg: SynthConfig, ground: Ground, pose0: [f64; 3]) {
    let mut cam = SynthCamera::new(cfg, ground).unwrap();
    // The output buffer comes from one render (benches does not depend on `image`).
    let mut out = cam.render(pose0).unwrap();
    for fast in [false, true] {
        let mut k = 0u32;
        let id = if fast {
            format!("{name}_fast")
        } else {
            name.to_string()
        };
        c.bench_function(&id, |b| {
            b.iter(|| {
                k = (k + 1) % 100;
                let d = f64::from(k) * 1e-3;
                let pose = [pose0[0] + d, pose0[1] + 0.3 * d, pose0[2] + 0.1 * d];
                if fast {
                    cam.render_fast_into(black_box(pose), &mut out).unwrap();
                } else {
                    cam.render_into(black_box(pose), &mut out).unwrap();
                }
                black_box(out.as_raw()[0])
            })
        });
    }
}

fn bench_synth(c: &mut Criterion) {
    let flat_style = RoadStyle {
        noise_amplitude: 0,
        ..RoadStyle::f1tenth()
    };
    let flat = curved_road(5.0, -2.0, 20.0, &flat_style)
        .unwrap()
        .ground()
        .unwrap();
    frame_bench(
        c,
        "synth_640x480_f1tenth_flat",
        SynthConfig::f1tenth_default(),
        flat,
        [0.0; 3],
    );

    let textured = curved_road(5.0, -2.0, 20.0, &RoadStyle::f1tenth())
        .unwrap()
        .ground()
        .unwrap();
    frame_bench(
        c,
        "synth_640x480_f1tenth_asphalt_noise",
        SynthConfig::f1tenth_default(),
        textured.clone(),
        [0.0; 3],
    );

    let noisy = SynthConfig {
        sensor_noise_std: 3.0,
        ..SynthConfig::f1tenth_default()
    };
    frame_bench(
        c,
        "synth_640x480_f1tenth_asphalt_sensor_noise",
        noisy,
        textured,
        [0.0; 3],
    );

    let full_style = RoadStyle {
        center: Some(LineStyle::dashed(MarkingColor::Yellow, 0.3, 0.3)),
        ..RoadStyle::f1tenth()
    };
    let mut full = curved_road(5.0, -2.0, 20.0, &full_style)
        .unwrap()
        .ground()
        .unwrap();
    if let Ground::Procedural { shadows, .. } = &mut full {
        shadows.push(Shadow {
            polygon: vec![[0.5, -0.6], [1.5, -0.6], [1.5, 0.2], [0.5, 0.2]],
            factor: 0.5,
        });
    }
    frame_bench(
        c,
        "synth_640x480_f1tenth_dashed_centre_shadow",
        SynthConfig::f1tenth_default(),
        full,
        [0.0; 3],
    );

    let track =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/monosim/track00.png");
    let texture = monosim_texture(track).unwrap();
    frame_bench(
        c,
        "synth_640x480_monosim_texture",
        SynthConfig::monosim(),
        texture,
        MONOSIM_START_POSE,
    );

    let table_ground = curved_road(5.0, -2.0, 20.0, &flat_style)
        .unwrap()
        .ground()
        .unwrap();
    c.bench_function("synth_table_build_640x480", |b| {
        b.iter(|| {
            SynthCamera::new(
                SynthConfig::f1tenth_default(),
                black_box(table_ground.clone()),
            )
            .unwrap()
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench_synth
}
criterion_main!(benches);
