//! BVH text → parser → (if it parses) forward kinematics and slerp resampling to 20 fps.
//! Any input must give a value or an error, never a panic or a hang.
#![no_main]

use gesture_core::{bvh, fk, resample};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(take) = bvh::parse_str(&text) {
        let _ = fk::forward_kinematics(&take);
        // Bounded work: resampling multiplies frames by up to fps_in / 20.
        if take.frames() * take.skeleton.channel_count() < 100_000 && take.fps() < 1000.0 {
            if let Ok(r) = resample::resample_take(&take, 20.0) {
                let _ = fk::forward_kinematics(&r);
            }
        }
    }
});
