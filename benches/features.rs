//! Feature-extraction benchmarks.
fn main() {}
