//! The text form of an [`EvalReport`]: the paper's tables (Tables 1–3) as aligned columns.

use super::{EvalReport, SystemReport};
use crate::metrics::MeanStd;

fn fmt_stat(s: Option<&MeanStd>, digits: usize) -> String {
    match s {
        Some(s) if s.n > 0 => format!("{:.*} ± {:.*}", digits, s.mean, digits, s.std),
        _ => "n/a".into(),
    }
}

impl EvalReport {
    /// The report as the paper's tables, in text: APE / speed / acceleration / jerk, then the
    /// Hellinger distances per histogram set, the bins, then MAE and CCA (what `gesture-cli
    /// eval` prints).
    pub fn table(&self) -> String {
        table(self)
    }
}

fn table(r: &EvalReport) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let rows: Vec<&SystemReport> = std::iter::once(&r.reference).chain(&r.systems).collect();
    let width = rows
        .iter()
        .map(|s| s.name.len())
        .max()
        .unwrap_or(12)
        .max(12)
        + 2;
    let _ = writeln!(
        out,
        "{} sequences at {} fps; joints: {} ({}); mean ± std over sequences",
        r.sequences.len(),
        r.fps,
        r.joints,
        r.joint_count
    );
    let head = [
        "APE (cm)".to_string(),
        format!("speed ({})", r.reference.speed.unit),
        format!("acc ({})", r.reference.acceleration.unit),
        format!("jerk ({})", r.reference.jerk.unit),
    ];
    let _ = write!(out, "\n{:width$}", "system");
    for h in &head {
        let _ = write!(out, "{h:>22}");
    }
    out.push('\n');
    for s in &rows {
        let ape = if s.ape.is_none() && s.name == r.reference.name {
            "0".to_string()
        } else {
            fmt_stat(s.ape.as_ref(), 2)
        };
        let _ = writeln!(
            out,
            "{:width$}{:>22}{:>22}{:>22}{:>22}",
            s.name,
            ape,
            fmt_stat(Some(&s.speed), 2),
            fmt_stat(Some(&s.acceleration), 2),
            fmt_stat(Some(&s.jerk), 2)
        );
    }

    let _ = writeln!(
        out,
        "\nHellinger distance between speed histograms: per sequence mean ± std [pooled]"
    );
    let _ = write!(out, "{:width$}", "system");
    for set in &r.histogram_sets {
        let _ = write!(out, "{:>28}", set.set);
    }
    out.push('\n');
    for s in &rows {
        let _ = write!(out, "{:width$}", s.name);
        for h in &s.hellinger {
            let cell = if h.available {
                let pooled = h.pooled.map_or("n/a".into(), |p| format!("{p:.3}"));
                format!("{} [{pooled}]", fmt_stat(h.per_sequence.as_ref(), 3))
            } else {
                "n/a".into()
            };
            let _ = write!(out, "{cell:>28}");
        }
        out.push('\n');
    }
    let _ = writeln!(out, "\nBins ({}):", r.bins_mode);
    for set in &r.histogram_sets {
        match &set.bins {
            Some(b) => {
                let outside: Vec<String> = rows
                    .iter()
                    .filter_map(|s| {
                        let h = s.hellinger.iter().find(|h| h.set == set.set)?;
                        Some(format!(
                            "{} {:.1}%",
                            s.name,
                            100.0 * h.outside_fraction.unwrap_or(f64::NAN)
                        ))
                    })
                    .collect();
                let _ = writeln!(
                    out,
                    "  {} ({} joints): {:.3}..{:.3} {}, {} bins; outside: {}",
                    set.set,
                    set.joints,
                    b.min,
                    b.max,
                    set.unit,
                    b.count,
                    outside.join(", ")
                );
            }
            None => {
                let _ = writeln!(
                    out,
                    "  {}: unavailable ({})",
                    set.set,
                    set.note.as_deref().unwrap_or("")
                );
            }
        }
    }
    if !r.systems.is_empty() {
        let _ = writeln!(
            out,
            "\n{:width$}{:>22}{:>22}",
            "system",
            "MAE (cm)",
            format!("CCA ({} PCs)", r.cca_components)
        );
        for s in &r.systems {
            let cca = match (&s.cca, s.cca_undefined) {
                (c, 0) => fmt_stat(c.as_ref(), 3),
                (c, n) => format!("{} ({n} undef.)", fmt_stat(c.as_ref(), 3)),
            };
            let _ = writeln!(
                out,
                "{:width$}{:>22}{:>22}",
                s.name,
                fmt_stat(s.mae.as_ref(), 2),
                cca
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use crate::eval::{evaluate, EvalOptions, SystemInput};
    use crate::Motion;
    use ndarray::Array2;

    #[test]
    fn the_table_has_a_row_per_system_under_each_heading() {
        let take = |shift: f64| {
            let rows = Array2::from_shape_fn((40, 6), |(t, c)| (0.2 * t as f64 + c as f64).sin());
            Motion::new(rows + shift, 20.0)
                .expect("motion")
                .with_name("a")
        };
        let system = SystemInput {
            name: "shifted".into(),
            sequences: vec![take(1.0)],
        };
        let report = evaluate(&[take(0.0)], &[system], &EvalOptions::default()).expect("eval");
        let text = report.table();
        assert!(
            text.starts_with("1 sequences at 20 fps; joints: all (2)"),
            "{text}"
        );
        let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("shifted")).collect();
        assert_eq!(rows.len(), 3, "APE, Hellinger and MAE/CCA tables: {text}");
        // Every coordinate moved by 1: APE √3 cm, MAE 1 cm.
        assert!(rows[0].contains("1.73 ± 0.00"), "{}", rows[0]);
        assert!(rows[2].contains("1.00 ± 0.00"), "{}", rows[2]);
        assert!(
            text.contains("ground truth") && text.contains("Bins ("),
            "{text}"
        );
    }
}
