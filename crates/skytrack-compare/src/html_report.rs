//! `--report DIR`: the comparison as charts and one HTML page (`DIR/index.html`), for people;
//! `--json` stays the form for programs.

use std::path::{Path, PathBuf};

use skytrack_plots::{Bar, FieldLines, Page, PlotError, ReportDir, Section, Series, Table, Track};

use crate::balls::{BallReport, BallScores};
use crate::compare::{Errors, Report};
use crate::metrics::PoseRelation;
use crate::stats::Stats;

/// The file names written into the report folder, for tests and scripts.
pub mod files {
    /// The page.
    pub const INDEX: &str = "index.html";
    /// Truth and estimate over the field, coloured by APE trans_part.
    pub const TRAJECTORIES: &str = "trajectories.png";
    /// APE trans_part over time, one line per estimate.
    pub const APE_TRANS_OVER_TIME: &str = "ape_trans_part_over_time.png";
    /// APE angle_deg over time (when computed).
    pub const APE_ANGLE_OVER_TIME: &str = "ape_angle_deg_over_time.png";
    /// RPE trans_part over time (when computed).
    pub const RPE_TRANS_OVER_TIME: &str = "rpe_trans_part_over_time.png";
    /// Histogram of APE trans_part, estimates overlaid.
    pub const APE_TRANS_HISTOGRAM: &str = "ape_trans_part_histogram.png";
    /// APE trans_part RMSE per estimate.
    pub const APE_TRANS_BARS: &str = "ape_trans_part_rmse.png";
    /// NEES over time (when the estimate states covariances).
    pub const NEES_OVER_TIME: &str = "nees_over_time.png";
    /// APE angle_deg RMSE per estimate (when computed).
    pub const APE_ANGLE_BARS: &str = "ape_angle_deg_rmse.png";
}

/// The ball report's file names (`--report DIR` with a BallArray truth).
pub mod ball_files {
    /// The page.
    pub const INDEX: &str = "index.html";
    /// Matched estimate balls coloured by error, false reports and misses, over the field.
    pub const MAP: &str = "balls_over_the_field.png";
    /// Matched ball error over time.
    pub const ERROR_OVER_TIME: &str = "ball_error_over_time.png";
    /// Histogram of the matched ball errors.
    pub const ERROR_HISTOGRAM: &str = "ball_error_histogram.png";
    /// Recall per distance bin.
    pub const RECALL_BY_DISTANCE: &str = "ball_recall_by_distance.png";
    /// Precision per distance bin.
    pub const PRECISION_BY_DISTANCE: &str = "ball_precision_by_distance.png";
}

/// A short label for an estimate source: the child frame of `BAG:/tf:PARENT.CHILD`, the topic
/// of `BAG:TOPIC`, the file name of a TUM file.
pub fn short_name(source: &str) -> String {
    if let Some((_, pair)) = source.rsplit_once(":/tf:")
        && let Some((_, child)) = pair.split_once('.')
    {
        return child.to_owned();
    }
    if let Some(i) = source.find(":/") {
        return source[i + 1..].to_owned();
    }
    Path::new(source)
        .file_name()
        .map_or_else(|| source.to_owned(), |f| f.to_string_lossy().into_owned())
}

