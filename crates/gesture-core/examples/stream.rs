//! Live generation: feeds a recording to a [`Stream`] in 100 ms pieces, as a microphone would
//! deliver it, and prints when the motion frames come out and how they compare with offline
//! generation of the whole file.
//!
//! ```text
//! cargo run --release -p gesture-core --example stream -- [AUDIO] [BUNDLE_DIR]
//! ```
//! Defaults: `examples/audio/arctic_a0007.wav` and the built-in model. The stream owns a handle
//! to the generator (`Arc`), as a server holding many streams would.

use gesture_core::{Bundle, GenerateOptions, Generator, Stream};
use gesture_features::decode_file;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut args = std::env::args_os().skip(1);
    let audio_path = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| repo.join("examples/audio/arctic_a0007.wav"));
    let generator = Arc::new(match args.next() {
        Some(dir) => Generator::new(Bundle::load(PathBuf::from(dir))?),
        None => Generator::builtin()?,
    });
    let audio = decode_file(&audio_path)?;
    let fps = generator.bundle().manifest().fps;
    let mut stream = Stream::new(Arc::clone(&generator), audio.sample_rate)?;
    println!(
        "{}: {:.2} s at {} Hz; motion at {fps} fps, look-ahead {:.2} s",
        audio_path.display(),
        audio.duration(),
        audio.sample_rate,
        stream.lookahead_s()
    );

    let piece = audio.sample_rate as usize / 10;
    let mut frames = Vec::new();
    let mut compute = 0.0;
    for (i, chunk) in audio.samples.chunks(piece).enumerate() {
        let start = Instant::now();
        let out = stream.push(chunk)?;
        compute += start.elapsed().as_secs_f64();
        if out.nrows() > 0 {
            let heard = ((i * piece + chunk.len()) as f64) / audio.sample_rate as f64;
            let newest = stream.frames_out() as f64 / fps;
            println!(
                "after {heard:5.2} s of audio: frames {:4}..{:4} out (motion up to {newest:5.2} s)",
                stream.frames_out() - out.nrows(),
                stream.frames_out()
            );
        }
        frames.extend(out.rows().into_iter().map(|r| r.to_vec()));
    }
    let start = Instant::now();
    let rest = stream.finish()?;
    compute += start.elapsed().as_secs_f64();
    println!("end of audio: {} more frames", rest.nrows());
    frames.extend(rest.rows().into_iter().map(|r| r.to_vec()));

    // The stream gives the network's positions before post-processing: compare with raw output.
    let raw = GenerateOptions {
        raw: true,
        ..GenerateOptions::default()
    };
    let offline = generator.generate(&audio, &raw)?;
    let worst = frames
        .iter()
        .zip(offline.rows().rows())
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (*x as f64 - y).abs()))
        .fold(0.0f64, f64::max);
    println!(
        "{} frames streamed ({} offline) in {:.0} ms of computation ({:.0}x real time); \
         largest coordinate difference from offline {worst:.3} cm",
        frames.len(),
        offline.frames(),
        compute * 1e3,
        audio.duration() / compute
    );
    Ok(())
}
