//! BVH writer: tab-indented hierarchy, one frame per line, values with ≥ 9 significant digits.

use super::decimal::push_value;
use super::error::BvhError;
use super::Bvh;
use crate::skeleton::Skeleton;
use gesture_features::parallel::map_each;
use std::fmt::Write as _;
use std::path::Path;

/// Frames of text formatted by one thread at a time.
const FRAMES_PER_PIECE: usize = 64;

/// Pieces a thread formats, on average, between two writes: with one each, the thread that
/// finished first waited for the other at every batch.
const PIECES_PER_THREAD: usize = 4;

/// Formats a value with at least 9 significant digits for |v| ≥ 1e-11 (fixed notation, which
/// every BVH reader accepts), trailing zeros trimmed. Non-finite values give "0"; [`to_string`]
/// rejects them before formatting.
pub fn format_value(v: f64) -> String {
    let mut s = Vec::new();
    push_value(&mut s, v);
    String::from_utf8_lossy(&s).into_owned()
}

/// The BVH text of `bvh`. End-site joints become `End Site` blocks (their names are dropped).
/// NaN or infinite motion values are an error.
pub fn to_string(bvh: &Bvh) -> Result<String, BvhError> {
    let mut out = Vec::with_capacity(64 * bvh.skeleton.len() + bvh.motion.len() * 12);
    write_to(bvh, &mut out)?;
    Ok(String::from_utf8(out).expect("the writer writes UTF-8"))
}

/// Writes the text [`to_string`] gives to `w`, a few frames at a time (an hour of motion is
/// about 90 MB of text, never held whole). Checked before anything is written.
pub fn write_to(bvh: &Bvh, w: &mut dyn std::io::Write) -> Result<(), BvhError> {
    let skel = &bvh.skeleton;
    let channels = skel.channel_count();
    if bvh.motion.ncols() != channels {
        return Err(BvhError::ShapeMismatch {
            expected: channels,
            got: bvh.motion.ncols(),
        });
    }
    if let Some(((frame, column), &value)) = bvh.motion.indexed_iter().find(|(_, v)| !v.is_finite())
    {
        return Err(BvhError::NonFinite {
            frame,
            column,
            value,
        });
    }
    let mut out = String::with_capacity(64 * skel.len());
    out.push_str("HIERARCHY\n");
    write_joint(skel, &skel.children(), 0, 0, &mut out);
    out.push_str("MOTION\n");
    let _ = writeln!(out, "Frames: {}", bvh.motion.nrows());
    let _ = writeln!(out, "Frame Time: {}", format_value(bvh.frame_time));
    // The hierarchy is written depth-first; the frame columns follow that order.
    let offsets = skel.channel_offsets();
    let mut columns = Vec::with_capacity(channels);
    for i in depth_first(&skel.children()) {
        let n = skel.joints()[i].channels.len();
        columns.extend(offsets[i]..offsets[i] + n);
    }
    w.write_all(out.as_bytes()).map_err(BvhError::Write)?;
    // Frames are formatted in pieces on the pool's threads, a batch of pieces at a time, and
    // written in order: the text is the same, and only a batch is held.
    let frames = bvh.motion.nrows();
    let batch = FRAMES_PER_PIECE * PIECES_PER_THREAD * rayon::current_num_threads().max(1);
    for first in (0..frames).step_by(batch) {
        let last = (first + batch).min(frames);
        let pieces: Vec<usize> = (first..last).step_by(FRAMES_PER_PIECE).collect();
        let text = |start: usize| {
            let mut out = Vec::new();
            for f in start..(start + FRAMES_PER_PIECE).min(last) {
                let row = bvh.motion.row(f);
                for (k, &c) in columns.iter().enumerate() {
                    if k > 0 {
                        out.push(b' ');
                    }
                    push_value(&mut out, row[c]);
                }
                out.push(b'\n');
            }
            out
        };
        let texts: Vec<Vec<u8>> = map_each(pieces, text);
        for t in texts {
            w.write_all(&t).map_err(BvhError::Write)?;
        }
    }
    Ok(())
}

/// Joint indices in depth-first pre-order from the root (the order of a BVH hierarchy).
fn depth_first(children: &[Vec<usize>]) -> Vec<usize> {
    let mut order = Vec::with_capacity(children.len());
    let mut stack = vec![0usize];
    while let Some(i) = stack.pop() {
        order.push(i);
        stack.extend(children[i].iter().rev());
    }
    order
}

fn write_joint(skel: &Skeleton, children: &[Vec<usize>], i: usize, depth: usize, out: &mut String) {
    let j = &skel.joints()[i];
    let pad = "\t".repeat(depth);
    let off = j.offset.map(format_value).join(" ");
    if j.end_site {
        let _ = writeln!(out, "{pad}End Site\n{pad}{{\n{pad}\tOFFSET {off}\n{pad}}}");
        return;
    }
    let kind = if j.parent.is_none() { "ROOT" } else { "JOINT" };
    let _ = writeln!(out, "{pad}{kind} {}\n{pad}{{\n{pad}\tOFFSET {off}", j.name);
    let names: Vec<&str> = j.channels.iter().map(|c| c.bvh_name()).collect();
    let _ = writeln!(out, "{pad}\tCHANNELS {} {}", names.len(), names.join(" "));
    for &c in &children[i] {
        write_joint(skel, children, c, depth + 1, out);
    }
    let _ = writeln!(out, "{pad}}}");
}

/// Writes `bvh` to `path` (not atomically; the CLI handles temp files and renames).
pub fn write_file(bvh: &Bvh, path: impl AsRef<Path>) -> Result<(), BvhError> {
    let path = path.as_ref();
    let text = to_string(bvh)?;
    std::fs::write(path, text).map_err(|source| BvhError::Io {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_keep_significant_digits() {
        for v in [
            123.456789012_f64,
            -0.000123456789,
            1.5,
            98765.4321,
            1e-9 * 3.7,
        ] {
            let back: f64 = format_value(v).parse().unwrap();
            assert!(((back - v) / v).abs() < 1e-8, "{v} -> {}", format_value(v));
        }
        assert_eq!(format_value(-0.0), "0");
        assert_eq!(format_value(2.0), "2");
    }
}
