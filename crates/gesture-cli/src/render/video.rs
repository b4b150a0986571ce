//! MP4 output through ffmpeg (a runtime dependency, found on PATH): raw RGB frames piped to its
//! stdin, H.264 in yuv420p (even sizes), the speech muxed in as AAC when given, cut to the
//! shorter of the two (`-shortest`).

use super::raster::Renderer;
use crate::usage::usage;
use anyhow::{anyhow, Context, Result};
use std::io::{Read, Write};
use std::path::Path;
use std::process::{Command, Stdio};

/// The program run for MP4 output (`GESTURE_FFMPEG` overrides it, for tests and odd installs).
fn ffmpeg_program() -> String {
    std::env::var("GESTURE_FFMPEG").unwrap_or_else(|_| "ffmpeg".to_string())
}

/// Checks that ffmpeg runs, before any frame is drawn; a missing one is a setup error that
/// says what to do.
pub fn check_ffmpeg() -> Result<()> {
    let program = ffmpeg_program();
    match Command::new(&program)
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
    {
        Ok(s) if s.success() => Ok(()),
        Ok(s) => Err(usage(format!(
            "`{program} -version` failed ({s}): MP4 output needs a working ffmpeg"
        ))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(usage(format!(
            "MP4 output needs ffmpeg, and `{program}` is not on PATH: install it \
             (Debian/Ubuntu: `apt install ffmpeg`) or write a .gif or .png instead"
        ))),
        Err(e) => Err(usage(format!("cannot run `{program}`: {e}"))),
    }
}

/// Encodes `frames` frames of `renderer` at `fps` into `out` (an `.mp4` path), with `audio`
/// from `audio_start` seconds when given.
pub fn write(
    renderer: &Renderer,
    frames: usize,
    fps: f64,
    audio: Option<(&Path, f64)>,
    out: &Path,
) -> Result<()> {
    let (w, h) = renderer.frame_size();
    if !w.is_multiple_of(2) || !h.is_multiple_of(2) {
        return Err(usage(format!(
            "MP4 frames must have even sizes, got {w}x{h}"
        )));
    }
    let program = ffmpeg_program();
    let mut cmd = Command::new(&program);
    cmd.args(["-hide_banner", "-loglevel", "error", "-nostdin", "-y"])
        .args(["-f", "rawvideo", "-pix_fmt", "rgb24"])
        .args(["-s", &format!("{w}x{h}"), "-r", &format!("{fps}")])
        .args(["-i", "pipe:0"]);
    if let Some((path, start)) = audio {
        if start > 0.0 {
            cmd.args(["-ss", &format!("{start}")]);
        }
        cmd.arg("-i").arg(path);
        cmd.args([
            "-map", "0:v:0", "-map", "1:a:0", "-c:a", "aac", "-b:a", "128k",
        ]);
        cmd.arg("-shortest");
    }
    cmd.args(["-c:v", "libx264", "-preset", "veryfast", "-crf", "20"])
        .args([
            "-pix_fmt",
            "yuv420p",
            "-movflags",
            "+faststart",
            "-f",
            "mp4",
        ])
        .arg(out)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut child = cmd
        .spawn()
        .with_context(|| format!("cannot start `{program}`"))?;
    let mut stderr = child.stderr.take().context("ffmpeg's stderr")?;
    let log = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    let fed = (|| -> Result<()> {
        let mut stdin = child.stdin.take().context("ffmpeg's stdin")?;
        let mut rgb = vec![0u8; (w * h * 3) as usize];
        for k in 0..frames {
            renderer.draw_into(k, &mut rgb)?;
            stdin
                .write_all(&rgb)
                .with_context(|| format!("sending frame {k} to ffmpeg"))?;
        }
        Ok(())
    })();
    let status = child.wait().context("waiting for ffmpeg")?;
    let log = log.join().unwrap_or_default();
    if !status.success() {
        let lines: Vec<&str> = log.trim().lines().collect();
        let tail = lines[lines.len().saturating_sub(4)..].join("; ");
        return Err(anyhow!(
            "ffmpeg failed ({status}): {}",
            if tail.is_empty() { "no message" } else { &tail }
        ));
    }
    fed
}
