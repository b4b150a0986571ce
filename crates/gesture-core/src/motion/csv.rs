//! Motion as CSV: a header `Joint_x,Joint_y,Joint_z,…`, then one line of positions per frame
//! (the shortest text that reads back as the same `f32`).

use super::{Motion, MotionError};
use ndarray::ArrayView2;
use std::io::Write;

/// The header's column names (`joint{j}` for joints without names).
pub fn header(motion: &Motion) -> Vec<String> {
    let names: Vec<String> = match motion.names() {
        Some(n) => n.to_vec(),
        None => (0..motion.joint_count())
            .map(|j| format!("joint{j}"))
            .collect(),
    };
    names
        .iter()
        .flat_map(|n| ["x", "y", "z"].map(|a| format!("{n}_{a}")))
        .collect()
}

/// Writes `motion` as CSV to `w`.
pub fn write(motion: &Motion, w: &mut impl Write) -> std::io::Result<()> {
    write_table(w, &header(motion), motion.rows().mapv(|v| v as f32).view())
}

/// Writes any table as CSV: a line of `header`, then a line per row, each value the shortest
/// text that reads back as the same `f32` (motion, feature tables).
pub fn write_table(
    w: &mut impl Write,
    header: &[String],
    rows: ArrayView2<'_, f32>,
) -> std::io::Result<()> {
    writeln!(w, "{}", header.join(","))?;
    let mut line = String::new();
    for row in rows.rows() {
        line.clear();
        for (k, v) in row.iter().enumerate() {
            if k > 0 {
                line.push(',');
            }
            line.push_str(&v.to_string());
        }
        writeln!(w, "{line}")?;
    }
    Ok(())
}

/// The CSV text of `motion`.
pub fn to_string(motion: &Motion) -> Result<String, MotionError> {
    let mut out = Vec::new();
    write(motion, &mut out).expect("writing to memory");
    Ok(String::from_utf8(out).expect("CSV is UTF-8"))
}
