//! Speech to a BVH with the built-in model, using only the public API:
//!
//! ```sh
//! cargo run --release -p gesture-core --example generate -- IN.wav OUT.bvh
//! ```
use gesture_core::{GenerateOptions, Generator};
use std::path::PathBuf;
use std::process::ExitCode;

fn run(input: &PathBuf, output: &PathBuf) -> Result<(), Box<dyn std::error::Error>> {
    let generator = Generator::builtin()?;
    let motion = generator.generate(input, &GenerateOptions::default())?;
    motion.save(output, None, false)?; // the format from the extension; never overwrites
    let (frames, joints, fps) = (motion.frames(), motion.joint_count(), motion.fps());
    println!(
        "{}: {frames} frames of {joints} joints at {fps} fps",
        output.display()
    );
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [input, output] = args.as_slice() else {
        eprintln!("usage: generate IN.wav OUT.bvh");
        return ExitCode::from(2);
    };
    match run(input, output) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
