//! Shared generators: edge-biased numbers and byte-level mutations.

use proptest::collection::vec;
use proptest::prelude::*;

/// A float biased towards the values that break parsers and solvers: zeros,
/// tiny and huge magnitudes, NaN and infinities, as well as ordinary values
/// in `-scale..scale`.
pub fn float(scale: f64) -> BoxedStrategy<f64> {
    prop_oneof![
        6 => -scale..scale,
        2 => 0.0..scale,
        1 => Just(0.0),
        1 => Just(-0.0),
        1 => -1e-9..1e-9,
        1 => prop_oneof![Just(1e300), Just(-1e300), Just(f64::MAX), Just(f64::MIN_POSITIVE)],
        1 => prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
        1 => any::<f64>(),
    ]
    .boxed()
}

/// A float from `lo..hi` most of the time, else [`float`] of the same scale.
pub fn float_in(lo: f64, hi: f64) -> BoxedStrategy<f64> {
    prop_oneof![8 => (lo..hi).boxed(), 1 => float(hi.abs().max(lo.abs()).max(1.0))].boxed()
}

/// One byte-level edit of a text or binary file.
#[derive(Debug, Clone)]
pub enum Edit {
    /// Overwrite the byte at (position mod len).
    Set(usize, u8),
    /// Insert bytes at (position mod len + 1).
    Insert(usize, Vec<u8>),
    /// Remove up to `n` bytes from (position mod len).
    Remove(usize, usize),
    /// Duplicate up to `n` bytes from (position mod len).
    Repeat(usize, usize),
    /// Cut the input at (position mod len + 1).
    Truncate(usize),
}

/// Up to `n` random edits.
pub fn edits(n: usize) -> BoxedStrategy<Vec<Edit>> {
    let one = prop_oneof![
        3 => (any::<usize>(), any::<u8>()).prop_map(|(p, b)| Edit::Set(p, b)),
        2 => (any::<usize>(), vec(any::<u8>(), 1..8)).prop_map(|(p, b)| Edit::Insert(p, b)),
        2 => (any::<usize>(), 1usize..16).prop_map(|(p, n)| Edit::Remove(p, n)),
        1 => (any::<usize>(), 1usize..64).prop_map(|(p, n)| Edit::Repeat(p, n)),
        1 => any::<usize>().prop_map(Edit::Truncate),
    ];
    vec(one, 0..=n).boxed()
}

/// `data` with `edits` applied in order.
pub fn apply(data: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut d = data.to_vec();
    for e in edits {
        let len = d.len().max(1);
        match e {
            Edit::Set(p, b) => {
                if !d.is_empty() {
                    let i = p % len;
                    d[i] = *b;
                }
            }
            Edit::Insert(p, b) => {
                let i = (p % len + 1).min(d.len());
                d.splice(i..i, b.iter().copied());
            }
            Edit::Remove(p, n) => {
                if !d.is_empty() {
                    let i = p % len;
                    let j = (i + n).min(d.len());
                    d.drain(i..j);
                }
            }
            Edit::Repeat(p, n) => {
                if !d.is_empty() {
                    let i = p % len;
                    let j = (i + n).min(d.len());
                    let chunk: Vec<u8> = d[i..j].to_vec();
                    d.splice(j..j, chunk);
                }
            }
            Edit::Truncate(p) => {
                let i = (p % len + 1).min(d.len());
                d.truncate(i);
            }
        }
    }
    d
}

/// TOML text of a float (TOML has `nan` and `inf`).
pub fn toml_f64(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{v:?}")
    }
}

/// JSON text of a float (JSON has no NaN: out-of-range literals instead).
pub fn json_f64(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        if v > 0.0 { "1e999" } else { "-1e999" }.into()
    } else {
        format!("{v:?}")
    }
}
