//! `jamflow check`: validate `pipeline.yaml` and its studies in every profile without running.
//! Every problem is reported at once as `file:line:column: what was expected`; exit 2 when
//! there is any, 0 otherwise.

use super::run::{pipeline_error, PipelineArg};

/// Arguments of `jamflow check`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub pipeline: PipelineArg,
}

/// Run the command.
pub fn run(a: Args) -> anyhow::Result<i32> {
    let path = a.pipeline.path()?;
    pipeline::cli::check(path, &mut std::io::stdout()).map_err(pipeline_error)
}
