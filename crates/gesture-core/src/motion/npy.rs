//! Motion as a float32 `.npy` table `[frames, joints·3]` with its JSON [`sidecar`](super::sidecar)
//! beside it (`X.npy` + `X.json`).

use super::sidecar::Sidecar;
use super::Motion;
use ndarray::Array2;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The sidecar's path for the table `npy` (`X.npy` → `X.json`).
pub fn sidecar_path(npy: &Path) -> PathBuf {
    npy.with_extension("json")
}

/// The positions as a float32 table `[frames, joints·3]`.
pub fn table(motion: &Motion) -> Array2<f32> {
    motion.rows().mapv(|v| v as f32)
}

/// Writes the float32 table of `motion` to `w`.
pub fn write_table(motion: &Motion, w: &mut impl Write) -> Result<(), ndarray_npy::WriteNpyError> {
    use ndarray_npy::WriteNpyExt;
    table(motion).write_npy(w)
}

/// The sidecar of the table [`write_table`] writes.
pub fn sidecar(motion: &Motion) -> Sidecar {
    Sidecar::describe(motion, [motion.frames(), 3 * motion.joint_count()])
}
