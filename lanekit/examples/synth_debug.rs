#![allow(missing_docs, clippy::unwrap_used)]
use lanekit::camera::Distortion;
use lanekit::synth::*;
use lanekit::ChannelOrder;

fn main() {
    let mut cfg = SynthConfig::f1tenth_default();
    cfg.order = ChannelOrder::Rgb;
    if std::env::args().nth(1).as_deref() == Some("dist") {
        cfg.camera.distortion = Distortion {
            k1: -0.25,
            k2: 0.06,
            p1: 0.001,
            p2: -0.0005,
            k3: 0.0,
        };
    }
    let style = RoadStyle {
        lane_width: 0.8,
        asphalt_gray: 40,
        noise_amplitude: 0,
        ..RoadStyle::f1tenth()
    };
    let road = straight_road(-1.0, 40.0, &style).unwrap();
    let mut cam = SynthCamera::new(cfg.clone(), road.ground().unwrap()).unwrap();
    println!("texel {:?}", cam.raster_texel());
    let t = std::time::Instant::now();
    let mut f = cam.render_fast([0.0; 3]).unwrap();
    println!("fast first {:?}", t.elapsed());
    let t = std::time::Instant::now();
    for k in 0..50 {
        cam.render_fast_into([k as f64 * 0.01, 0.0, 0.0], &mut f)
            .unwrap();
    }
    println!("fast {:?}/frame", t.elapsed() / 50);
    let f = cam.render_fast([0.0; 3]).unwrap();
    let t = std::time::Instant::now();
    let r = cam.render_reference([0.0; 3]).unwrap();
    println!("ref {:?}", t.elapsed());
    for v in [110u32, 120, 130, 140, 155, 180, 230, 300, 455] {
        // line at +0.4: find blob around max in left half
        let row = |img: &image::RgbImage| -> Vec<f64> {
            (0..640)
                .map(|u| (img.get_pixel(u, v)[0] as f64 - 40.0) / 195.0)
                .collect()
        };
        let (rf, rr) = (row(&f), row(&r));
        let umax = (0..320).max_by(|&a, &b| rr[a].total_cmp(&rr[b])).unwrap();
        let lo = umax.saturating_sub(30);
        let hi = (umax + 30).min(639);
        let stats = |x: &[f64]| {
            let s: f64 = x[lo..=hi].iter().sum();
            let m: f64 = (lo..=hi).map(|u| u as f64 * x[u]).sum::<f64>() / s;
            (s, m)
        };
        let (sf, mf) = stats(&rf);
        let (sr, mr) = stats(&rr);
        let maxdiff = (lo..=hi).map(|u| (rf[u] - rr[u]).abs()).fold(0.0, f64::max);
        println!("row {v}: ref sum {sr:.3} centroid {mr:.3} | fast sum {sf:.3} centroid {mf:.3} | dc {:.3} maxdiff {maxdiff:.3}", mf - mr);
    }
    let diff: Vec<i32> = f
        .as_raw()
        .iter()
        .zip(r.as_raw())
        .map(|(a, b)| *a as i32 - *b as i32)
        .collect();
    let mad = diff.iter().map(|d| d.abs() as f64).sum::<f64>() / diff.len() as f64;
    let big = diff.iter().filter(|d| d.abs() > 20).count();
    println!("mean abs diff {mad:.3}, >20: {big}");
    f.save("/tmp/fast.png").unwrap();
    r.save("/tmp/ref.png").unwrap();
}
