//! Runs one preset on a file many times, for profilers: `profile_features FILE PRESET [REPEATS]`.

use gesture_features::{decode_file, extract, preset};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, path, name, rest @ ..] = args.as_slice() else {
        return Err("usage: profile_features FILE PRESET [REPEATS]".into());
    };
    let repeats: usize = rest.first().map(|s| s.parse()).transpose()?.unwrap_or(10);
    let mut audio = decode_file(std::path::Path::new(path))?;
    audio.samples.truncate(60 * audio.sample_rate as usize);
    let cfg = preset(name)?;
    let start = Instant::now();
    for _ in 0..repeats {
        std::hint::black_box(extract(&audio, &cfg)?);
    }
    let each = start.elapsed().as_secs_f64() / repeats as f64;
    println!("{name}: {:.2} ms per run", each * 1e3);
    Ok(())
}
