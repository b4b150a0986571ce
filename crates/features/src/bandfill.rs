//! A stationary noise floor in the empty band of upsampled audio.
//!
//! A model trained on full-band speech (the authors' model: 44.1 kHz) sees an empty band above
//! the original Nyquist frequency when given upsampled 16 kHz speech, and its MFCCs change a lot
//! (digital silence in those filters). Measured on Trinity speech (models/default/MODEL_CARD.md),
//! white noise high-passed above the old Nyquist at about −33 dB re the recording's RMS brings the
//! motion much closer to what the full-band recording gives than plain resampling does.

/// One RBJ high-pass biquad (direct form I).
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    x: [f64; 2],
    y: [f64; 2],
}

impl Biquad {
    fn highpass(cutoff: f64, rate: f64, q: f64) -> Self {
        let w0 = 2.0 * std::f64::consts::PI * cutoff / rate;
        let (s, c) = w0.sin_cos();
        let alpha = s / (2.0 * q);
        let a0 = 1.0 + alpha;
        Self {
            b: [(1.0 + c) / 2.0 / a0, -(1.0 + c) / a0, (1.0 + c) / 2.0 / a0],
            a: [-2.0 * c / a0, (1.0 - alpha) / a0],
            x: [0.0; 2],
            y: [0.0; 2],
        }
    }

    #[inline]
    fn run(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.b[1] * self.x[0] + self.b[2] * self.x[1]
            - self.a[0] * self.y[0]
            - self.a[1] * self.y[1];
        self.x = [x, self.x[0]];
        self.y = [y, self.y[0]];
        y
    }
}

/// An 8th-order Butterworth high-pass as four biquads.
fn butterworth_highpass(cutoff: f64, rate: f64) -> Vec<Biquad> {
    const ORDER: usize = 8;
    (1..=ORDER / 2)
        .map(|k| {
            let theta = std::f64::consts::PI * (2 * k - 1) as f64 / (2 * ORDER) as f64;
            Biquad::highpass(cutoff, rate, 1.0 / (2.0 * theta.cos()))
        })
        .collect()
}

/// Deterministic white noise (xorshift64*, uniform in [-1, 1)), so results are reproducible.
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (v >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Level of the floor relative to the recording's RMS, in dB.
pub const DEFAULT_LEVEL_DB: f64 = -33.0;

/// Adds white noise high-passed above `cutoff_hz` to `samples` (at `rate` Hz), scaled to
/// `level_db` relative to the samples' RMS. Silent input stays silent.
pub fn fill_empty_band(samples: &mut [f32], rate: u32, cutoff_hz: f64, level_db: f64) {
    let n = samples.len();
    if n == 0 || cutoff_hz >= rate as f64 / 2.0 {
        return;
    }
    let rms = (samples.iter().map(|&s| (s as f64).powi(2)).sum::<f64>() / n as f64).sqrt();
    if rms == 0.0 {
        return;
    }
    // Two passes over the same noise: measure the filtered noise's RMS, then add it scaled.
    let filtered = |mut f: Box<dyn FnMut(usize, f64) + '_>| {
        let mut noise = Noise(0x9e37_79b9_7f4a_7c15);
        let mut chain = butterworth_highpass(cutoff_hz, rate as f64);
        for i in 0..n {
            let mut v = noise.next();
            for b in &mut chain {
                v = b.run(v);
            }
            f(i, v);
        }
    };
    let mut energy = 0.0;
    filtered(Box::new(|_, v| energy += v * v));
    let noise_rms = (energy / n as f64).sqrt();
    if noise_rms == 0.0 {
        return;
    }
    let gain = rms * 10f64.powf(level_db / 20.0) / noise_rms;
    filtered(Box::new(|i, v| {
        samples[i] = (samples[i] as f64 + gain * v) as f32
    }));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_floor_sits_above_the_cutoff_at_the_asked_level() {
        let rate = 44_100;
        let n = rate as usize * 2;
        // A 300 Hz tone stands in for band-limited speech.
        let tone: Vec<f32> = (0..n)
            .map(|i| {
                (0.3 * (2.0 * std::f64::consts::PI * 300.0 * i as f64 / rate as f64).sin()) as f32
            })
            .collect();
        let mut x = tone.clone();
        fill_empty_band(&mut x, rate, 8000.0, -33.0);
        let added: Vec<f64> = x.iter().zip(&tone).map(|(a, b)| (*a - *b) as f64).collect();
        let rms = |v: &[f64]| (v.iter().map(|s| s * s).sum::<f64>() / v.len() as f64).sqrt();
        let tone_rms = rms(&tone.iter().map(|&v| v as f64).collect::<Vec<_>>());
        let level = 20.0 * (rms(&added) / tone_rms).log10();
        assert!((level + 33.0).abs() < 0.1, "{level} dB");
        // Little of it below the cutoff: a 1st difference (a crude high-pass) keeps most energy.
        let low: Vec<f64> = added
            .windows(64)
            .step_by(64)
            .map(|w| w.iter().sum::<f64>() / 64.0)
            .collect();
        assert!(
            rms(&low) < 0.05 * rms(&added),
            "{} vs {}",
            rms(&low),
            rms(&added)
        );
        let mut silent = vec![0.0f32; 1000];
        fill_empty_band(&mut silent, rate, 8000.0, -33.0);
        assert!(silent.iter().all(|&v| v == 0.0));
    }
}
