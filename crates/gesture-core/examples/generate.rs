//! Speech to a BVH with the built-in model, using only the public API:
//!
//! ```sh
//! cargo run --release -p gesture-core --example generate -- IN.wav OUT.bvh
//! ```
use gesture_core::{GenerateOptions, Generator};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [input, output] = args.as_slice() else {
        return Err("usage: generate IN.wav OUT.bvh".into());
    };
    let generator = Generator::builtin()?;
    let motion = generator.generate(input, &GenerateOptions::default())?;
    motion.save(output, None, false)?;
    println!(
        "{}: {} frames of {} joints at {} fps",
        output.display(),
        motion.frames(),
        motion.joint_count(),
        motion.fps()
    );
    Ok(())
}
