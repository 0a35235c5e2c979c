//! `jamflow plan [--profile P] [--target NAME]... [--all]`: every needed task, cached or to
//! run, and why it would run (new; parameters changed; upstream output changed; code changed,
//! with old and new values). Exit 0, or 2 on bad input.

use super::run::{pipeline_error, PipelineArg};

/// Arguments of `jamflow plan`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub pipeline: PipelineArg,
    /// Profile (default: the file's default profile).
    #[arg(long)]
    pub profile: Option<String>,
    /// Only what these targets need (repeatable).
    #[arg(long = "target")]
    pub targets: Vec<String>,
    /// List cached tasks one by one too.
    #[arg(long)]
    pub all: bool,
}

/// Run the command.
pub fn run(a: Args) -> anyhow::Result<i32> {
    let path = a.pipeline.path()?;
    pipeline::cli::plan(
        path,
        a.profile.as_deref(),
        &a.targets,
        &crate::tasks::Runner,
        a.all,
        &mut std::io::stdout(),
    )
    .map_err(pipeline_error)
}
