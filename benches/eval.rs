//! Evaluation benchmark (filled in below).
fn main() {}
