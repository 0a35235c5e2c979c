//! `jamflow slurm [--profile P] [--target NAME]... [--dry-run] [--per-task] [--partition X]
//! [--account Y] [--time-limit T] [--sbatch PATH] [--binary PATH] [-o DIR]`: submit the DAG of
//! `pipeline.yaml` to Slurm, one batch job per realization (or per task with `--per-task`)
//! that is not already complete in the cache, chained with `--dependency=afterok` like the
//! DAG. Each job runs `jamflow run --target ...` on the shared file system, so keys are
//! computed when the job starts, from the upstream outputs then in the cache. The design
//! (grouping, locking, the submission directory) is in `pipeline::slurm`'s module doc. Tasks
//! that earlier submissions of the same pipeline, profile and cache still have queued or
//! running (found beside the new submission directory and in `slurm/`) are not submitted
//! again; the new jobs that read them run after those jobs.
//! `jamflow slurm --status DIR` tells what became of the jobs of the submission in DIR
//! (`pipeline::slurm_status`).
//!
//! Exit codes: 0 submitted (or planned, with `--dry-run`), 1 sbatch failed or printed no job
//! id (what was submitted is recorded in the submission directory), 2 bad input (the YAML, an
//! unknown target, a malformed `--time-limit`, no sbatch). With `--status`: 0 every job done,
//! 1 some job failed, was cancelled or was never submitted, 3 jobs still queued or running.

use std::path::PathBuf;

use pipeline::slurm::{self, Granularity, JobCommand, Sbatch, SlurmError, SlurmOptions, Submitter};
use pipeline::slurm_inflight;

use super::run::PipelineArg;
use super::BadInput;

/// Arguments of `jamflow slurm`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub pipeline: PipelineArg,
    /// Profile of pipeline.yaml (default: its `default_profile`).
    #[arg(long)]
    pub profile: Option<String>,
    /// Submit only what this figure id, study, `tables` or task name needs (repeatable).
    #[arg(long = "target")]
    pub targets: Vec<String>,
    /// Write the job scripts and print the sbatch commands without submitting.
    #[arg(long)]
    pub dry_run: bool,
    /// One job per task instead of one per realization (plus one for aggregates, figures, tables).
    #[arg(long)]
    pub per_task: bool,
    /// Slurm partition of every job.
    #[arg(long)]
    pub partition: Option<String>,
    /// Slurm account charged.
    #[arg(long)]
    pub account: Option<String>,
    /// Time limit of every job, in a Slurm format (90, 4:00:00, 1-12:00:00).
    #[arg(long)]
    pub time_limit: Option<String>,
    /// The sbatch program (default: `sbatch` on PATH).
    #[arg(long)]
    pub sbatch: Option<PathBuf>,
    /// Jobs run this jamflow binary where it is (default: a copy of the running binary placed
    /// in the submission directory, so rebuilding while jobs wait changes nothing).
    #[arg(long)]
    pub binary: Option<PathBuf>,
    /// Submission directory for scripts, logs and the record (default: slurm/<UTC time>-<profile>
    /// beside pipeline.yaml; it must be on a file system the compute nodes see).
    #[arg(short = 'o', long = "out")]
    pub out: Option<PathBuf>,
    /// Submit nothing: show what became of the jobs of the submission in DIR (done, waiting,
    /// failed with the failures and the log path, cancelled), from the cache, squeue and the logs.
    #[arg(long, value_name = "DIR")]
    pub status: Option<PathBuf>,
}

fn slurm_error(e: SlurmError) -> anyhow::Error {
    if e.is_bad_input() {
        anyhow::Error::new(BadInput(e.to_string()))
    } else {
        anyhow::Error::new(e)
    }
}

/// Run the command.
pub fn run(a: Args) -> anyhow::Result<i32> {
    if let Some(dir) = &a.status {
        let s = pipeline::slurm_status::of_dir(dir, &crate::tasks::Runner).map_err(slurm_error)?;
        print!("{}", s.render());
        return Ok(s.exit_code());
    }
    let path = std::path::absolute(a.pipeline.path()?)?;
    let plan = pipeline::load(&path, a.profile.as_deref()).map_err(super::run::pipeline_error)?;
    let mut sbatch = if a.dry_run {
        None
    } else {
        Some(Sbatch::locate(a.sbatch.as_deref()).map_err(slurm_error)?)
    };
    let (program, copy_program) = match &a.binary {
        Some(b) if !b.is_file() => {
            return Err(anyhow::Error::new(BadInput(format!(
                "--binary {}: no such file",
                b.display()
            ))))
        }
        Some(b) => (std::path::absolute(b)?, false),
        None => (std::env::current_exe()?, true),
    };
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let out_dir = std::path::absolute(
        a.out.clone().unwrap_or_else(|| slurm::default_dir(&plan.root, &plan.profile, now)),
    )?;
    // Earlier submissions beside this one or in the default place: their queued tasks are not
    // submitted again (pipeline::slurm_inflight).
    let mut search = vec![plan.root.join("slurm")];
    search.extend(out_dir.parent().map(PathBuf::from));
    search.dedup();
    let squeue = sbatch
        .as_ref()
        .and_then(|s| s.program.parent().map(|d| d.join("squeue")))
        .filter(|p| p.is_file())
        .unwrap_or_else(|| PathBuf::from("squeue"));
    let earlier = slurm_inflight::in_flight(
        &search,
        &path,
        &plan.profile,
        &std::path::absolute(&plan.cache_dir)?,
        &squeue,
    );
    if let Some(w) = &earlier.warning {
        eprintln!("warning: {w}");
    }
    let opts = SlurmOptions {
        targets: a.targets.clone(),
        granularity: if a.per_task { Granularity::Task } else { Granularity::Realization },
        partition: a.partition.clone(),
        account: a.account.clone(),
        time_limit: a.time_limit.clone(),
        command: JobCommand { program, prefix: Vec::new() },
        copy_program,
        out_dir: out_dir.clone(),
        dry_run: a.dry_run,
        in_flight: earlier.tasks,
    };
    let rec = slurm::submit(
        &plan,
        &path,
        &crate::tasks::Runner,
        &opts,
        sbatch.as_mut().map(|s| s as &mut dyn Submitter),
    )
    .map_err(slurm_error)?;
    let dir = out_dir;
    if a.dry_run {
        print!("{}", std::fs::read_to_string(dir.join("submit.sh"))?);
    }
    print!("{}", slurm::render(&rec, &dir));
    Ok(0)
}
