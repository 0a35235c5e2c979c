//! `jamflow export --format csv|parquet DIR`: copy the data release (`reports/data/`, from the
//! last `jamflow run`) into DIR in one format, with the data dictionary `README.md`.

use std::path::PathBuf;

use super::run::{pipeline_error, PipelineArg};
use super::BadInput;

/// Arguments of `jamflow export`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub pipeline: PipelineArg,
    /// csv or parquet.
    #[arg(long)]
    pub format: String,
    /// Destination directory (created if needed).
    pub dir: PathBuf,
}

/// Run the command.
pub fn run(a: Args) -> anyhow::Result<i32> {
    let format: report::Format = a
        .format
        .parse()
        .map_err(|e: String| anyhow::Error::new(BadInput(format!("--format: {e}"))))?;
    let plan = pipeline::load(a.pipeline.path()?, None).map_err(pipeline_error)?;
    let src = plan.reports_dir.join("data");
    let tables = report::release::read_release(&src)?;
    if tables.is_empty() {
        return Err(anyhow::Error::new(BadInput(format!(
            "{}: no tables; run `jamflow run` first",
            src.display()
        ))));
    }
    std::fs::create_dir_all(&a.dir)?;
    let written = report::release::export(&tables, &a.dir, format)?;
    for p in &written {
        println!("{}", p.display());
    }
    Ok(0)
}
