//! Speed histograms of every system against the reference, one panel per joint set (the
//! paper's Figures 5/6), as PNG or SVG: what `gesture-cli eval --plot` draws. Text needs a
//! TrueType font, read at run time (`GESTURE_FONT`, else DejaVu Sans / Liberation Sans from the
//! usual system paths).

use crate::error::RenderError;
use gesture_core::eval::EvalReport;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Series colours: the reference is black, systems take these in turn.
const COLOURS: &[RGBColor] = &[
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Checks the plot file's extension (`.png` or `.svg`), to call before any work is done.
pub fn check_path(path: &Path) -> Result<(), RenderError> {
    match extension(path).as_deref() {
        Some("png") | Some("svg") => Ok(()),
        _ => Err(RenderError::PlotExtension {
            path: path.to_path_buf(),
        }),
    }
}

fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

/// Draws the histograms of `report` into the file `path`, as PNG or SVG by its extension.
pub fn draw(report: &EvalReport, path: &Path) -> Result<(), RenderError> {
    check_path(path)?;
    crate::font::register()?;
    let panels = report
        .histogram_sets
        .iter()
        .filter(|s| s.available)
        .count()
        .max(1);
    let size = (520 * panels as u32, 420);
    let result = if extension(path).as_deref() == Some("svg") {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw_on(report, &root).and_then(|_| root.present().map_err(|e| e.to_string()))
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw_on(report, &root).and_then(|_| root.present().map_err(|e| e.to_string()))
    };
    result.map_err(|reason| RenderError::Plot {
        path: path.to_path_buf(),
        reason,
    })
}

/// Draws the panels on `root`; a backend's failure as its message.
fn draw_on<DB: DrawingBackend>(
    report: &EvalReport,
    root: &DrawingArea<DB, Shift>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let sets: Vec<(usize, &gesture_core::eval::HistogramSet)> = report
        .histogram_sets
        .iter()
        .enumerate()
        .filter(|(_, s)| s.available)
        .collect();
    if sets.is_empty() {
        root.draw(&Text::new(
            "no speed histogram available",
            (20, 20),
            ("sans-serif", 20).into_font(),
        ))
        .map_err(err)?;
        return Ok(());
    }
    let areas = root.split_evenly((1, sets.len()));
    for (area, (j, set)) in areas.iter().zip(&sets) {
        let Some(bins) = set.bins else { continue };
        let centres: Vec<f64> = set.edges.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
        let series: Vec<(&str, &[f64])> = std::iter::once(&report.reference)
            .chain(&report.systems)
            .filter_map(|s| {
                let h = s.hellinger.get(*j)?;
                (!h.histogram.is_empty()).then_some((s.name.as_str(), h.histogram.as_slice()))
            })
            .collect();
        let top = series
            .iter()
            .flat_map(|(_, h)| h.iter().copied())
            .fold(0.0f64, f64::max)
            .max(1e-6)
            * 1.1;
        let title = format!("Speed histogram: {} ({} joints)", set.set, set.joints);
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20).into_font())
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(bins.min..bins.max, 0.0..top)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(format!("speed ({})", set.unit))
            .y_desc("relative frequency")
            .light_line_style(RGBColor(238, 238, 238))
            .label_style(("sans-serif", 14).into_font())
            .axis_desc_style(("sans-serif", 16).into_font())
            .draw()
            .map_err(err)?;
        for (k, (name, hist)) in series.iter().enumerate() {
            let colour = if k == 0 {
                BLACK
            } else {
                COLOURS[(k - 1) % COLOURS.len()]
            };
            let width = if k == 0 { 3 } else { 2 };
            chart
                .draw_series(LineSeries::new(
                    centres.iter().copied().zip(hist.iter().copied()),
                    colour.stroke_width(width),
                ))
                .map_err(err)?
                .label(name.to_string())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(width))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14).into_font())
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}
