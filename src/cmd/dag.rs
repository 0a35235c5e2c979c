//! `jamflow dag --dot [-o FILE]`: the task DAG as Graphviz, nodes coloured by cache state.

use std::path::PathBuf;

use anyhow::Context;

use super::run::{pipeline_error, PipelineArg};
use super::BadInput;

/// Arguments of `jamflow dag`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub pipeline: PipelineArg,
    /// Write Graphviz dot (the only format).
    #[arg(long)]
    pub dot: bool,
    /// Profile (default: the file's default profile).
    #[arg(long)]
    pub profile: Option<String>,
    /// Only what these targets need (repeatable).
    #[arg(long = "target")]
    pub targets: Vec<String>,
    /// Output file (default: stdout).
    #[arg(short = 'o', long = "output")]
    pub output: Option<PathBuf>,
}

/// Run the command.
pub fn run(a: Args) -> anyhow::Result<i32> {
    if !a.dot {
        return Err(anyhow::Error::new(BadInput(
            "dag: give --dot (Graphviz is the only output format)".into(),
        )));
    }
    let path = a.pipeline.path()?;
    let mut buf = Vec::new();
    let code = pipeline::cli::dag(
        path,
        a.profile.as_deref(),
        &a.targets,
        Some(&crate::tasks::Runner as &dyn pipeline::TaskRunner),
        &mut buf,
    )
    .map_err(pipeline_error)?;
    match &a.output {
        Some(o) => std::fs::write(o, &buf).with_context(|| format!("writing {}", o.display()))?,
        None => std::io::Write::write_all(&mut std::io::stdout(), &buf)?,
    }
    Ok(code)
}
