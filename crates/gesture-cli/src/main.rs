//! `gesture-cli`: speech audio in, 3D co-speech gestures out.
fn main() {}
