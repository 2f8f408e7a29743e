//! Vehicle model benchmarks: one RK4 step of CommonRoad ST (f1tenth), exact
//! ZOH of the 4-state/2-input lateral-error model, and a hinted Frenet
//! projection. Inputs come from a fixed-seed generator so runs are repeatable.
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Matrix4, SMatrix, SVector, Vector2};
use vehicle_models::discretize::zoh;
use vehicle_models::integrate::rk4_step;
use vehicle_models::models::{LateralErrorModel, SingleTrack};
use vehicle_models::{Model, Path, VehicleParams};

/// SplitMix64: tiny seeded generator (no extra dependency), uniform in [lo, hi).
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }
}

const N_CASES: usize = 64;

fn bench_rk4_st(c: &mut Criterion) {
    let st = SingleTrack::new(VehicleParams::f1tenth());
    let mut rng = Rng(42);
    let cases: Vec<(SVector<f64, 7>, Vector2<f64>)> = (0..N_CASES)
        .map(|_| {
            let x = SVector::<f64, 7>::from_column_slice(&[
                rng.uniform(-5.0, 5.0),
                rng.uniform(-5.0, 5.0),
                rng.uniform(-0.3, 0.3),
                rng.uniform(1.0, 8.0),
                rng.uniform(-3.0, 3.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-0.1, 0.1),
            ]);
            (
                x,
                Vector2::new(rng.uniform(-2.0, 2.0), rng.uniform(-3.0, 3.0)),
            )
        })
        .collect();
    let mut i = 0;
    c.bench_function("rk4_step_single_track_f1tenth", |b| {
        b.iter(|| {
            let (x, u) = &cases[i % N_CASES];
            i += 1;
            black_box(rk4_step(&st, black_box(x), black_box(u), black_box(0.01)))
        })
    });
}

fn bench_zoh_4x2(c: &mut Criterion) {
    let mut rng = Rng(7);
    let systems: Vec<(Matrix4<f64>, SMatrix<f64, 4, 2>)> = (0..N_CASES)
        .map(|_| {
            let v = rng.uniform(2.0, 15.0);
            let m = LateralErrorModel::new(VehicleParams::f1tenth(), v).unwrap();
            m.jacobians(&SVector::zeros(), &SVector::zeros())
        })
        .collect();
    let mut i = 0;
    c.bench_function("zoh_lateral_error_4x4_2in", |b| {
        b.iter(|| {
            let (a, bm) = &systems[i % N_CASES];
            i += 1;
            black_box(zoh::<4, 2, 6>(black_box(a), black_box(bm), black_box(0.02)).unwrap())
        })
    });
}

fn bench_project(c: &mut Criterion) {
    let path = Path::from_fn(
        |t| [30.0 * t.cos(), 12.0 * (2.0 * t).sin()],
        0.0,
        std::f64::consts::TAU,
        400,
        true,
    )
    .unwrap();
    let mut rng = Rng(3);
    let queries: Vec<(f64, f64, f64)> = (0..N_CASES)
        .map(|_| {
            let s = rng.uniform(0.0, path.length());
            let p = path.sample(s);
            let e = rng.uniform(-0.5, 0.5);
            (p.x - e * p.heading.sin(), p.y + e * p.heading.cos(), s)
        })
        .collect();
    let mut i = 0;
    c.bench_function("path_project_hinted", |b| {
        b.iter(|| {
            let (x, y, s) = queries[i % N_CASES];
            i += 1;
            black_box(path.project(x, y, 0.0, Some(s + 0.1)).unwrap())
        })
    });
}

criterion_group!(benches, bench_rk4_st, bench_zoh_4x2, bench_project);
criterion_main!(benches);
