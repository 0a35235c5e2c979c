//! Validate a pipeline and print what each profile would run, without any real task kinds:
//! `cargo run --release -p pipeline --example check -- pipeline.yaml [profile]`.

use std::path::{Path, PathBuf};

use pipeline::{InputArtifact, RunContext, TaskError, TaskKind, TaskRunner, TaskSpec};

/// Fingerprints only; running is refused (this example plans, it does not run).
struct PlanOnly;

impl TaskRunner for PlanOnly {
    fn code_fingerprint(&self, _kind: TaskKind) -> String {
        "plan-only".into()
    }
    fn run(
        &self,
        task: &TaskSpec,
        _: &[InputArtifact],
        _: &Path,
        _: &RunContext,
    ) -> Result<(), TaskError> {
        Err(format!("{}: this example does not run tasks", task.name).into())
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = PathBuf::from(args.next().unwrap_or_else(|| "pipeline.yaml".into()));
    let profile = args.next();
    let mut out = std::io::stdout();
    let code = pipeline::cli::check(&path, &mut out)
        .and_then(|_| {
            pipeline::cli::plan(
                &path,
                profile.as_deref(),
                &[],
                &PlanOnly,
                false,
                &mut std::io::stdout(),
            )
        })
        .unwrap_or_else(|e| {
            eprintln!("{e}");
            if e.is_bad_input() {
                2
            } else {
                1
            }
        });
    std::process::exit(code);
}