/// Writes the charts and `index.html` into `dir` (created when missing); returns the files
/// written. `intro` lines go under the title (the command, the options). A chart with nothing to
/// draw (e.g. no RPE) is left out of the page, not an error.
pub fn write_report(
    dir: &Path,
    reports: &[Report],
    field: Option<FieldLines>,
    intro: &[String],
) -> Result<Vec<PathBuf>, PlotError> {
    let names: Vec<String> = reports.iter().map(|r| short_name(&r.estimate)).collect();
    let t0 = reports
        .iter()
        .filter_map(|r| r.paired.1.stamps.first().copied())
        .reduce(f64::min)
        .unwrap_or(0.0);
    let mut report = ReportDir::create(dir)?;

    let tracks: Vec<Track> = reports
        .iter()
        .zip(&names)
        .map(|(r, name)| track(r, name))
        .collect();
    report.chart(
        files::TRAJECTORIES,
        "truth (grey) and estimate over the field, coloured by APE trans_part",
        skytrack_plots::field_map(
            &dir.join(files::TRAJECTORIES),
            "truth (grey lines) and estimates, coloured by position error; x: flipped",
            field,
            &tracks,
            "APE trans_part (m)",
        ),
    )?;
    let over_time = [
        (
            files::APE_TRANS_OVER_TIME,
            "APE trans_part over time",
            "m",
            PoseRelation::TransPart,
            false,
        ),
        (
            files::APE_ANGLE_OVER_TIME,
            "APE angle_deg over time",
            "deg",
            PoseRelation::AngleDeg,
            false,
        ),
        (
            files::RPE_TRANS_OVER_TIME,
            "RPE trans_part over time (at each pair's first pose)",
            "m",
            PoseRelation::TransPart,
            true,
        ),
    ];
    for (file, title, unit, relation, rpe) in over_time {
        let series: Vec<Series> = reports
            .iter()
            .zip(&names)
            .filter_map(|(r, name)| {
                let errors = if rpe { &r.rpe_errors } else { &r.ape_errors };
                errors.get(&relation).map(|e| Series {
                    name: name.clone(),
                    points: over_time_points(e, t0),
                })
            })
            .collect();
        let path = dir.join(file);
        let result =
            skytrack_plots::lines(&path, title, "time since the first pose (s)", unit, &series);
        report.chart(file, title, result)?;
    }
    let nees: Vec<Series> = reports
        .iter()
        .zip(&names)
        .filter_map(|(r, name)| {
            r.nees.as_ref().map(|n| Series {
                name: format!("{name} (dof {})", n.dof),
                points: over_time_points(
                    &Errors {
                        stamps: n.values.iter().map(|v| v.0).collect(),
                        values: n.values.iter().map(|v| v.1).collect(),
                    },
                    t0,
                ),
            })
        })
        .collect();
    if !nees.is_empty() {
        let title = "NEES over time (mean = dof when the stated covariance is right)";
        let result = skytrack_plots::lines(
            &dir.join(files::NEES_OVER_TIME),
            title,
            "time since the first pose (s)",
            "NEES",
            &nees,
        );
        report.chart(files::NEES_OVER_TIME, title, result)?;
    }
    let histogram: Vec<Series> = reports
        .iter()
        .zip(&names)
        .filter_map(|(r, name)| {
            r.ape_errors.get(&PoseRelation::TransPart).map(|e| Series {
                name: name.clone(),
                points: e.values.iter().map(|&v| [v, 0.0]).collect(),
            })
        })
        .collect();
    report.chart(
        files::APE_TRANS_HISTOGRAM,
        "histogram of APE trans_part",
        skytrack_plots::histogram(
            &dir.join(files::APE_TRANS_HISTOGRAM),
            "APE trans_part",
            "m",
            &histogram,
            30,
        ),
    )?;
    for (file, relation, unit) in [
        (files::APE_TRANS_BARS, "trans_part", "m"),
        (files::APE_ANGLE_BARS, "angle_deg", "deg"),
    ] {
        let entries: Vec<Bar> = reports
            .iter()
            .zip(&names)
            .filter_map(|(r, name)| {
                r.ape.get(relation).map(|s| Bar {
                    label: name.clone(),
                    value: s.rmse,
                })
            })
            .collect();
        let title = format!("APE {relation} RMSE per estimate");
        let result = skytrack_plots::bars(&dir.join(file), &title, unit, &entries);
        report.chart(file, &title, result)?;
    }

    let page = page(reports, &names, field, intro, report.take_charts());
    report.finish(&page, files::INDEX)
}

