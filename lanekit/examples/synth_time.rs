#![allow(missing_docs, clippy::unwrap_used)]
use lanekit::synth::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(200);
    let mode = args.get(2).cloned().unwrap_or_else(|| "fast".into());
    let noise: u8 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(12);
    let style = RoadStyle {
        noise_amplitude: noise,
        ..RoadStyle::f1tenth()
    };
    let road = curved_road(5.0, -2.0, 20.0, &style).unwrap();
    let mut cfg = SynthConfig::f1tenth_default();
    cfg.sensor_noise_std = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let t = std::time::Instant::now();
    let mut cam = SynthCamera::new(cfg, road.ground().unwrap()).unwrap();
    eprintln!("build {:?}", t.elapsed());
    let mut img = cam.render_fast([0.0; 3]).unwrap();
    let t = std::time::Instant::now();
    for k in 0..n {
        let d = (k % 100) as f64 * 1e-3;
        let pose = [d, 0.3 * d, 0.1 * d];
        if mode == "fast" {
            cam.render_fast_into(pose, &mut img).unwrap();
        } else {
            cam.render_into(pose, &mut img).unwrap();
        }
    }
    eprintln!("{mode}: {:?}/frame wall", t.elapsed() / n as u32);
    let st = lanekit::synth::fast::stats();
    eprintln!(
        "full-path pixels/frame {} taps/frame {} by level {:?}",
        st[0] / (n as u64 + 1),
        st[1] / (n as u64 + 1),
        st[2..]
            .iter()
            .map(|v| v / (n as u64 + 1))
            .collect::<Vec<_>>()
    );
}
