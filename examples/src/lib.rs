//! Runnable examples for lanempc: see `examples/examples/` (`cargo run -p examples --example NAME`).