/// [`write_report`] for ball comparisons: the field with every matched estimate ball coloured
/// by its error, false reports as crosses and misses as rings; error over time and its
/// histogram; recall and precision per distance from the robot; and the tables.
pub fn write_ball_report(
    dir: &Path,
    reports: &[BallReport],
    field: Option<FieldLines>,
    intro: &[String],
) -> Result<Vec<PathBuf>, PlotError> {
    let names: Vec<String> = reports.iter().map(|r| short_name(&r.estimate)).collect();
    let t0 = reports
        .iter()
        .filter_map(|r| r.matches.first().map(|m| m.stamp))
        .reduce(f64::min)
        .unwrap_or(0.0);
    let mut report = ReportDir::create(dir)?;
    let tracks: Vec<Track> = reports
        .iter()
        .zip(&names)
        .map(|(r, name)| Track {
            name: name.clone(),
            truth_xy: Vec::new(),
            estimate_xy_error: r.matches.iter().map(|m| (m.estimate, m.error)).collect(),
            marked_xy: r.false_xy.clone(),
            reference_xy: r.missed_xy.clone(),
        })
        .collect();
    report.chart(
        ball_files::MAP,
        "matched ball estimates coloured by error, false reports (x), misses (o)",
        skytrack_plots::field_map(
            &dir.join(ball_files::MAP),
            "ball estimates coloured by error; x: false report, o: missed ball",
            field,
            &tracks,
            "ball error (m)",
        ),
    )?;
    let errors = |r: &BallReport| -> Vec<[f64; 2]> {
        let e = Errors {
            stamps: r.matches.iter().map(|m| m.stamp).collect(),
            values: r.matches.iter().map(|m| m.error).collect(),
        };
        over_time_points(&e, t0)
    };
    let series: Vec<Series> = reports
        .iter()
        .zip(&names)
        .map(|(r, name)| Series {
            name: name.clone(),
            points: errors(r),
        })
        .collect();
    let title = "matched ball error over time";
    let path = dir.join(ball_files::ERROR_OVER_TIME);
    let result =
        skytrack_plots::lines(&path, title, "time since the first match (s)", "m", &series);
    report.chart(ball_files::ERROR_OVER_TIME, title, result)?;
    let values: Vec<Series> = reports
        .iter()
        .zip(&names)
        .map(|(r, name)| Series {
            name: name.clone(),
            points: r.matches.iter().map(|m| [m.error, 0.0]).collect(),
        })
        .collect();
    let path = dir.join(ball_files::ERROR_HISTOGRAM);
    let result = skytrack_plots::histogram(&path, "matched ball error", "m", &values, 30);
    report.chart(
        ball_files::ERROR_HISTOGRAM,
        "histogram of the ball errors",
        result,
    )?;
    for (file, what, pick) in [
        (
            ball_files::RECALL_BY_DISTANCE,
            "recall",
            (|s: &BallScores| s.recall) as fn(&BallScores) -> Option<f64>,
        ),
        (
            ball_files::PRECISION_BY_DISTANCE,
            "precision",
            |s: &BallScores| s.precision,
        ),
    ] {
        let bars: Vec<Bar> = reports
            .iter()
            .zip(&names)
            .flat_map(|(r, name)| {
                r.bins.iter().filter_map(move |b| {
                    pick(&b.scores).map(|v| Bar {
                        label: if reports.len() > 1 {
                            format!("{name} {}", b.label())
                        } else {
                            b.label()
                        },
                        value: v,
                    })
                })
            })
            .collect();
        let title = format!("{what} by distance from the robot");
        let result = skytrack_plots::bars(&dir.join(file), &title, what, &bars);
        report.chart(file, &title, result)?;
    }
    let page = ball_page(reports, &names, field, intro, report.take_charts());
    report.finish(&page, ball_files::INDEX)
}

/// Counts, rates and error of one set of balls as table cells.
fn ball_cells(s: &BallScores) -> Vec<String> {
    let rate = |v: Option<f64>| v.map_or_else(|| "-".into(), |v| format!("{v:.4}"));
    vec![
        s.true_positives.to_string(),
        s.false_reports.to_string(),
        s.misses.to_string(),
        rate(s.precision),
        rate(s.recall),
        cell(s.error.as_ref(), |e| e.rmse),
        cell(s.error.as_ref(), |e| e.mean),
        cell(s.error.as_ref(), |e| e.max),
    ]
}

