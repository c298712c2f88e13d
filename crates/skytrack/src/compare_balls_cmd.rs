//! `skytrack compare` with a BallArray truth (skytrack's `/balls`): scores a robot's ball
//! estimates; the work is in `skytrack_compare::balls`, this is arguments and output.

use std::path::Path;

use anyhow::{Context, Result, bail};
use clap::Args;
use skytrack_compare::balls::{BallOptions, BallReport, compare_balls, format_ball_table};
use skytrack_compare::{FailIf, FixedTf, Source};

/// The options that only ball scoring reads.
#[derive(Args)]
pub struct BallArgs {
    /// Balls: the robot's frame in the truth bag's TF (`field -> FRAME`, e.g. robot_3), for the
    /// distance bins; without it, the estimate's own frame when it moves against field.
    #[arg(long)]
    pub robot_frame: Option<String>,
    /// Balls: largest x/y distance (m) of an estimate ball from its truth ball.
    #[arg(long, default_value_t = 0.5)]
    pub ball_gate: f64,
    /// Balls: upper edges of the distance bins (m), comma-separated; a last bin holds the rest.
    #[arg(long, value_delimiter = ',', default_values_t = [1.0, 2.0, 3.0, 4.5])]
    pub ball_bins: Vec<f64>,
    /// Balls: largest stamp difference (s) between an estimate message and its truth message.
    #[arg(long, default_value_t = 0.05)]
    pub ball_t_max_diff: f64,
}

/// Where the results go besides stdout, and the shared `--t-offset`.
pub struct Outputs<'a> {
    /// `--json`.
    pub json: Option<&'a Path>,
    /// `--report DIR`.
    pub report: Option<&'a Path>,
    /// The field the report draws.
    pub field: Option<skytrack_plots::FieldLines>,
    /// `--t-offset`: added to the estimate's stamps.
    pub t_offset: f64,
}

/// Whether `truth` is a BallArray topic: then `skytrack compare` scores balls.
pub fn is_ball_truth(truth: &str) -> Result<bool> {
    let src = Source::parse(truth)?;
    Ok(skytrack_compare::balls::is_ball_truth(&src)?)
}

/// Scores every estimate against the ball truth, prints the table, writes `--json` (one object,
/// a list for several estimates) and `--report`, and fails on a broken threshold.
pub fn run(
    truth: &str,
    estimates: &[String],
    fixed: &[FixedTf],
    args: &BallArgs,
    outputs: &Outputs<'_>,
    thresholds: &[FailIf],
) -> Result<()> {
    let options = BallOptions {
        gate_m: args.ball_gate,
        t_max_diff: args.ball_t_max_diff,
        bins: args.ball_bins.clone(),
        robot_frame: args.robot_frame.clone(),
        t_offset: outputs.t_offset,
        ..BallOptions::default()
    };
    let truth_src = Source::parse(truth)?;
    let mut reports: Vec<BallReport> = Vec::new();
    for src in estimates {
        let est = Source::parse(src)?;
        let report = compare_balls(&truth_src, truth, &est, src, fixed, &options)
            .with_context(|| format!("scoring the balls of {src} against {truth}"))?;
        reports.push(report);
    }
    print!("{}", format_ball_table(&reports));
    if let Some(path) = outputs.json {
        let text = if reports.len() == 1 {
            serde_json::to_string_pretty(&reports[0])
        } else {
            serde_json::to_string_pretty(&reports)
        }
        .context("cannot serialize the results")?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(dir) = outputs.report {
        let intro = [crate::compare_cmd::command_line()];
        let written = skytrack_compare::write_ball_report(dir, &reports, outputs.field, &intro)
            .with_context(|| format!("writing the report into {}", dir.display()))?;
        eprintln!(
            "wrote {} files into {} (open {})",
            written.len(),
            dir.display(),
            dir.join(skytrack_compare::html_report::ball_files::INDEX)
                .display()
        );
    }
    let mut broken = Vec::new();
    for r in &reports {
        for t in thresholds {
            if t.check_value(r, &r.estimate)? {
                broken.push(format!("{}: {}", r.estimate, t.text));
            }
        }
    }
    if !broken.is_empty() {
        bail!("threshold broken: {}", broken.join("; "));
    }
    Ok(())
}
