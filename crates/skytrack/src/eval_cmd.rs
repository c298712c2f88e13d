use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

#[derive(Args)]
pub struct EvalArgs {
    /// Output bag of `skytrack replay` (or any bag with estimates, /ground_truth/tf and
    /// /ground_truth/visibility).
    #[arg(long)]
    input: PathBuf,
    /// TFMessage topic holding the estimates.
    #[arg(long, default_value = "/tf")]
    estimate_topic: String,
    /// Also write every per-object record and false report as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

pub fn run(args: EvalArgs) -> Result<()> {
    let options = skytrack_eval::EvalOptions {
        estimate_topic: args.estimate_topic,
        ..Default::default()
    };
    let evaluation = skytrack_eval::evaluate_bag(&args.input, &options)?;
    print!(
        "{}",
        skytrack_eval::report::summary(&args.input.display().to_string(), &evaluation, 20)
    );
    if let Some(path) = &args.json {
        let text =
            serde_json::to_string_pretty(&evaluation).context("cannot serialize the evaluation")?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