const BALL_HEADER: [&str; 8] = [
    "true positives",
    "false reports",
    "misses",
    "precision",
    "recall",
    "error rmse m",
    "error mean m",
    "error max m",
];

fn ball_page(
    reports: &[BallReport],
    names: &[String],
    field: Option<FieldLines>,
    intro: &[String],
    charts: Vec<(String, String)>,
) -> Page {
    let mut intro = intro.to_vec();
    if let Some(r) = reports.first() {
        intro.push(format!(
            "truth: {} (gate {} m, stamps within {} s)",
            r.truth, r.gate_m, r.t_max_diff_s
        ));
    }
    intro.push(match field {
        Some(f) => format!("field drawn: {} x {} m", f.length_m, f.width_m),
        None => "field not drawn (give --field LENGTHxWIDTH or --config)".into(),
    });
    let mut header: Vec<String> = ["estimate", "messages", "uncovered", "no TF", "coverage %"]
        .map(String::from)
        .to_vec();
    header.extend(BALL_HEADER.map(String::from));
    let summary = Table {
        caption: "one row per estimate".into(),
        header,
        rows: reports
            .iter()
            .zip(names)
            .map(|(r, name)| {
                let mut row = vec![
                    name.clone(),
                    r.messages.to_string(),
                    r.uncovered.to_string(),
                    r.no_tf.to_string(),
                    format!("{:.1}", 100.0 * r.coverage),
                ];
                row.extend(ball_cells(&r.balls));
                row
            })
            .collect(),
    };
    let mut sections = vec![Section {
        heading: "Balls".into(),
        paragraphs: vec![],
        tables: vec![summary],
        images: charts,
    }];
    for (r, name) in reports.iter().zip(names) {
        let mut header: Vec<String> = vec!["distance from the robot".into()];
        header.extend(BALL_HEADER.map(String::from));
        let paragraphs = vec![
            format!("source: {}", r.estimate),
            match &r.robot_position {
                Some(from) => format!(
                    "robot position from {from}; {} balls without one at their stamp",
                    r.unbinned
                ),
                None => "no robot position: not binned by distance".into(),
            },
        ];
        sections.push(Section {
            heading: name.clone(),
            paragraphs,
            tables: vec![Table {
                caption: String::new(),
                header,
                rows: r
                    .bins
                    .iter()
                    .map(|b| {
                        let mut row = vec![b.label()];
                        row.extend(ball_cells(&b.scores));
                        row
                    })
                    .collect(),
            }],
            images: vec![],
        });
    }
    Page {
        title: "skytrack compare: balls".into(),
        intro,
        sections,
    }
}

/// The truth at the scored stamps as a line, the aligned estimate as points coloured by APE
/// trans_part (when computed; else uncoloured), flips as crosses.
fn track(r: &Report, name: &str) -> Track {
    let xy = |p: &nalgebra::Isometry3<f64>| [p.translation.x, p.translation.y];
    let errors = r.ape_errors.get(&PoseRelation::TransPart);
    Track {
        name: name.to_owned(),
        truth_xy: r.paired.0.frame_from_body.iter().map(xy).collect(),
        estimate_xy_error: r
            .paired
            .1
            .frame_from_body
            .iter()
            .enumerate()
            .map(|(i, p)| {
                (
                    xy(p),
                    errors.and_then(|e| e.values.get(i)).copied().unwrap_or(0.0),
                )
            })
            .collect(),
        marked_xy: r
            .flips
            .as_ref()
            .map_or_else(Vec::new, |f| f.positions_xy.clone()),
        reference_xy: Vec::new(),
    }
}

/// (time since `t0`, error), broken (a NaN point) where consecutive stamps are more than three
/// median steps apart: time without pairs (uncovered, flipped) is not drawn as a line across.
fn over_time_points(e: &Errors, t0: f64) -> Vec<[f64; 2]> {
    let mut steps: Vec<f64> = e.stamps.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    let gap = steps
        .get(steps.len() / 2)
        .map_or(f64::INFINITY, |m| 3.0 * m);
    let mut out = Vec::with_capacity(e.stamps.len() + 4);
    for (i, (&t, &v)) in e.stamps.iter().zip(&e.values).enumerate() {
        if i > 0 && t - e.stamps[i - 1] > gap {
            out.push([f64::NAN, f64::NAN]);
        }
        out.push([t - t0, v]);
    }
    out
}

