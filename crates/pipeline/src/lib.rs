//! The study orchestrator: `pipeline.yaml` and `studies/*.yaml` become a validated plan, a
//! petgraph DAG of tasks, run in parallel with a content-hash cache that reruns only what a
//! parameter or code change invalidates.
//!
//! Data flow:
//! ```text
//! pipeline.yaml + studies/*.yaml --spec::parse_file--> PipelineSpec, StudySpec  (syntax, types)
//!   --resolve::resolve--> Resolved (defaults and profile merged, every value validated)
//!   --Plan::expand--> Plan (tasks, DAG, targets)
//!   --Plan::explain(cache, runner)--> what would run and why
//!   --exec::execute(plan, runner, options)--> Summary, cache/ filled, reports/ published
//! ```
//! The crate knows task kinds ([`TaskKind`]) and their parameters, never what they compute:
//! the binary implements [`TaskRunner`]. The cache's layout and key are specified in
//! [`cache`]. Glue for the subcommands is in [`cli`].
//!
//! # Example
//! ```
//! use pipeline::{execute, ExecOptions, ProgressMode, TaskKind, TaskRunner, TaskSpec, InputArtifact, RunContext, TaskError};
//! use std::path::Path;
//!
//! struct Echo;
//! impl TaskRunner for Echo {
//!     fn code_fingerprint(&self, _kind: TaskKind) -> String { "v1".into() }
//!     fn run(&self, task: &TaskSpec, inputs: &[InputArtifact], out: &Path, _ctx: &RunContext) -> Result<(), TaskError> {
//!         std::fs::write(out.join("out.txt"), format!("{} from {} inputs", task.name, inputs.len()))?;
//!         Ok(())
//!     }
//! }
//!
//! let dir = tempfile::tempdir().unwrap();
//! let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/good");
//! let plan = pipeline::load(&root.join("pipeline.yaml"), Some("small")).unwrap();
//! let opts = ExecOptions { jobs: 2, progress: ProgressMode::Never, cache_dir: Some(dir.path().join("cache")),
//!                          reports_dir: Some(dir.path().join("reports")), ..Default::default() };
//! let first = execute(&plan, &Echo, &opts).unwrap();
//! assert_eq!(first.executed().len(), plan.tasks().len());
//! let second = execute(&plan, &Echo, &opts).unwrap();
//! assert!(second.executed().is_empty());
//! ```

pub mod cache;
pub mod canonical;
pub mod cli;
pub mod cputime;
pub mod dirs;
pub mod error;
pub mod estimate;
pub mod exec;
pub mod explain;
pub mod fingerprint;
pub mod interrupt;
pub mod plan;
pub mod resolve;
pub mod slurm;
pub mod slurm_inflight;
pub mod slurm_status;
pub mod spec;
pub mod study;
pub mod task;
pub mod yaml_loc;

use std::path::Path;

pub use cache::Cache;
pub use error::{Diagnostic, Diagnostics, Error, Result};
pub use exec::{execute, ExecOptions, Outcome, ProgressMode, Summary, TaskResult};
pub use explain::{Explanation, Reason, State};
pub use plan::Plan;
pub use task::{InputArtifact, RunContext, TaskError, TaskKind, TaskRunner, TaskSpec};

/// Load `pipeline.yaml` and its studies at `profile` (the file's default profile when `None`)
/// into a validated, expanded plan.
pub fn load(pipeline: &Path, profile: Option<&str>) -> Result<Plan> {
    Ok(Plan::expand(resolve::resolve(pipeline, profile)?))
}
