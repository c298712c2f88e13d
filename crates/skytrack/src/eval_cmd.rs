use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

#[derive(Args)]
pub struct EvalArgs {
    /// Output bag of `skytrack replay` (or any bag with estimates, /ground_truth/tf and
    /// /ground_truth/visibility).
    #[arg(long, required_unless_present = "truth", conflicts_with_all = ["truth", "estimate"])]
    input: Option<PathBuf>,
    /// Hand-measured positions (POSITIONS.yaml: object, position, yaw_deg, from, to per entry)
    /// to score the estimates of `--estimate` against, instead of a bag's ground truth.
    #[arg(long, requires = "estimate")]
    truth: Option<PathBuf>,
    /// Bag with the estimates to score against `--truth` (e.g. a recording of /tf and
    /// /tf_static, or `skytrack replay`'s output).
    #[arg(long, requires = "truth")]
    estimate: Option<PathBuf>,
    /// TFMessage topic holding the estimates.
    #[arg(long, default_value = "/tf")]
    estimate_topic: String,
    /// Also write every per-object record and false report (with `--truth`: every position's
    /// numbers and the overall ones) as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// With --truth: write charts (the field with each measured spot and its mean detection,
    /// the error per position, their histogram) and DIR/index.html with the tables.
    #[arg(long, requires = "truth")]
    report: Option<PathBuf>,
    /// The field drawn in --report's map, LENGTHxWIDTH in metres (e.g. 9x6, 5.48x3.94).
    #[arg(long, conflicts_with = "config")]
    field: Option<skytrack_plots::FieldLines>,
    /// A skytrack config whose `field:` --report draws.
    #[arg(long)]
    config: Option<PathBuf>,
}

pub fn run(args: EvalArgs) -> Result<()> {
    if let (Some(truth), Some(estimate)) = (&args.truth, &args.estimate) {
        let evaluation =
            skytrack_eval::evaluate_positions_files(truth, estimate, &args.estimate_topic)?;
        let title = format!(
            "positions of {} against {} on {}:",
            truth.display(),
            estimate.display(),
            args.estimate_topic
        );
        print!("{}", skytrack_eval::positions::table(&title, &evaluation));
        write_json(
            args.json.as_deref(),
            serde_json::to_string_pretty(&evaluation),
        )?;
        if let Some(dir) = &args.report {
            let field = crate::compare_cmd::report_field(args.field, args.config.as_deref())?;
            let intro = [title];
            let written = skytrack_eval::write_positions_report(dir, &evaluation, field, &intro)
                .with_context(|| format!("writing the report into {}", dir.display()))?;
            eprintln!(
                "wrote {} files into {} (open {})",
                written.len(),
                dir.display(),
                dir.join(skytrack_eval::positions_report::files::INDEX)
                    .display()
            );
        }
        return Ok(());
    }
    let Some(input) = &args.input else {
        anyhow::bail!("give --input BAG, or --truth POSITIONS.yaml --estimate BAG");
    };
    let options = skytrack_eval::EvalOptions {
        estimate_topic: args.estimate_topic,
        ..Default::default()
    };
    let evaluation = skytrack_eval::evaluate_bag(input, &options)?;
    print!(
        "{}",
        skytrack_eval::report::summary(&input.display().to_string(), &evaluation, 20)
    );
    write_json(
        args.json.as_deref(),
        serde_json::to_string_pretty(&evaluation),
    )
}

fn write_json(path: Option<&std::path::Path>, text: serde_json::Result<String>) -> Result<()> {
    if let Some(path) = path {
        let text = text.context("cannot serialize the evaluation")?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