/// `{:.6}` of a statistic, `-` when absent.
fn cell(s: Option<&Stats>, pick: fn(&Stats) -> f64) -> String {
    s.map_or_else(|| "-".into(), |s| format!("{:.6}", pick(s)))
}

fn page(
    reports: &[Report],
    names: &[String],
    field: Option<FieldLines>,
    intro: &[String],
    charts: Vec<(String, String)>,
) -> Page {
    let mut intro = intro.to_vec();
    if let Some(r) = reports.first() {
        intro.push(format!("truth: {}", r.truth));
    }
    intro.push(match field {
        Some(f) => format!("field drawn: {} x {} m", f.length_m, f.width_m),
        None => "field not drawn (give --field LENGTHxWIDTH or --config)".into(),
    });
    let summary = Table {
        caption: "one row per estimate (APE after alignment; flipped poses excluded)".into(),
        header: [
            "estimate",
            "pairs",
            "uncovered",
            "coverage %",
            "time offset s",
            "flips",
            "APE trans rmse m",
            "APE trans max m",
            "APE angle rmse deg",
            "RPE trans rmse m",
            "NEES mean (dof)",
        ]
        .map(String::from)
        .to_vec(),
        rows: reports
            .iter()
            .zip(names)
            .map(|(r, name)| {
                let offset = match &r.time_offset {
                    Some(o) => format!("{:+.4} ± {:.4}", r.time_offset_s, o.std_s),
                    None => format!("{:+.4}", r.time_offset_s),
                };
                vec![
                    name.clone(),
                    r.pairs.to_string(),
                    r.uncovered.to_string(),
                    format!("{:.1}", 100.0 * r.coverage),
                    offset,
                    r.flips.as_ref().map_or("-".into(), |f| f.count.to_string()),
                    cell(r.ape.get("trans_part"), |s| s.rmse),
                    cell(r.ape.get("trans_part"), |s| s.max),
                    cell(r.ape.get("angle_deg"), |s| s.rmse),
                    cell(r.rpe.get("trans_part"), |s| s.rmse),
                    r.nees.as_ref().map_or("-".into(), |n| {
                        format!(
                            "{:.3} ({}){}",
                            n.mean,
                            n.dof,
                            if n.consistent { "" } else { " inconsistent" }
                        )
                    }),
                ]
            })
            .collect(),
    };
    let mut sections = vec![Section {
        heading: "Summary".into(),
        paragraphs: vec![],
        tables: vec![summary],
        images: charts,
    }];
    for (r, name) in reports.iter().zip(names) {
        sections.push(estimate_section(r, name));
    }
    Page {
        title: "skytrack compare".into(),
        intro,
        sections,
    }
}

