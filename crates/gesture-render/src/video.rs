//! MP4 output through ffmpeg (a runtime dependency, found on PATH): raw RGB frames piped to its
//! stdin, H.264 in yuv420p (even sizes), the speech muxed in as AAC when given, cut to the
//! shorter of the two (`-shortest`).

use crate::error::RenderError;
use crate::raster::Renderer;
use std::io::{Read, Write};
use std::path::Path;
use std::process::{Command, Stdio};

/// The program run for MP4 output (`GESTURE_FFMPEG` overrides it, for tests and odd installs).
fn ffmpeg_program() -> String {
    std::env::var("GESTURE_FFMPEG").unwrap_or_else(|_| "ffmpeg".to_string())
}

/// Checks that ffmpeg runs (the program `GESTURE_FFMPEG` names, else `ffmpeg` on `PATH`), as
/// MP4 output needs it: call it before any work is done. A missing one is
/// [`RenderError::FfmpegMissing`], whose message says how to install it or what to write
/// instead.
pub fn check_ffmpeg() -> Result<(), RenderError> {
    let program = ffmpeg_program();
    let ran = Command::new(&program)
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    match ran {
        Ok(s) if s.success() => Ok(()),
        Ok(status) => Err(RenderError::FfmpegBroken { program, status }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(RenderError::FfmpegMissing { program })
        }
        Err(error) => Err(RenderError::FfmpegUnrunnable { program, error }),
    }
}

/// Encodes `frames` frames of `renderer` at `fps` into `out` (an `.mp4` path), with `audio`
/// from `audio_start` seconds when given.
pub(crate) fn write(
    renderer: &Renderer,
    frames: usize,
    fps: f64,
    audio: Option<(&Path, f64)>,
    out: &Path,
) -> Result<(), RenderError> {
    let (w, h) = renderer.frame_size();
    if !w.is_multiple_of(2) || !h.is_multiple_of(2) {
        return Err(RenderError::OddFrameSize {
            width: w,
            height: h,
        });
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
    let mut child = cmd.spawn().map_err(|source| RenderError::FfmpegStart {
        program: program.clone(),
        source,
    })?;
    let mut stderr = child.stderr.take().expect("ffmpeg's stderr is piped");
    let log = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    let fed = (|| -> Result<(), RenderError> {
        let mut stdin = child.stdin.take().expect("ffmpeg's stdin is piped");
        let mut rgb = vec![0u8; (w * h * 3) as usize];
        for k in 0..frames {
            renderer.draw_into(k, &mut rgb)?;
            stdin
                .write_all(&rgb)
                .map_err(|source| RenderError::FfmpegSend { frame: k, source })?;
        }
        Ok(())
    })();
    let status = child
        .wait()
        .map_err(|source| RenderError::FfmpegWait { source })?;
    let log = log.join().unwrap_or_default();
    if !status.success() {
        let lines: Vec<&str> = log.trim().lines().collect();
        let log = lines[lines.len().saturating_sub(4)..].join("; ");
        return Err(RenderError::FfmpegFailed { status, log });
    }
    fed
}
