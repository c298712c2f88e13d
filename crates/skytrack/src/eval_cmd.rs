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
        return write_json(
            args.json.as_deref(),
            serde_json::to_string_pretty(&evaluation),
        );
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
