//! Colour conversions against OpenCV 5.1 (fixtures written by
//! `scripts/fixtures/opencv_color_filter.py`): checksums of `cv2.cvtColor`
//! over all 2^24 colours, a per-colour HLS sample, and crops of real photos
//! (pixels decoded by cv2 and stored losslessly, so both sides see the same
//! input).
#![allow(clippy::unwrap_used)]

use image::{GrayImage, RgbImage};
use lanekit::color::{
    channel, channel_into, channel_pixel, split, to_gray, to_hls, to_hls_into, to_hsv, to_hsv_into,
    ColorChannel,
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

fn rgb_png(name: &str) -> RgbImage {
    image::open(data(name)).unwrap().to_rgb8()
}

fn gray_png(name: &str) -> GrayImage {
    image::open(data(name)).unwrap().to_luma8()
}

fn photos() -> Vec<String> {
    meta()["photos"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap().to_string())
        .collect()
}

/// Swaps channels 0 and 2 (RGB <-> BGR storage).
fn swap_rb(img: &RgbImage) -> RgbImage {
    let mut out = img.clone();
    for p in out.pixels_mut() {
        p.0.swap(0, 2);
    }
    out
}

/// Same checksum as the fixture script, accumulated pixel by pixel.
struct Checksum {
    s1: u64,
    s2: u64,
}

impl Checksum {
    fn new() -> Self {
        Self { s1: 0, s2: 0 }
    }
    fn add(&mut self, i: u64, c: u64, v: u8) {
        let v = v as u64;
        let w1 = (3u64.wrapping_mul(i).wrapping_add(c + 1)).wrapping_mul(2 * c + 1);
        self.s1 = self.s1.wrapping_add(w1.wrapping_mul(v));
        self.s2 = self.s2.wrapping_add((v * v).wrapping_mul(i + 1));
    }
    fn get(&self) -> [u64; 2] {
        [self.s1, self.s2]
    }
}

fn expected_checksum(key: &str) -> [u64; 2] {
    let m = meta();
    let a = m["cube"][key].as_array().unwrap();
    [a[0].as_u64().unwrap(), a[1].as_u64().unwrap()]
}

/// Checksum of channel list `chs` over the whole colour cube, input stored in `order`.
fn cube_checksum(order: ChannelOrder, chs: &[ColorChannel]) -> [u64; 2] {
    let mut ck = Checksum::new();
    for i in 0u32..(1 << 24) {
        let (r, g, b) = ((i >> 16) as u8, (i >> 8) as u8, i as u8);
        let p = match order {
            ChannelOrder::Rgb => [r, g, b],
            ChannelOrder::Bgr => [b, g, r],
        };
        for (c, &ch) in chs.iter().enumerate() {
            ck.add(i as u64, c as u64, channel_pixel(p, order, ch));
        }
    }
    ck.get()
}

#[test]
fn hsv_bit_exact_on_all_colours() {
    let chs = [ColorChannel::HsvH, ColorChannel::HsvS, ColorChannel::HsvV];
    let expected = expected_checksum("hsv_checksum");
    assert_eq!(cube_checksum(ChannelOrder::Rgb, &chs), expected);
    assert_eq!(cube_checksum(ChannelOrder::Bgr, &chs), expected);
}

#[test]
fn gray_bit_exact_on_all_colours() {
    let expected = expected_checksum("gray_checksum");
    assert_eq!(
        cube_checksum(ChannelOrder::Rgb, &[ColorChannel::Gray]),
        expected
    );
    assert_eq!(
        cube_checksum(ChannelOrder::Bgr, &[ColorChannel::Gray]),
        expected
    );
}

#[test]
fn hls_bit_exact_on_all_colours() {
    let chs = [ColorChannel::HlsH, ColorChannel::HlsL, ColorChannel::HlsS];
    assert_eq!(
        cube_checksum(ChannelOrder::Rgb, &chs),
        expected_checksum("hls_checksum")
    );
}

/// Hue difference on a circle of `period` levels.
fn hue_diff(a: u8, b: u8, period: i32) -> i32 {
    let d = (a as i32 - b as i32).rem_euclid(period);
    d.min(period - d)
}

#[test]
fn hls_sample_cube_within_one_level() {
    let want = rgb_png("opencv_color_filter_cube_hls.png");
    assert_eq!(want.dimensions(), (52 * 52, 52));
    let mut max = [0i32; 3];
    for (x, y, p) in want.enumerate_pixels() {
        // PNG R, G, B = cv2's channels 2, 1, 0 (imwrite of a BGR array): S, L, H.
        let (h, l, s) = (p.0[2], p.0[1], p.0[0]);
        let (r, g, b) = ((y * 5) as u8, ((x / 52) * 5) as u8, ((x % 52) * 5) as u8);
        let q = [r, g, b];
        let o = ChannelOrder::Rgb;
        max[0] = max[0].max(hue_diff(channel_pixel(q, o, ColorChannel::HlsH), h, 180));
        max[1] = max[1].max((channel_pixel(q, o, ColorChannel::HlsL) as i32 - l as i32).abs());
        max[2] = max[2].max((channel_pixel(q, o, ColorChannel::HlsS) as i32 - s as i32).abs());
    }
    assert!(max.iter().all(|&m| m <= 1), "max |diff| H, L, S = {max:?}");
}

/// Max per-channel |diff| between packed images; channel 0 is a hue with `period`.
fn max_diff3(a: &RgbImage, b: &RgbImage, period: i32) -> [i32; 3] {
    assert_eq!(a.dimensions(), b.dimensions());
    let mut m = [0i32; 3];
    for (p, q) in a.pixels().zip(b.pixels()) {
        m[0] = m[0].max(hue_diff(p.0[0], q.0[0], period));
        m[1] = m[1].max((p.0[1] as i32 - q.0[1] as i32).abs());
        m[2] = m[2].max((p.0[2] as i32 - q.0[2] as i32).abs());
    }
    m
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

#[test]
fn photos_match_opencv() {
    for name in photos() {
        let rgb = rgb_png(&format!("opencv_color_filter_{name}_input.png"));
        let bgr = swap_rb(&rgb);
        let hsv = rgb_png(&format!("opencv_color_filter_{name}_hsv.png"));
        let hls = rgb_png(&format!("opencv_color_filter_{name}_hls.png"));
        let gray = gray_png(&format!("opencv_color_filter_{name}_gray.png"));
        for (img, order) in [(&rgb, ChannelOrder::Rgb), (&bgr, ChannelOrder::Bgr)] {
            let d = max_diff3(&to_hsv(img, order), &hsv, 180);
            assert_eq!(d, [0, 0, 0], "{name} {order:?} HSV max diff {d:?}");
            let d = max_diff3(&to_hls(img, order), &hls, 180);
            assert_eq!(d, [0, 0, 0], "{name} {order:?} HLS max diff {d:?}");
            assert_eq!(
                max_diff(&to_gray(img, order), &gray),
                0,
                "{name} {order:?} grey"
            );
        }
    }
}

#[test]
fn channels_agree_with_packed_conversions() {
    let name = &photos()[0];
    let img = rgb_png(&format!("opencv_color_filter_{name}_input.png"));
    for order in [ChannelOrder::Rgb, ChannelOrder::Bgr] {
        let mut packed = RgbImage::new(img.width(), img.height());
        to_hsv_into(&img, order, &mut packed).unwrap();
        assert_eq!(packed, to_hsv(&img, order));
        to_hls_into(&img, order, &mut packed).unwrap();
        assert_eq!(packed, to_hls(&img, order));
        let [h, s, v] = split(&to_hsv(&img, order));
        let [hh, l, hs] = split(&to_hls(&img, order));
        let [c0, c1, c2] = split(&img);
        let (red, blue) = match order {
            ChannelOrder::Rgb => (c0.clone(), c2.clone()),
            ChannelOrder::Bgr => (c2.clone(), c0.clone()),
        };
        let cases = [
            (ColorChannel::HsvH, h),
            (ColorChannel::HsvS, s),
            (ColorChannel::HsvV, v),
            (ColorChannel::HlsH, hh),
            (ColorChannel::HlsL, l),
            (ColorChannel::HlsS, hs),
            (ColorChannel::Gray, to_gray(&img, order)),
            (ColorChannel::Red, red),
            (ColorChannel::Green, c1.clone()),
            (ColorChannel::Blue, blue),
        ];
        for (ch, want) in cases {
            assert_eq!(channel(&img, order, ch), want, "{ch:?} {order:?}");
            let mut out = GrayImage::new(img.width(), img.height());
            channel_into(&img, order, ch, &mut out).unwrap();
            assert_eq!(out, want, "{ch:?} {order:?} (into)");
            let p = img.get_pixel(17, 9).0;
            assert_eq!(channel_pixel(p, order, ch), want.get_pixel(17, 9).0[0]);
        }
    }
}

#[test]
fn split_returns_storage_planes() {
    let img = RgbImage::from_fn(4, 3, |x, y| image::Rgb([x as u8, y as u8, (x * y) as u8]));
    let [a, b, c] = split(&img);
    for (x, y, p) in img.enumerate_pixels() {
        assert_eq!(
            [
                a.get_pixel(x, y).0[0],
                b.get_pixel(x, y).0[0],
                c.get_pixel(x, y).0[0]
            ],
            p.0
        );
    }
}

#[test]
fn bad_and_empty_inputs() {
    let img = RgbImage::new(8, 6);
    let mut wrong = GrayImage::new(6, 8);
    let err = channel_into(&img, ChannelOrder::Bgr, ColorChannel::HsvS, &mut wrong);
    assert!(matches!(err, Err(LaneError::BadImage(_))), "{err:?}");
    let mut wrong3 = RgbImage::new(8, 5);
    let err = to_hsv_into(&img, ChannelOrder::Bgr, &mut wrong3);
    assert!(matches!(err, Err(LaneError::BadImage(_))), "{err:?}");
    let err = to_hls_into(&img, ChannelOrder::Bgr, &mut wrong3);
    assert!(matches!(err, Err(LaneError::BadImage(_))), "{err:?}");
    let empty = RgbImage::new(0, 0);
    assert_eq!(to_hsv(&empty, ChannelOrder::Bgr).dimensions(), (0, 0));
    assert_eq!(to_hls(&empty, ChannelOrder::Bgr).dimensions(), (0, 0));
    assert_eq!(to_gray(&empty, ChannelOrder::Bgr).dimensions(), (0, 0));
    let mut out = GrayImage::new(0, 0);
    channel_into(&empty, ChannelOrder::Rgb, ColorChannel::HlsS, &mut out).unwrap();
    let [a, _, _] = split(&empty);
    assert_eq!(a.dimensions(), (0, 0));
}
