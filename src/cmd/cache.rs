//! `jamflow cache verify [--fix]` (re-hash every entry; exit 1 if any is damaged, `--fix`
//! removes them so they rerun) and `jamflow cache gc [--dry-run]` (remove entries no
//! profile's plan references).

use super::run::{pipeline_error, PipelineArg};

/// Arguments of `jamflow cache`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub action: Action,
}

/// What to do with the cache.
#[derive(clap::Subcommand)]
pub enum Action {
    /// Re-hash every entry and report damaged ones.
    Verify {
        #[command(flatten)]
        pipeline: PipelineArg,
        /// Remove damaged entries (they rerun next time).
        #[arg(long)]
        fix: bool,
    },
    /// Remove entries that no profile's plan references.
    Gc {
        #[command(flatten)]
        pipeline: PipelineArg,
        /// Only say what would be removed.
        #[arg(long)]
        dry_run: bool,
    },
}

/// Run the command.
pub fn run(a: Args) -> anyhow::Result<i32> {
    let mut out = std::io::stdout();
    match a.action {
        Action::Verify { pipeline, fix } => {
            pipeline::cli::cache_verify(pipeline.path()?, fix, &mut out).map_err(pipeline_error)
        }
        Action::Gc { pipeline, dry_run } => {
            pipeline::cli::cache_gc(pipeline.path()?, &crate::tasks::Runner, dry_run, &mut out)
                .map_err(pipeline_error)
        }
    }
}
