//! Criterion benchmarks for lanempc live in `benches/benches/`; run `cargo bench -p benches`.
