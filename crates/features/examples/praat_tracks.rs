//! Runs the Praat-style pitch and intensity trackers on a WAV file and writes JSON for parity
//! tests against parselmouth.
//!
//! Usage: `praat_tracks <in.wav> <time step: seconds or a/b, e.g. 1/180> <out.json>`
//!
//! The WAV may be 8–32-bit integer or 32-bit float; channels are averaged in f64 and the mean is
//! rounded once to f32 (the trackers' input type). The JSON holds the mono signal's sample rate
//! and length, both tracks (`t1`, `dt`, per-frame values; unvoiced F0 = 0, silent intensity =
//! −300) and both sampled with `value_at` on `t_i = i·dt` for `i < ceil((duration − dt) / dt)`
//! (numpy's `arange(0, duration − dt, dt)`), `null` where undefined. A track the audio is too
//! short for is `{"error": "..."}` with an all-`null` grid.

use std::error::Error;
use std::time::Instant;

use gesture_features::intensity::{intensity_track, IntensityConfig};
use gesture_features::pitch::{pitch_track, PitchConfig};

fn parse_step(s: &str) -> Result<f64, Box<dyn Error>> {
    let v = match s.split_once('/') {
        Some((a, b)) => a.trim().parse::<f64>()? / b.trim().parse::<f64>()?,
        None => s.trim().parse::<f64>()?,
    };
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("time step must be positive, got '{s}'").into());
    }
    Ok(v)
}

fn read_mono(path: &str) -> Result<(Vec<f32>, f64), Box<dyn Error>> {
    let mut reader = hound::WavReader::open(path).map_err(|e| format!("{path}: {e}"))?;
    let spec = reader.spec();
    let channels = usize::from(spec.channels.max(1));
    let interleaved: Vec<f64> = match spec.sample_format {
        hound::SampleFormat::Float => reader
            .samples::<f32>()
            .map(|s| s.map(f64::from))
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{path}: {e}"))?,
        hound::SampleFormat::Int => {
            let scale = 2f64.powi(i32::from(spec.bits_per_sample) - 1);
            reader
                .samples::<i32>()
                .map(|s| s.map(|v| f64::from(v) / scale))
                .collect::<Result<_, _>>()
                .map_err(|e| format!("{path}: {e}"))?
        }
    };
    let mono = interleaved
        .chunks_exact(channels)
        .map(|frame| (frame.iter().sum::<f64>() / channels as f64) as f32)
        .collect();
    Ok((mono, f64::from(spec.sample_rate)))
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [wav, step, out] = args.as_slice() else {
        return Err(
            "usage: praat_tracks <in.wav> <time step, e.g. 0.005 or 1/180> <out.json>".into(),
        );
    };
    let dt = parse_step(step)?;
    let (x, rate) = read_mono(wav)?;
    let started = Instant::now();
    let pitch = pitch_track(&x, rate, dt, &PitchConfig::default());
    let pitch_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let intensity = intensity_track(&x, rate, dt, &IntensityConfig::default());
    let intensity_s = started.elapsed().as_secs_f64();

    let duration = x.len() as f64 * (1.0 / rate);
    let n_grid = ((duration - dt) / dt).ceil().max(0.0) as usize;
    let grid: Vec<f64> = (0..n_grid).map(|i| i as f64 * dt).collect();
    // A track that could not be computed (audio too short) is reported, not fatal.
    let (pitch_json, pitch_grid) = match &pitch {
        Ok(p) => (
            serde_json::json!({ "t1": p.t1, "dt": p.dt, "f0": p.f0 }),
            grid.iter().map(|&t| p.value_at(t)).collect::<Vec<_>>(),
        ),
        Err(e) => (
            serde_json::json!({ "error": e.to_string() }),
            vec![None; n_grid],
        ),
    };
    let (intensity_json, intensity_grid) = match &intensity {
        Ok(i) => (
            serde_json::json!({ "t1": i.t1, "dt": i.dt, "db": i.db }),
            grid.iter().map(|&t| i.value_at(t)).collect::<Vec<_>>(),
        ),
        Err(e) => (
            serde_json::json!({ "error": e.to_string() }),
            vec![None; n_grid],
        ),
    };
    let json = serde_json::json!({
        "sample_rate": rate,
        "n_samples": x.len(),
        "seconds": { "pitch": pitch_s, "intensity": intensity_s },
        "pitch": pitch_json,
        "intensity": intensity_json,
        "grid": { "t": grid, "pitch": pitch_grid, "intensity": intensity_grid },
    });
    std::fs::write(out, serde_json::to_vec(&json)?).map_err(|e| format!("{out}: {e}"))?;
    eprintln!(
        "{wav}: pitch {pitch_s:.3} s, intensity {intensity_s:.3} s ({} samples at {rate} Hz)",
        x.len()
    );
    Ok(())
}
