//! `skytrack compare`: scores estimates against a truth (APE/RPE with evo's meaning and more);
//! the work is in `skytrack-compare`, this is argument parsing and output.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use skytrack_compare::{
    AlignMode, Association, DeltaUnit, FailIf, FlipOptions, Metric, Options, PoseRelation,
    RpeOptions, Source,
};
use skytrack_plots::FieldLines;

#[derive(Clone, Copy, ValueEnum)]
enum MetricArg {
    Ape,
    Rpe,
    Both,
}

#[derive(Clone, Copy, ValueEnum)]
enum AlignArg {
    Se3,
    Sim3,
    Se2,
}

#[derive(Clone, Copy, ValueEnum)]
enum AssociationArg {
    /// evo's nearest stamp within --t-max-diff (reproduces evo's numbers).
    Evo,
    /// The truth interpolated at each estimate stamp, never across --max-gap.
    Interpolate,
}

#[derive(Clone, Copy, ValueEnum)]
enum PlaneArg {
    Xy,
}

#[derive(Clone, Copy, ValueEnum)]
enum DeltaUnitArg {
    /// Frames.
    F,
    /// Metres travelled.
    M,
    /// Degrees turned.
    D,
    /// Radians turned.
    R,
}

#[derive(Args)]
pub struct CompareArgs {
    /// Ground truth: a TUM file, BAG:TOPIC (PoseStamped, PoseWithCovarianceStamped, Odometry,
    /// TransformStamped, PointStamped) or BAG:/tf:PARENT.CHILD (e.g. out.mcap:/tf:field.robot_1).
    /// A BallArray topic (skytrack's out.mcap:/balls) scores balls instead (--ball-* options).
    #[arg(long)]
    truth: String,
    /// Estimate(s), same forms as --truth; several give one table.
    #[arg(long, required = true)]
    estimate: Vec<String>,
    #[arg(long, value_enum, default_value = "both")]
    metric: MetricArg,
    /// trans_part, angle_deg, angle_rad, rot_part, full, point_distance, yaw_deg (repeatable;
    /// default trans_part and angle_deg, trans_part alone for position-only sources).
    #[arg(long)]
    pose_relation: Vec<String>,
    /// Align the estimate: se3 (Umeyama, the default value), sim3, or se2 (yaw + x/y).
    #[arg(long, value_enum, num_args = 0..=1, default_missing_value = "se3")]
    align: Option<AlignArg>,
    /// Correct the scale (with --align: Sim(3); alone: scale only, as evo).
    #[arg(long)]
    correct_scale: bool,
    /// Move the estimate's first pose onto the truth's.
    #[arg(long, conflicts_with = "align")]
    align_origin: bool,
    /// Fit the alignment to the first N pairs only.
    #[arg(long)]
    n_to_align: Option<usize>,
    #[arg(long, value_enum, default_value = "interpolate")]
    association: AssociationArg,
    /// evo association: the largest stamp difference paired, seconds.
    #[arg(long, default_value_t = 0.01)]
    t_max_diff: f64,
    /// Interpolation: the longest truth gap interpolated across, seconds.
    #[arg(long, default_value_t = 0.1)]
    max_gap: f64,
    /// Added to the estimate's stamps, seconds.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    t_offset: f64,
    /// Find the time offset from the data (replaces --t-offset).
    #[arg(long)]
    estimate_offset: bool,
    /// --estimate-offset searches within ± this many seconds.
    #[arg(long, default_value_t = 0.5)]
    max_offset: f64,
    /// Project both onto the ground after alignment (z dropped, yaw kept), as evo.
    #[arg(long, value_enum)]
    project_to_plane: Option<PlaneArg>,
    /// RPE: distance between the poses of a pair.
    #[arg(long, default_value_t = 1.0)]
    delta: f64,
    #[arg(long, value_enum, default_value = "f")]
    delta_unit: DeltaUnitArg,
    /// RPE with --all-pairs (m, d, r): how far from --delta a pair may be, relative to it
    /// (0.1: 10 %).
    #[arg(long, default_value_t = 0.1)]
    delta_tol: f64,
    /// RPE: every pose starts a pair (overlapping pairs).
    #[arg(long)]
    all_pairs: bool,
    /// RPE: pairs chosen on the truth's path instead of the estimate's.
    #[arg(long)]
    pairs_from_reference: bool,
    /// Do not detect poses mirrored about the field centre (always off with --association evo).
    #[arg(long)]
    no_flips: bool,
    /// A fixed transform added to every bag's TF tree, PARENT.CHILD=X,Y,YAW_DEG or
    /// PARENT.CHILD=X,Y,Z,ROLL_DEG,PITCH_DEG,YAW_DEG (e.g. field.map=0.4,-0.3,8); a BAG:TOPIC
    /// pose in CHILD is moved into PARENT (repeatable).
    #[arg(long, allow_hyphen_values = true)]
    fixed_tf: Vec<String>,
    #[command(flatten)]
    balls: crate::compare_balls_cmd::BallArgs,
    /// Write the results as JSON here (one object; a list for several estimates).
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write the scored pairs as TUM files here: <n>_truth.tum (the truth at the estimate's
    /// stamps) and <n>_estimate.tum (after alignment), n counting the estimates from 0.
    #[arg(long)]
    export_tum: Option<PathBuf>,
    /// Exit non-zero when a threshold is broken, e.g. 'ape.trans_part.rmse > 0.10' (repeatable).
    #[arg(long)]
    fail_if: Vec<String>,
    /// Write charts (trajectories over the field coloured by error, error over time, histogram,
    /// RMSE per estimate) and DIR/index.html with the tables.
    #[arg(long)]
    report: Option<PathBuf>,
    /// The field drawn in --report's map, LENGTHxWIDTH in metres (e.g. 9x6, 5.48x3.94).
    #[arg(long, conflicts_with = "config")]
    field: Option<FieldLines>,
    /// A skytrack config whose `field:` --report draws.
    #[arg(long)]
    config: Option<PathBuf>,
}

pub fn run(args: CompareArgs) -> Result<()> {
    let thresholds = args
        .fail_if
        .iter()
        .map(|t| FailIf::parse(t))
        .collect::<Result<Vec<_>, _>>()?;
    let fixed = skytrack_compare::FixedTf::parse_all(&args.fixed_tf)?;
    if crate::compare_balls_cmd::is_ball_truth(&args.truth)? {
        let outputs = crate::compare_balls_cmd::Outputs {
            json: args.json.as_deref(),
            report: args.report.as_deref(),
            field: report_field(args.field, args.config.as_deref())?,
            t_offset: args.t_offset,
        };
        return crate::compare_balls_cmd::run(
            &args.truth,
            &args.estimate,
            &fixed,
            &args.balls,
            &outputs,
            &thresholds,
        );
    }
    let truth = Source::parse(&args.truth)?.read_with(&args.truth, &fixed)?;
    let align = match (args.align, args.correct_scale, args.align_origin) {
        (_, _, true) => AlignMode::Origin,
        (Some(AlignArg::Se3), true, _) | (Some(AlignArg::Sim3), _, _) => AlignMode::Sim3,
        (Some(AlignArg::Se3), false, _) => AlignMode::Se3,
        (Some(AlignArg::Se2), true, _) => bail!("--align se2 has no scale: drop --correct-scale"),
        (Some(AlignArg::Se2), false, _) => AlignMode::Se2,
        (None, true, _) => AlignMode::Scale,
        (None, false, _) => AlignMode::None,
    };
    let association = match args.association {
        AssociationArg::Evo => Association::Evo {
            t_max_diff: args.t_max_diff,
        },
        AssociationArg::Interpolate => Association::Interpolate {
            max_gap: args.max_gap,
        },
    };
    let mut reports = Vec::new();
    for src in &args.estimate {
        let estimate = Source::parse(src)?.read_with(src, &fixed)?;
        let relations = if args.pose_relation.is_empty() {
            if truth.has_orientation && estimate.has_orientation {
                vec![PoseRelation::TransPart, PoseRelation::AngleDeg]
            } else {
                vec![PoseRelation::TransPart]
            }
        } else {
            args.pose_relation
                .iter()
                .map(|r| PoseRelation::parse(r))
                .collect::<Result<_, _>>()?
        };
        let options = Options {
            metric: match args.metric {
                MetricArg::Ape => Metric::Ape,
                MetricArg::Rpe => Metric::Rpe,
                MetricArg::Both => Metric::Both,
            },
            relations,
            align,
            n_to_align: args.n_to_align,
            association,
            t_offset: args.t_offset,
            estimate_offset: args.estimate_offset.then_some(args.max_offset),
            rpe: RpeOptions {
                delta: args.delta,
                unit: match args.delta_unit {
                    DeltaUnitArg::F => DeltaUnit::Frames,
                    DeltaUnitArg::M => DeltaUnit::Meters,
                    DeltaUnitArg::D => DeltaUnit::Degrees,
                    DeltaUnitArg::R => DeltaUnit::Radians,
                },
                tol: args.delta_tol,
                all_pairs: args.all_pairs,
                pairs_from_reference: args.pairs_from_reference,
            },
            project_to_xy: matches!(args.project_to_plane, Some(PlaneArg::Xy)),
            flips: (!args.no_flips && matches!(args.association, AssociationArg::Interpolate))
                .then(FlipOptions::default),
        };
        let report = skytrack_compare::compare(&truth, &estimate, &options)
            .with_context(|| format!("comparing {src} with {}", args.truth))?;
        reports.push(report);
    }
    print!("{}", skytrack_compare::format_table(&reports));
    if let Some(path) = &args.json {
        let text = if reports.len() == 1 {
            serde_json::to_string_pretty(&reports[0])
        } else {
            serde_json::to_string_pretty(&reports)
        }
        .context("cannot serialize the results")?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(dir) = &args.export_tum {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        for (k, r) in reports.iter().enumerate() {
            for (which, traj) in [("truth", &r.paired.0), ("estimate", &r.paired.1)] {
                let path = dir.join(format!("{k}_{which}.tum"));
                std::fs::write(&path, skytrack_compare::tum::format_tum(traj))
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
        }
    }
    if let Some(dir) = &args.report {
        let field = report_field(args.field, args.config.as_deref())?;
        let intro = [command_line()];
        let written = skytrack_compare::write_report(dir, &reports, field, &intro)
            .with_context(|| format!("writing the report into {}", dir.display()))?;
        eprintln!(
            "wrote {} files into {} (open {})",
            written.len(),
            dir.display(),
            dir.join(skytrack_compare::html_report::files::INDEX)
                .display()
        );
    }
    let mut broken = Vec::new();
    for r in &reports {
        for t in &thresholds {
            if t.check(r)? {
                broken.push(format!("{}: {}", r.estimate, t.text));
            }
        }
    }
    if !broken.is_empty() {
        bail!("threshold broken: {}", broken.join("; "));
    }
    Ok(())
}

/// The field `--report` draws: `--field`, else the `field:` of `--config`, else none.
pub(crate) fn report_field(
    field: Option<FieldLines>,
    config: Option<&std::path::Path>,
) -> Result<Option<FieldLines>> {
    Ok(match (field, config) {
        (Some(f), _) => Some(f),
        (None, Some(path)) => {
            let c = skytrack_config::Config::load(path)?;
            Some(FieldLines {
                length_m: c.field.length,
                width_m: c.field.width,
            })
        }
        (None, None) => None,
    })
}

/// `command: skytrack compare ...`, the first line of a report page.
pub(crate) fn command_line() -> String {
    let command: Vec<String> = std::env::args().collect();
    format!("command: {}", command.join(" "))
}
