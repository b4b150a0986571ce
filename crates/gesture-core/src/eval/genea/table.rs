//! The text form of a [`Genea2022Report`], laid out like the scripts' printouts in one table.

use super::Genea2022Report;
use crate::metrics::MeanStd;
use std::fmt::Write;

fn stat(s: Option<&MeanStd>, digits: usize) -> String {
    match s {
        Some(s) if s.n > 0 => format!("{:.*} ± {:.*}", digits, s.mean, digits, s.std),
        _ => "n/a".into(),
    }
}

fn value(v: Option<f64>, digits: usize) -> String {
    v.map_or("n/a".into(), |v| format!("{v:.digits$}"))
}

impl Genea2022Report {
    /// The report as text: AA, AJ, Hellinger distance and CCA per system, then the conventions.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let rows: Vec<_> = std::iter::once(&self.reference)
            .chain(&self.systems)
            .collect();
        let width = rows
            .iter()
            .map(|s| s.name.len())
            .max()
            .unwrap_or(12)
            .max(12)
            + 2;
        let _ = writeln!(
            out,
            "GENEA 2022 numerical evaluation: {} sequences, data at {} fps, derivatives scaled by \
             {} fps as the scripts do; mean ± std over sequences",
            self.sequences.len(),
            self.data_fps,
            self.assumed_fps
        );
        let _ = writeln!(
            out,
            "\n{:width$}{:>24}{:>26}{:>12}{:>12}{:>24}",
            "system", "AA (cm/s^2)", "AJ (cm/s^3)", "Hellinger", "CCA global", "CCA per sequence"
        );
        for s in &rows {
            let is_ref = std::ptr::eq(*s, &self.reference);
            let dash = |v: String| if is_ref { "-".to_string() } else { v };
            let per = match s.cca_undefined {
                0 => stat(s.cca.as_ref(), 5),
                n => format!("{} ({n} undef.)", stat(s.cca.as_ref(), 5)),
            };
            let _ = writeln!(
                out,
                "{:width$}{:>24}{:>26}{:>12}{:>12}{:>24}",
                s.name,
                stat(Some(&s.acceleration), 2),
                stat(Some(&s.jerk), 2),
                dash(value(s.hellinger, 4)),
                dash(value(s.cca_global, 5)),
                dash(per),
            );
        }
        let h = &self.histogram;
        let outside: Vec<String> = rows
            .iter()
            .map(|s| {
                let frac = s.velocity_outside as f64 / (s.velocity_values.max(1)) as f64;
                format!("{} {:.1}%", s.name, 100.0 * frac)
            })
            .collect();
        let _ = writeln!(
            out,
            "\nVelocity histograms: columns after the first {} read as {} triplets, pooled over \
             sequences; {} bins of {} {} from 0 to {}; outside (dropped): {}",
            h.dropped_columns,
            h.triplets,
            h.count,
            h.width,
            h.unit,
            h.edges.last().copied().unwrap_or(0.0),
            outside.join(", ")
        );
        out
    }
}
