//! `jamflow run [--profile P] [-j N] [--target NAME]... [--dry-run]`: run the pipeline of
//! `pipeline.yaml` (the quick profile by default) with the real task runner, filling the cache
//! and publishing figures to `reports/figures/` and tables to `reports/data/`.
//!
//! Exit codes: 0 every needed task succeeded (or was cached), 1 some task failed (the summary
//! lists each failure; independent tasks still ran) or the file system filled up (the run
//! stops starting tasks and names the path), 2 bad input (the YAML, an unknown target), 3 the
//! `--stop-after` time budget left tasks unstarted, 130 / 143 stopped by SIGINT (Ctrl-C) /
//! SIGTERM (running tasks end, their staging directories are removed). An interrupted,
//! budget-stopped or disk-full run resumes from the cache: rerun the same command.

use std::path::{Path, PathBuf};

use super::BadInput;

/// Where the pipeline is.
#[derive(clap::Args, Clone)]
pub struct PipelineArg {
    /// The pipeline file (its directory is the root of the cache and report paths).
    #[arg(long, default_value = "pipeline.yaml")]
    pub pipeline: PathBuf,
}

impl PipelineArg {
    /// The pipeline path, checked to exist (a missing file is bad input).
    pub fn path(&self) -> anyhow::Result<&Path> {
        if !self.pipeline.is_file() {
            let what = if self.pipeline.exists() {
                "is not a regular file: expected a pipeline file"
            } else {
                "no such pipeline file"
            };
            return Err(anyhow::Error::new(BadInput(format!(
                "{}: {what}",
                self.pipeline.display()
            ))));
        }
        Ok(&self.pipeline)
    }
}

/// A pipeline error as an `anyhow` error, marked [`BadInput`] when it is (exit code 2).
pub fn pipeline_error(e: pipeline::Error) -> anyhow::Error {
    if e.is_bad_input() {
        anyhow::Error::new(BadInput(e.to_string()))
    } else {
        anyhow::Error::new(e)
    }
}

/// The exit codes, for `jamflow run --help`.
const EXIT_CODES: &str = "Exit codes: 0 done; 1 a task failed, or the file system filled up (the run stops and names the path); \
2 bad input; 3 the --stop-after budget left tasks; 130 Ctrl-C (SIGINT), 143 SIGTERM: running tasks stop and their staging \
directories are removed. In every case rerunning the same command resumes from the cache.";

/// Arguments of `jamflow run`.
#[derive(clap::Args)]
#[command(after_help = EXIT_CODES)]
pub struct Args {
    #[command(flatten)]
    pub pipeline: PipelineArg,
    /// Profile of pipeline.yaml (default: its `default_profile`, `quick`).
    #[arg(long)]
    pub profile: Option<String>,
    /// Cores to use (0: all; at most 1024, `pipeline::cli::MAX_JOBS`).
    #[arg(short = 'j', long = "jobs", default_value_t = 0)]
    pub jobs: usize,
    /// Run only what this figure id, study, `tables` or task name needs (repeatable).
    #[arg(long = "target")]
    pub targets: Vec<String>,
    /// List what would run and why, without running.
    #[arg(long)]
    pub dry_run: bool,
    /// No progress display.
    #[arg(long)]
    pub quiet: bool,
    /// Time budget, e.g. `2h`, `90m`, `1h 30m`: after it no new task starts (running ones
    /// finish and are cached) and the run exits with code 3; the same command resumes.
    #[arg(long, value_parser = humantime::parse_duration)]
    pub stop_after: Option<std::time::Duration>,
}

/// Run the command.
pub fn run(a: Args) -> anyhow::Result<i32> {
    let path = a.pipeline.path()?;
    if a.jobs > pipeline::cli::MAX_JOBS {
        return Err(anyhow::Error::new(BadInput(format!(
            "-j/--jobs {}: expected 0 (all cores) to {}",
            a.jobs,
            pipeline::cli::MAX_JOBS
        ))));
    }
    let opts = pipeline::ExecOptions {
        jobs: a.jobs,
        targets: a.targets.clone(),
        progress: if a.quiet {
            pipeline::ProgressMode::Never
        } else {
            pipeline::ProgressMode::Auto
        },
        stop_after: a.stop_after,
        stop_on_signal: true,
        ..Default::default()
    };
    let mut out = std::io::stdout();
    pipeline::cli::run(
        path,
        a.profile.as_deref(),
        &crate::tasks::Runner,
        &opts,
        a.dry_run,
        &mut out,
    )
    .map_err(pipeline_error)
}
