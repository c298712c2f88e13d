//! `skytrack eval --truth POSITIONS.yaml --report DIR`: the hand-measured positions as charts and
//! one HTML page, as the thesis shows its validation: the field with each measured spot and the
//! mean of its detections, the error per position, and their spread.

use std::path::{Path, PathBuf};

use skytrack_plots::{Bar, FieldLines, Page, PlotError, ReportDir, Section, Series, Table, Track};

use crate::positions::PositionsEvaluation;

/// The file names written into the report folder.
pub mod files {
    /// The page.
    pub const INDEX: &str = "index.html";
    /// Measured spots (rings) and mean detections coloured by their 2D error.
    pub const POSITIONS: &str = "positions.png";
    /// 2D error of the mean per position.
    pub const ERROR_BARS: &str = "error_2d_per_position.png";
    /// Histogram of the per-position 2D errors.
    pub const ERROR_HISTOGRAM: &str = "error_2d_histogram.png";
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.digits$}"))
}

/// Writes the charts and `index.html` into `dir` (created when missing); returns the files
/// written. A chart with nothing to draw (no position detected) is left out.
pub fn write_positions_report(
    dir: &Path,
    e: &PositionsEvaluation,
    field: Option<FieldLines>,
    intro: &[String],
) -> Result<Vec<PathBuf>, PlotError> {
    let mut report = ReportDir::create(dir)?;
    let label = |index: usize, object: &str| format!("#{index} {object}");
    let tracks: Vec<Track> = e
        .positions
        .iter()
        .filter_map(|p| {
            let (x, y) = (p.truth[0]?, p.truth[1]?);
            Some(Track {
                name: label(p.index, &p.object),
                reference_xy: vec![[x, y]],
                estimate_xy_error: p
                    .mean_position
                    .map(|m| ([m[0], m[1]], p.error_2d_mm.unwrap_or(0.0)))
                    .into_iter()
                    .collect(),
                ..Track::default()
            })
        })
        .collect();
    report.chart(
        files::POSITIONS,
        "measured positions and the mean of their detections",
        skytrack_plots::field_map(
            &dir.join(files::POSITIONS),
            "measured positions (rings) and mean detections, coloured by 2D error",
            field,
            &tracks,
            "2D error (mm)",
        ),
    )?;
    let bars: Vec<Bar> = e
        .positions
        .iter()
        .filter_map(|p| {
            p.error_2d_mm.map(|v| Bar {
                label: label(p.index, &p.object),
                value: v,
            })
        })
        .collect();
    report.chart(
        files::ERROR_BARS,
        "2D error of the mean per position",
        skytrack_plots::bars(
            &dir.join(files::ERROR_BARS),
            "2D error of the mean detection per position",
            "mm",
            &bars,
        ),
    )?;
    let errors = Series {
        name: "positions".into(),
        points: bars.iter().map(|b| [b.value, 0.0]).collect(),
    };
    report.chart(
        files::ERROR_HISTOGRAM,
        "histogram of the 2D errors",
        skytrack_plots::histogram(
            &dir.join(files::ERROR_HISTOGRAM),
            "2D error of the mean detection",
            "mm",
            std::slice::from_ref(&errors),
            15,
        ),
    )?;
    let page = page(e, field, intro, report.take_charts());
    report.finish(&page, files::INDEX)
}

fn page(
    e: &PositionsEvaluation,
    field: Option<FieldLines>,
    intro: &[String],
    images: Vec<(String, String)>,
) -> Page {
    let o = &e.overall;
    let mut intro = intro.to_vec();
    intro.push(format!("estimates: {}", e.estimate_topic));
    intro.push(match field {
        Some(f) => format!("field drawn: {} x {} m", f.length_m, f.width_m),
        None => "field not drawn (give --field LENGTHxWIDTH or --config)".into(),
    });
    let overall = Table {
        caption: "overall".into(),
        header: [
            "positions",
            "detected",
            "missing",
            "detections",
            "2D mean mm",
            "2D max mm",
            "3D mean mm",
            "per-detection 2D mean mm",
            "mean |yaw err| deg",
            "max |yaw err| deg",
        ]
        .map(String::from)
        .to_vec(),
        rows: vec![vec![
            o.positions.to_string(),
            o.detected.to_string(),
            o.missing.to_string(),
            o.detections.to_string(),
            opt(o.mean_error_2d_mm, 2),
            opt(o.max_error_2d_mm, 2),
            opt(o.mean_error_3d_mm, 2),
            opt(o.mean_detection_error_2d_mm, 2),
            opt(o.mean_abs_yaw_error_deg, 2),
            opt(o.max_abs_yaw_error_deg, 2),
        ]],
    };
    let xyz = |p: [Option<f64>; 3]| p.iter().map(|c| opt(*c, 3)).collect::<Vec<_>>().join(", ");
    let per_position = Table {
        caption: "per position (the mean of the detections in its window)".into(),
        header: [
            "#",
            "object",
            "truth x, y, z m",
            "window s",
            "n",
            "mean x, y, z m",
            "2D mm",
            "3D mm",
            "per-detection 2D mm",
            "std 2D mm",
            "yaw err deg",
        ]
        .map(String::from)
        .to_vec(),
        rows: e
            .positions
            .iter()
            .map(|p| {
                vec![
                    p.index.to_string(),
                    p.object.clone(),
                    xyz(p.truth),
                    format!("{:.3} .. {:.3}", p.window_s[0], p.window_s[1]),
                    p.detections.to_string(),
                    p.mean_position
                        .map_or_else(|| "missing".into(), |m| xyz(m.map(Some))),
                    opt(p.error_2d_mm, 2),
                    opt(p.error_3d_mm, 2),
                    opt(p.mean_detection_error_2d_mm, 2),
                    opt(p.std_2d_mm, 2),
                    opt(p.yaw_error_deg, 2),
                ]
            })
            .collect(),
    };
    Page {
        title: "skytrack eval: measured positions".into(),
        intro,
        sections: vec![Section {
            heading: "Positions".into(),
            paragraphs: vec![],
            tables: vec![overall, per_position],
            images,
        }],
    }
}
