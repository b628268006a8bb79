//! Wire-format tests: golden vectors, round trips, hostile input, specific
//! rejections, key expressions. One test binary with modules, so the
//! helpers in `common` compile once.

mod common;
mod golden;
mod hostile;
mod keys;
mod rejections;
mod roundtrip;