/// Every statistic of one estimate, as the stdout table.
fn estimate_section(r: &Report, name: &str) -> Section {
    let mut paragraphs = vec![format!("source: {}", r.estimate)];
    if let Some(a) = &r.alignment {
        paragraphs.push(format!(
            "alignment {:?} (truth_from_estimate): t [{:.4}, {:.4}, {:.4}] m, yaw {:.3} deg, scale {:.6}",
            r.align,
            a.translation[0],
            a.translation[1],
            a.translation[2],
            a.yaw_deg(),
            a.scale
        ));
    }
    if let Some(f) = &r.flips {
        let fit = f.trans_part_to_mirror.map_or(String::new(), |s| {
            format!(", {:.4} m RMSE to the mirrored truth", s.rmse)
        });
        paragraphs.push(format!(
            "flipped (mirrored about the field centre, excluded from the statistics): {}{fit}",
            f.count
        ));
    }
    if let Some(n) = &r.nees {
        paragraphs.push(format!(
            "NEES over x, y{} ({} dof, {} pairs with a covariance{}): mean {:.3}, consistent when in [{:.3}, {:.3}]: {}; median {:.3}; {:.1} % under the chi-square 95 % bound {:.3}",
            if n.dof == 3 { ", yaw" } else { "" },
            n.dof,
            n.n,
            if n.skipped > 0 {
                format!(", {} skipped: not positive definite", n.skipped)
            } else {
                String::new()
            },
            n.mean,
            n.mean_interval_95[0],
            n.mean_interval_95[1],
            if n.consistent { "yes" } else { "no" },
            n.median,
            100.0 * n.within_95,
            n.chi2_95
        ));
    }
    let mut rows = Vec::new();
    for (metric, table) in [("APE", &r.ape), ("RPE", &r.rpe)] {
        for (relation, s) in table {
            rows.push(vec![
                metric.to_owned(),
                (*relation).to_owned(),
                format!("{:.6}", s.rmse),
                format!("{:.6}", s.mean),
                format!("{:.6}", s.median),
                format!("{:.6}", s.std),
                format!("{:.6}", s.min),
                format!("{:.6}", s.max),
                s.n.to_string(),
            ]);
        }
    }
    Section {
        heading: name.to_owned(),
        paragraphs,
        tables: vec![Table {
            caption: String::new(),
            header: [
                "metric", "relation", "rmse", "mean", "median", "std", "min", "max", "n",
            ]
            .map(String::from)
            .to_vec(),
            rows,
        }],
        images: vec![],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_break_the_line() {
        let e = Errors {
            stamps: vec![10.0, 10.1, 10.2, 11.0, 11.1],
            values: vec![1.0, 2.0, 3.0, 4.0, 5.0],
        };
        let p = over_time_points(&e, 10.0);
        assert_eq!(p.len(), 6);
        assert!(p[3][0].is_nan());
        assert!((p[4][0] - 1.0).abs() < 1e-12 && p[4][1] == 4.0);
    }

    /// A circle walked by the truth, the estimate 2 cm off in x, APE only: every APE chart is
    /// written and shown, the RPE chart (nothing to draw) neither written nor shown.
    #[test]
    fn charts_without_data_are_left_out_of_the_page() {
        use crate::compare::{Metric, Options, compare};
        use crate::trajectory::Trajectory;
        let (mut truth, mut estimate) = (Trajectory::new("truth"), Trajectory::new("est"));
        for k in 0..60 {
            let a = f64::from(k) * 0.1;
            let p = nalgebra::Isometry3::translation(a.cos(), a.sin(), 0.5);
            truth.push(f64::from(k) * 0.05, p);
            let off = nalgebra::Isometry3::translation(0.02, 0.0, 0.0) * p;
            estimate.push(f64::from(k) * 0.05, off);
        }
        let options = Options {
            metric: Metric::Ape,
            ..Options::default()
        };
        let report = compare(&truth, &estimate, &options).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let field = FieldLines {
            length_m: 9.0,
            width_m: 6.0,
        };
        let written = write_report(dir.path(), &[report], Some(field), &["intro".into()]).unwrap();
        let html = std::fs::read_to_string(dir.path().join(files::INDEX)).unwrap();
        for f in [
            files::TRAJECTORIES,
            files::APE_TRANS_OVER_TIME,
            files::APE_TRANS_BARS,
        ] {
            assert!(dir.path().join(f).exists() && html.contains(f), "{f}");
            assert!(written.contains(&dir.path().join(f)), "{f}");
        }
        assert!(!dir.path().join(files::RPE_TRANS_OVER_TIME).exists());
        assert!(!html.contains(files::RPE_TRANS_OVER_TIME));
        assert!(html.contains("0.020000"), "the 2 cm error: {html}");
    }

    #[test]
    fn short_names() {
        assert_eq!(short_name("out.mcap:/tf:field.robot_3"), "robot_3");
        assert_eq!(
            short_name("a:b/out.mcap:/tf:field.tag36h11:7"),
            "tag36h11:7"
        );
        assert_eq!(short_name("est:/robot_4/pose"), "/robot_4/pose");
        assert_eq!(short_name("dir/est.tum"), "est.tum");
    }
}
