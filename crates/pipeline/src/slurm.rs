//! Submitting a plan to Slurm: one batch job per group of tasks that are not already complete
//! in the cache, chained by `--dependency=afterok:<ids>` edges that mirror the task DAG.
//!
//! # What a job runs
//! Every job runs the same binary on the shared file system:
//! `jamflow run --pipeline <abs> --profile <P> --quiet -j $SLURM_CPUS_PER_TASK --target <task>...`
//! with one `--target` per task of its group. The executor then computes each task's key *at
//! run time*, from the upstream entries that exist by then: keys contain upstream output
//! hashes, so at submit time only the tasks whose every input is already cached have a known
//! key. Submission therefore uses [`Plan::explain`]: `cached` tasks get no job, `run` and
//! `waits` tasks get one (a `waits` task whose inputs come out byte-identical is a cache hit
//! when its job starts — early cutoff — and the job finishes in a moment). Upstream tasks of
//! other groups are complete when a job starts (`afterok`), so they are hits and only the
//! group's own tasks execute.
//!
//! # Granularity ([`Granularity`])
//! - `Realization` (the default): the tasks of one realization — its jam, ladder, φ_J fit,
//!   analyses and shear chains, i.e. a weakly connected component of the to-run tasks once
//!   the gathering kinds (aggregate, figure, tables) are set aside — form one job, and the
//!   gathering tasks one final job. A realization is mostly a chain (each ladder step reads
//!   the previous one), so splitting it gains little parallelism but costs a queue wait per
//!   step and one scheduler record per task: the paper profile is thousands of tasks, above
//!   the per-user job limits of many clusters, and a few hundred realizations. Inside the job
//!   the executor still runs its independent tasks (analyses beside the next ladder step) in
//!   parallel on its cores.
//! - `Task`: one job per task, the DAG mirrored edge for edge (for debugging, or for plans
//!   whose tasks are long and wide).
//!
//! A job asks for `--cpus-per-task` = the largest thread demand of its tasks
//! ([`TaskRunner::thread_demand`]).
//!
//! # Earlier submissions
//! Tasks that jobs of earlier submissions still have queued or running
//! ([`SlurmOptions::in_flight`], found by [`crate::slurm_inflight`]) get no job; a job that
//! reads one runs after that earlier job too ([`JobPlan::after_ids`]), so submitting again
//! after an interruption, or while a submission runs, sends only what is missing.
//!
//! # Locking
//! Each job is an ordinary run on the shared cache: it holds `run.lock` *shared* (so jobs never
//! serialize on it; only `cache gc` takes it exclusively and refuses while a job runs) and
//! `locks/<key>.lock` exclusively only while it runs that key. Jobs on independent tasks use
//! different keys and run concurrently; no two jobs of one submission need the same uncached
//! task (a task belongs to exactly one job and its upstream jobs are done first), and if a
//! local `jamflow run` races a job on one key, the per-key lock makes one of them wait and
//! reuse the other's entry. The cache must sit on a file system whose `flock` works across
//! nodes (NFSv4, GPFS, BeeGFS, Lustre mounted with `flock`); with node-local locks the only
//! risk is a duplicated task when a local run and a job race, never a corrupt entry (entries
//! are renamed into place whole).
//!
//! # The submission directory
//! ```text
//! <dir>/
//!   submission.json   the record (Submission): pipeline, profile, cache, the command jobs
//!                     run, and per job its index, name, tasks, cpus, upstream jobs, script,
//!                     log, sbatch arguments and job id; written before the first sbatch
//!                     and again at the end (also when a submission stops part way)
//!   jobs.tsv          job id, job index, task, script, log: one line per task, appended as
//!                     soon as sbatch accepts its job, so an interrupted submission is known
//!   cancel.sh         `scancel` of every job submitted
//!   submit.sh         the sbatch commands in dependency order (what a dry run prints)
//!   bin/              the binary the jobs run, when it was copied ([`SlurmOptions::copy_program`])
//!   jobs/NNN-name.sh  one batch script per job
//!   logs/NNN-name.out its stdout and stderr
//! ```

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};

use crate::cache::Cache;
use crate::explain::State;
use crate::plan::Plan;
use crate::task::{TaskKind, TaskRunner};

/// Version of [`Submission`]'s layout.
pub const RECORD_SCHEMA: u32 = 1;

/// Errors of a submission.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    /// Loading or explaining the plan failed.
    #[error(transparent)]
    Pipeline(#[from] crate::Error),
    /// No `sbatch` to run.
    #[error("sbatch not found: {0}; run on a Slurm login node, put Slurm's `sbatch` on PATH, or pass --sbatch PATH")]
    SbatchNotFound(String),
    /// An argument is malformed.
    #[error("invalid {what} {got:?}: expected {expected}")]
    BadArgument {
        /// The argument (`--time-limit`).
        what: &'static str,
        /// What was given.
        got: String,
        /// What is accepted.
        expected: &'static str,
    },
    /// sbatch could not be started or exited with an error.
    #[error("sbatch ({program}) failed for job `{job}`: {detail}")]
    SbatchFailed {
        /// The sbatch program.
        program: PathBuf,
        /// The job being submitted.
        job: String,
        /// Exit status and stderr, or why it did not start.
        detail: String,
    },
    /// sbatch succeeded but printed no job id.
    #[error("sbatch printed {got:?} for job `{job}`; expected a job id such as `12345` or `12345;cluster` (the output of `sbatch --parsable`)")]
    BadJobId {
        /// The job being submitted.
        job: String,
        /// Its standard output (first 200 characters).
        got: String,
    },
    /// The output directory already holds a submission.
    #[error("{0} already holds a submission (submission.json); choose another -o DIR")]
    DirInUse(PathBuf),
    /// A file of the submission could not be written (the I/O error is in the message, not
    /// the `source()`, so a `{:#}` chain shows it once).
    #[error("{path}: {error}")]
    Io {
        /// The path involved.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// The task groups depend on each other in a cycle (possible only for hand-made plans
    /// whose realization tasks read gathering tasks).
    #[error("task groups form a cycle through job `{0}`; submit with one job per task")]
    GroupCycle(String),
    /// The submission stopped after some jobs were accepted; they are recorded.
    #[error("submission stopped after {submitted} of {total} jobs; the submitted ones are recorded in {record} (cancel them with {cancel}): {cause}")]
    Partial {
        /// Jobs accepted by sbatch.
        submitted: usize,
        /// Jobs planned.
        total: usize,
        /// `submission.json`.
        record: PathBuf,
        /// `cancel.sh`.
        cancel: PathBuf,
        /// What stopped it (shown in the message, so not also a `source`).
        cause: Box<SlurmError>,
    },
}

impl SlurmError {
    /// True when the error is the user's input (exit code 2 in the binary).
    pub fn is_bad_input(&self) -> bool {
        match self {
            SlurmError::Pipeline(e) => e.is_bad_input(),
            SlurmError::SbatchNotFound(_)
            | SlurmError::BadArgument { .. }
            | SlurmError::DirInUse(_) => true,
            _ => false,
        }
    }
}

fn io<T>(path: &Path, r: std::io::Result<T>) -> Result<T, SlurmError> {
    r.map_err(|error| SlurmError::Io { path: path.to_path_buf(), error })
}

/// How tasks are grouped into jobs (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Granularity {
    /// One job per realization, one for the gathering tasks.
    #[default]
    Realization,
    /// One job per task.
    Task,
}

/// The program a job runs, before the `run ...` arguments this module appends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobCommand {
    /// The executable (absolute: jobs start in the pipeline's directory on another node).
    pub program: PathBuf,
    /// Arguments placed before `run`.
    pub prefix: Vec<String>,
}

/// What to submit and how.
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// Targets (figure ids, studies, `tables`, task names); empty: everything.
    pub targets: Vec<String>,
    /// Tasks per job.
    pub granularity: Granularity,
    /// `--partition`, if any.
    pub partition: Option<String>,
    /// `--account`, if any.
    pub account: Option<String>,
    /// `--time` of every job, in a Slurm time format (`90`, `4:00:00`, `2-00:00:00`).
    pub time_limit: Option<String>,
    /// What jobs run.
    pub command: JobCommand,
    /// Copy `command.program` into `<dir>/bin/` and run the copy, so a rebuild while jobs
    /// wait in the queue cannot change the code (and so the keys) half way through.
    pub copy_program: bool,
    /// The submission directory (created; must not hold a submission yet).
    pub out_dir: PathBuf,
    /// Write the scripts and `submit.sh` but call no sbatch.
    pub dry_run: bool,
    /// Tasks that jobs of earlier submissions still have queued or running (task name -> job
    /// id; [`crate::slurm_inflight`]): not submitted again, and the jobs that read them run
    /// after those jobs.
    pub in_flight: BTreeMap<String, String>,
}

/// One planned job.
#[derive(Debug, Clone, PartialEq)]
pub struct JobPlan {
    /// Job name: the task's name, or the first task's name and `+k` for k more.
    pub name: String,
    /// Task indices of the plan, in plan order.
    pub tasks: Vec<usize>,
    /// Cores (`--cpus-per-task`): the largest thread demand among its tasks.
    pub cpus: usize,
    /// Indices of the jobs it depends on (earlier in the list), ascending.
    pub after: Vec<usize>,
    /// Ids of the jobs of earlier submissions it depends on (they run tasks it reads), ascending.
    pub after_ids: Vec<String>,
}

/// The jobs of a submission, in submission order (every job after the jobs it depends on).
#[derive(Debug, Clone, PartialEq)]
pub struct JobGraph {
    /// The jobs.
    pub jobs: Vec<JobPlan>,
    /// Needed tasks already complete in the cache (no job), in plan order.
    pub cached: Vec<usize>,
    /// Needed tasks queued or running in jobs of earlier submissions (no new job), in plan order.
    pub queued: Vec<usize>,
    /// Job index of each plan task (`None`: cached or not needed).
    pub job_of: Vec<Option<usize>>,
}

fn is_gathering(k: TaskKind) -> bool {
    matches!(k, TaskKind::Aggregate | TaskKind::Figure | TaskKind::Tables | TaskKind::Report)
}

fn find(parent: &mut [usize], mut x: usize) -> usize {
    while parent[x] != x {
        parent[x] = parent[parent[x]];
        x = parent[x];
    }
    x
}

/// Group the tasks that `targets` need and neither the cache holds nor `in_flight` (task name
/// -> job id of an earlier submission) runs into jobs, with their dependency edges: job `a` is
/// after job `b` exactly when some task of `a` reads a task of `b` in the plan, and after the
/// earlier job of every in-flight task it reads.
pub fn job_graph(
    plan: &Plan,
    cache: &Cache,
    runner: &dyn TaskRunner,
    targets: &[String],
    granularity: Granularity,
    in_flight: &BTreeMap<String, String>,
) -> Result<JobGraph, SlurmError> {
    let e = plan.explain(cache, runner, targets)?;
    let n = plan.tasks().len();
    let mut submit = vec![false; n];
    let mut cached = Vec::new();
    let mut queued = Vec::new();
    let mut earlier_job: Vec<Option<&str>> = vec![None; n];
    for item in &e.items {
        match item.state {
            State::Run | State::Waits => match in_flight.get(&item.name) {
                Some(id) => {
                    earlier_job[item.task] = Some(id);
                    queued.push(item.task);
                }
                None => submit[item.task] = true,
            },
            State::Cached => cached.push(item.task),
            State::NotNeeded => {}
        }
    }
    let rank: Vec<usize> = {
        let mut r = vec![0; n];
        for (k, &i) in plan.order().iter().enumerate() {
            r[i] = k;
        }
        r
    };
    // Raw groups: a representative per task.
    let mut parent: Vec<usize> = (0..n).collect();
    if granularity == Granularity::Realization {
        let gather =
            plan.order().iter().copied().find(|&i| submit[i] && is_gathering(plan.tasks()[i].kind));
        for i in 0..n {
            if !submit[i] {
                continue;
            }
            if is_gathering(plan.tasks()[i].kind) {
                let (a, b) = (
                    find(&mut parent, i),
                    find(&mut parent, gather.expect("a gathering task exists")),
                );
                parent[a] = b;
                continue;
            }
            for &d in plan.deps(i) {
                if submit[d] && !is_gathering(plan.tasks()[d].kind) {
                    let (a, b) = (find(&mut parent, i), find(&mut parent, d));
                    parent[a] = b;
                }
            }
        }
    }
    let mut members: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for &i in plan.order() {
        if submit[i] {
            let r = find(&mut parent, i);
            members.entry(r).or_default().push(i);
        }
    }
    let groups: Vec<Vec<usize>> = members.into_values().collect();
    let mut group_of = vec![usize::MAX; n];
    for (g, ts) in groups.iter().enumerate() {
        for &t in ts {
            group_of[t] = g;
        }
    }
    let mut up: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); groups.len()];
    for (g, ts) in groups.iter().enumerate() {
        for &t in ts {
            for &d in plan.deps(t) {
                if submit[d] && group_of[d] != g {
                    up[g].insert(group_of[d]);
                }
            }
        }
    }
    // Submission order: Kahn's algorithm, earliest first task (plan rank) first among the ready.
    let first = |g: usize| rank[groups[g][0]];
    let mut indeg: Vec<usize> = up.iter().map(|u| u.len()).collect();
    let mut down: Vec<Vec<usize>> = vec![Vec::new(); groups.len()];
    for (g, u) in up.iter().enumerate() {
        for &h in u {
            down[h].push(g);
        }
    }
    let mut ready: BTreeSet<(usize, usize)> =
        (0..groups.len()).filter(|&g| indeg[g] == 0).map(|g| (first(g), g)).collect();
    let mut order = Vec::with_capacity(groups.len());
    while let Some((_, g)) = ready.pop_first() {
        order.push(g);
        for &h in &down[g] {
            indeg[h] -= 1;
            if indeg[h] == 0 {
                ready.insert((first(h), h));
            }
        }
    }
    if order.len() < groups.len() {
        let stuck = (0..groups.len()).find(|&g| indeg[g] > 0).expect("a group is left");
        return Err(SlurmError::GroupCycle(plan.tasks()[groups[stuck][0]].name.clone()));
    }
    let mut index_of = vec![0; groups.len()];
    for (k, &g) in order.iter().enumerate() {
        index_of[g] = k;
    }
    let mut job_of = vec![None; n];
    let jobs = order
        .iter()
        .enumerate()
        .map(|(k, &g)| {
            let tasks = groups[g].clone();
            for &t in &tasks {
                job_of[t] = Some(k);
            }
            let head = &plan.tasks()[tasks[0]].name;
            let name =
                if tasks.len() == 1 { head.clone() } else { format!("{head}+{}", tasks.len() - 1) };
            let cpus = tasks
                .iter()
                .map(|&t| runner.thread_demand(&plan.tasks()[t]))
                .max()
                .unwrap_or(1)
                .max(1);
            let mut after: Vec<usize> = up[g].iter().map(|&h| index_of[h]).collect();
            after.sort_unstable();
            let after_ids: BTreeSet<String> = tasks
                .iter()
                .flat_map(|&t| {
                    plan.deps(t).iter().filter_map(|&d| earlier_job[d].map(str::to_string))
                })
                .collect();
            JobPlan { name, tasks, cpus, after, after_ids: after_ids.into_iter().collect() }
        })
        .collect();
    Ok(JobGraph { jobs, cached, queued, job_of })
}

/// Quote `s` for a POSIX shell (single quotes; a `'` becomes `'\''`).
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty() && s.bytes().all(|b| b.is_ascii_alphanumeric() || b"/._-+=:@%,".contains(&b)) {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// Check a Slurm time limit: `MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`, `D-HH:MM:SS`,
/// or `UNLIMITED` / `INFINITE`.
pub fn check_time_limit(s: &str) -> Result<(), SlurmError> {
    let bad = || {
        SlurmError::BadArgument {
        what: "--time-limit",
        got: s.to_string(),
        expected: "a Slurm time: minutes, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS (e.g. 4:00:00), or UNLIMITED",
    }
    };
    if s.eq_ignore_ascii_case("unlimited") || s.eq_ignore_ascii_case("infinite") {
        return Ok(());
    }
    let digits = |p: &str| !p.is_empty() && p.len() <= 6 && p.bytes().all(|b| b.is_ascii_digit());
    let (days, rest) = match s.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, s),
    };
    if days.is_some_and(|d| !digits(d)) {
        return Err(bad());
    }
    let parts: Vec<&str> = rest.split(':').collect();
    if parts.is_empty() || parts.len() > 3 || !parts.iter().all(|p| digits(p)) {
        return Err(bad());
    }
    Ok(())
}

fn check_word(what: &'static str, v: &Option<String>) -> Result<(), SlurmError> {
    match v {
        Some(s)
            if s.is_empty()
                || s.chars().any(|c| c.is_whitespace() || c.is_control() || c == '#') =>
        {
            Err(SlurmError::BadArgument {
                what,
                got: s.clone(),
                expected: "a non-empty name without spaces",
            })
        }
        _ => Ok(()),
    }
}

/// The job id in sbatch's standard output: the last non-empty line, either `12345` /
/// `12345;cluster` (`--parsable`) or `Submitted batch job 12345` (plain). Returns the
/// numeric id, which `afterok` takes.
pub fn parse_job_id(stdout: &str, job: &str) -> Result<String, SlurmError> {
    let line = stdout.lines().map(str::trim).rfind(|l| !l.is_empty()).unwrap_or("");
    let id = line
        .strip_prefix("Submitted batch job ")
        .map(|r| r.split_whitespace().next().unwrap_or(""))
        .unwrap_or_else(|| line.split(';').next().unwrap_or(""));
    if !id.is_empty() && id.len() <= 20 && id.bytes().all(|b| b.is_ascii_digit()) {
        Ok(id.to_string())
    } else {
        Err(SlurmError::BadJobId { job: job.to_string(), got: stdout.chars().take(200).collect() })
    }
}

/// A name for files: letters, digits, `.` and `-`; others become `-`; at most 60 characters.
fn slug(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '-' { c } else { '-' })
        .collect();
    let s = s.trim_matches('-');
    s.chars().take(60).collect()
}

/// The batch script of job `k`; `pipeline` is the absolute path of the plan's pipeline file
/// (the job starts in its directory).
pub fn render_script(
    plan: &Plan,
    graph: &JobGraph,
    k: usize,
    opts: &SlurmOptions,
    pipeline: &Path,
    command: &JobCommand,
    log: &Path,
) -> String {
    let root = pipeline.parent().unwrap_or(Path::new("/"));
    let job = &graph.jobs[k];
    let mut s = String::from("#!/bin/bash\n");
    let _ = writeln!(s, "#SBATCH --job-name={}", job.name);
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    let _ = writeln!(s, "#SBATCH --cpus-per-task={}", job.cpus);
    let _ = writeln!(s, "#SBATCH --output={}", log.display());
    let _ = writeln!(s, "#SBATCH --chdir={}", root.display());
    for (flag, v) in
        [("partition", &opts.partition), ("account", &opts.account), ("time", &opts.time_limit)]
    {
        if let Some(v) = v {
            let _ = writeln!(s, "#SBATCH --{flag}={v}");
        }
    }
    let _ = writeln!(s, "#");
    let _ = writeln!(s, "# jamflow job {} of {} (profile {}): {} task(s), run in dependency order by `jamflow run`.", k, graph.jobs.len(), plan.profile, job.tasks.len());
    let _ = writeln!(
        s,
        "# Their upstream tasks in other jobs are complete when this one starts (afterok), so they"
    );
    let _ = writeln!(
        s,
        "# are cache hits; keys are computed now, from the upstream outputs in the cache."
    );
    for &t in &job.tasks {
        let _ = writeln!(s, "#   {}", plan.tasks()[t].name);
    }
    s.push_str("set -eu\n");
    let _ = write!(s, "exec {}", shell_quote(&command.program.to_string_lossy()));
    for a in &command.prefix {
        let _ = write!(s, " {}", shell_quote(a));
    }
    let _ = write!(
        s,
        " run --pipeline {} --profile {} --quiet -j \"${{SLURM_CPUS_PER_TASK:-{}}}\"",
        shell_quote(&pipeline.to_string_lossy()),
        shell_quote(&plan.profile),
        job.cpus
    );
    for &t in &job.tasks {
        let _ = write!(s, " \\\n  --target {}", shell_quote(&plan.tasks()[t].name));
    }
    s.push('\n');
    s
}

/// The sbatch arguments of a job whose upstream jobs have the given ids.
pub fn sbatch_args(script: &Path, upstream_ids: &[String]) -> Vec<String> {
    let mut a = vec!["--parsable".to_string()];
    if !upstream_ids.is_empty() {
        a.push(format!("--dependency=afterok:{}", upstream_ids.join(":")));
        // A job whose upstream failed can never start: let Slurm remove it rather than leave it
        // pending forever (DependencyNeverSatisfied).
        a.push("--kill-on-invalid-dep=yes".into());
    }
    a.push(script.to_string_lossy().into_owned());
    a
}

/// One job of a [`Submission`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobRecord {
    /// Position in submission order.
    pub index: usize,
    /// Job name (`--job-name`).
    pub name: String,
    /// Its tasks, in plan order.
    pub tasks: Vec<String>,
    /// `--cpus-per-task`.
    pub cpus: usize,
    /// Indices of the jobs it runs after.
    pub after: Vec<usize>,
    /// Ids of the jobs of earlier submissions it runs after.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub after_ids: Vec<String>,
    /// The batch script.
    pub script: PathBuf,
    /// Its log (stdout and stderr).
    pub log: PathBuf,
    /// The sbatch arguments used (with the upstream job ids), when submitted.
    pub sbatch_args: Vec<String>,
    /// The Slurm job id, once sbatch accepted it.
    pub job_id: Option<String>,
}

/// `submission.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Submission {
    /// [`RECORD_SCHEMA`].
    pub schema: u32,
    /// Seconds since the Unix epoch at submission.
    pub created_unix: u64,
    /// The pipeline file the jobs read.
    pub pipeline: PathBuf,
    /// Profile.
    pub profile: String,
    /// The cache the jobs fill.
    pub cache_dir: PathBuf,
    /// What each job runs before `run ...`.
    pub command: JobCommand,
    /// The sbatch program (none for a dry run).
    pub sbatch: Option<PathBuf>,
    /// Tasks per job.
    pub granularity: Granularity,
    /// Targets asked for (empty: everything).
    pub targets: Vec<String>,
    /// Scripts written, nothing submitted.
    pub dry_run: bool,
    /// Needed tasks that were complete in the cache at submission (no job).
    pub cached: Vec<String>,
    /// Needed tasks that jobs of earlier submissions had queued or running (task name -> job
    /// id): no new job.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub queued: BTreeMap<String, String>,
    /// The jobs, in submission order.
    pub jobs: Vec<JobRecord>,
    /// Every job was accepted (false for a dry run or a submission that stopped).
    pub complete: bool,
    /// Why the submission stopped, if it did.
    pub error: Option<String>,
}

impl Submission {
    /// Read a `submission.json`.
    pub fn read(path: &Path) -> Result<Submission, SlurmError> {
        let bytes = io(path, std::fs::read(path))?;
        serde_json::from_slice(&bytes).map_err(|e| SlurmError::Io {
            path: path.to_path_buf(),
            error: std::io::Error::new(std::io::ErrorKind::InvalidData, e),
        })
    }

    /// Job ids of the submitted jobs.
    pub fn job_ids(&self) -> Vec<&str> {
        self.jobs.iter().filter_map(|j| j.job_id.as_deref()).collect()
    }

    fn write(&self, dir: &Path) -> Result<(), SlurmError> {
        let mut bytes = serde_json::to_vec_pretty(self).expect("the record serializes");
        bytes.push(b'\n');
        crate::cache::write_atomic(&dir.join("submission.json"), &bytes).map_err(|e| match e {
            crate::Error::Io { path, error } => SlurmError::Io { path, error },
            other => SlurmError::Pipeline(other),
        })
    }
}

/// Runs sbatch. The trait lets tests submit without a binary.
pub trait Submitter {
    /// The program, for the record and messages.
    fn program(&self) -> PathBuf;
    /// Run it with `args`; its standard output on success. `job` names the job for errors.
    fn submit(&mut self, args: &[String], job: &str) -> Result<String, SlurmError>;
}

/// The real `sbatch` (or anything that behaves like it).
#[derive(Debug, Clone)]
pub struct Sbatch {
    /// The executable.
    pub program: PathBuf,
}

impl Sbatch {
    /// `path` if given (it must be an executable file), else `sbatch` on `PATH`.
    pub fn locate(path: Option<&Path>) -> Result<Sbatch, SlurmError> {
        if let Some(p) = path {
            if !p.is_file() {
                return Err(SlurmError::SbatchNotFound(format!(
                    "--sbatch {} is not a file",
                    p.display()
                )));
            }
            return Ok(Sbatch { program: p.to_path_buf() });
        }
        let path_var = std::env::var_os("PATH").unwrap_or_default();
        for dir in std::env::split_paths(&path_var) {
            let c = dir.join("sbatch");
            if c.is_file() {
                return Ok(Sbatch { program: c });
            }
        }
        Err(SlurmError::SbatchNotFound(format!(
            "no `sbatch` in any directory of PATH ({})",
            path_var.to_string_lossy()
        )))
    }
}

impl Submitter for Sbatch {
    fn program(&self) -> PathBuf {
        self.program.clone()
    }

    fn submit(&mut self, args: &[String], job: &str) -> Result<String, SlurmError> {
        let fail = |detail: String| SlurmError::SbatchFailed {
            program: self.program.clone(),
            job: job.to_string(),
            detail,
        };
        let out = Command::new(&self.program)
            .args(args)
            .output()
            .map_err(|e| fail(format!("cannot run it: {e}")))?;
        if !out.status.success() {
            let err = String::from_utf8_lossy(&out.stderr);
            let err = err.trim();
            return Err(fail(format!(
                "{}{}",
                out.status,
                if err.is_empty() { String::new() } else { format!(": {err}") }
            )));
        }
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    }
}

/// A default submission directory: `<root>/slurm/<UTC yyyymmdd-HHMMSS>-<profile>`, with
/// `-2`, `-3`, ... appended if taken.
pub fn default_dir(root: &Path, profile: &str, unix_seconds: u64) -> PathBuf {
    // RFC 3339 "YYYY-MM-DDTHH:MM:SSZ" (humantime) without its separators.
    let stamp = humantime::format_rfc3339_seconds(
        std::time::UNIX_EPOCH + std::time::Duration::from_secs(unix_seconds),
    )
    .to_string();
    let stamp: String = stamp
        .chars()
        .filter(|c| c.is_ascii_digit() || *c == 'T')
        .map(|c| if c == 'T' { '-' } else { c })
        .collect();
    let base = format!("{stamp}-{}", slug(profile));
    let mut p = root.join("slurm").join(&base);
    let mut k = 2;
    while p.exists() {
        p = root.join("slurm").join(format!("{base}-{k}"));
        k += 1;
    }
    p
}

fn absolute(p: &Path) -> Result<PathBuf, SlurmError> {
    if p.is_absolute() {
        return Ok(p.to_path_buf());
    }
    let cwd = io(Path::new("."), std::env::current_dir())?;
    Ok(cwd.join(p))
}

fn write_file(path: &Path, text: &str, executable: bool) -> Result<(), SlurmError> {
    io(path, std::fs::write(path, text))?;
    #[cfg(unix)]
    if executable {
        use std::os::unix::fs::PermissionsExt;
        io(path, std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)))?;
    }
    #[cfg(not(unix))]
    let _ = executable;
    Ok(())
}

/// The submit script: the sbatch commands in order, each job's id kept in `J<index>`.
fn submit_script(records: &[JobRecord]) -> String {
    let mut s = String::from("#!/bin/bash\n# The sbatch commands of this submission, in dependency order; `jamflow slurm` runs the same.\nset -euo pipefail\nsb=${SBATCH:-sbatch}\n");
    for j in records {
        let mut args = vec!["--parsable".to_string()];
        if !j.after.is_empty() || !j.after_ids.is_empty() {
            let ids: Vec<String> = j
                .after
                .iter()
                .map(|a| format!("$J{a}"))
                .chain(j.after_ids.iter().cloned())
                .collect();
            args.push(format!("--dependency=afterok:{}", ids.join(":")));
            args.push("--kill-on-invalid-dep=yes".into());
        }
        let shown: Vec<String> = args
            .iter()
            .map(|a| if a.contains('$') { format!("\"{a}\"") } else { shell_quote(a) })
            .collect();
        let _ = writeln!(
            s,
            "J{}=$(\"$sb\" {} {}); J{}=${{J{}%%;*}}",
            j.index,
            shown.join(" "),
            shell_quote(&j.script.to_string_lossy()),
            j.index,
            j.index
        );
    }
    s
}

fn cancel_script(records: &[JobRecord]) -> String {
    let ids: Vec<&str> = records.iter().filter_map(|j| j.job_id.as_deref()).collect();
    if ids.is_empty() {
        return "#!/bin/sh\n# nothing was submitted\n".into();
    }
    format!("#!/bin/sh\n# Cancel every job of this submission.\nscancel {}\n", ids.join(" "))
}

/// Write the submission's scripts into `opts.out_dir` and, unless it is a dry run, submit them
/// in dependency order. `plan` must have been loaded from `pipeline` (absolute or relative to
/// the working directory). The record is written before the first sbatch, a line of
/// `jobs.tsv` as each job is accepted, and the full record at the end; a submission that stops
/// part way returns [`SlurmError::Partial`] after recording what was submitted.
pub fn submit(
    plan: &Plan,
    pipeline: &Path,
    runner: &dyn TaskRunner,
    opts: &SlurmOptions,
    submitter: Option<&mut dyn Submitter>,
) -> Result<Submission, SlurmError> {
    if let Some(t) = &opts.time_limit {
        check_time_limit(t)?;
    }
    check_word("--partition", &opts.partition)?;
    check_word("--account", &opts.account)?;
    let pipeline = absolute(pipeline)?;
    let cache = crate::cli::open_cache(plan)?;
    let graph = job_graph(plan, &cache, runner, &opts.targets, opts.granularity, &opts.in_flight)?;

    let dir = absolute(&opts.out_dir)?;
    if dir.join("submission.json").exists() {
        return Err(SlurmError::DirInUse(dir));
    }
    for d in ["jobs", "logs"] {
        io(&dir.join(d), std::fs::create_dir_all(dir.join(d)))?;
    }
    let mut command = opts.command.clone();
    command.program = absolute(&command.program)?;
    if opts.copy_program && !graph.jobs.is_empty() {
        let bin = dir.join("bin");
        io(&bin, std::fs::create_dir_all(&bin))?;
        let dst = bin.join(command.program.file_name().unwrap_or("jamflow".as_ref()));
        io(&command.program, std::fs::copy(&command.program, &dst).map(|_| ()))?;
        command.program = dst;
    }

    let mut records = Vec::with_capacity(graph.jobs.len());
    for (k, job) in graph.jobs.iter().enumerate() {
        let stem = format!("{k:03}-{}", slug(&job.name));
        let script = dir.join("jobs").join(format!("{stem}.sh"));
        let log = dir.join("logs").join(format!("{stem}.out"));
        write_file(
            &script,
            &render_script(plan, &graph, k, opts, &pipeline, &command, &log),
            true,
        )?;
        records.push(JobRecord {
            index: k,
            name: job.name.clone(),
            tasks: job.tasks.iter().map(|&t| plan.tasks()[t].name.clone()).collect(),
            cpus: job.cpus,
            after: job.after.clone(),
            after_ids: job.after_ids.clone(),
            script,
            log,
            sbatch_args: Vec::new(),
            job_id: None,
        });
    }
    let created_unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut rec = Submission {
        schema: RECORD_SCHEMA,
        created_unix,
        pipeline: pipeline.clone(),
        profile: plan.profile.clone(),
        cache_dir: absolute(&plan.cache_dir)?,
        command,
        sbatch: submitter.as_ref().map(|s| s.program()),
        granularity: opts.granularity,
        targets: opts.targets.clone(),
        dry_run: opts.dry_run,
        cached: graph.cached.iter().map(|&t| plan.tasks()[t].name.clone()).collect(),
        queued: graph
            .queued
            .iter()
            .map(|&t| (plan.tasks()[t].name.clone(), opts.in_flight[&plan.tasks()[t].name].clone()))
            .collect(),
        jobs: records,
        complete: false,
        error: None,
    };
    write_file(&dir.join("submit.sh"), &submit_script(&rec.jobs), true)?;
    rec.write(&dir)?;
    if opts.dry_run {
        return Ok(rec);
    }
    let Some(submitter) = submitter else {
        return Err(SlurmError::SbatchNotFound(
            "no sbatch given for a submission that is not a dry run".into(),
        ));
    };
    let tsv_path = dir.join("jobs.tsv");
    let mut tsv =
        io(&tsv_path, std::fs::OpenOptions::new().create(true).append(true).open(&tsv_path))?;
    let total = rec.jobs.len();
    for k in 0..total {
        let mut ids: Vec<String> = rec.jobs[k]
            .after
            .iter()
            .map(|&a| rec.jobs[a].job_id.clone().expect("upstream jobs are submitted first"))
            .collect();
        ids.extend(rec.jobs[k].after_ids.iter().cloned());
        let args = sbatch_args(&rec.jobs[k].script, &ids);
        let name = rec.jobs[k].name.clone();
        let result = submitter.submit(&args, &name).and_then(|out| parse_job_id(&out, &name));
        match result {
            Ok(id) => {
                let j = &mut rec.jobs[k];
                j.sbatch_args = args;
                let mut lines = String::new();
                for t in &j.tasks {
                    let _ = writeln!(
                        lines,
                        "{id}\t{k}\t{t}\t{}\t{}",
                        j.script.display(),
                        j.log.display()
                    );
                }
                j.job_id = Some(id);
                io(&tsv_path, tsv.write_all(lines.as_bytes()).and_then(|_| tsv.flush()))?;
            }
            Err(e) => {
                rec.error = Some(e.to_string());
                write_file(&dir.join("cancel.sh"), &cancel_script(&rec.jobs), true)?;
                rec.write(&dir)?;
                return Err(SlurmError::Partial {
                    submitted: k,
                    total,
                    record: dir.join("submission.json"),
                    cancel: dir.join("cancel.sh"),
                    cause: Box::new(e),
                });
            }
        }
    }
    rec.complete = true;
    write_file(&dir.join("cancel.sh"), &cancel_script(&rec.jobs), true)?;
    rec.write(&dir)?;
    Ok(rec)
}

/// A short human summary of a submission (what `jamflow slurm` prints).
pub fn render(rec: &Submission, dir: &Path) -> String {
    let mut s = String::new();
    let tasks: usize = rec.jobs.iter().map(|j| j.tasks.len()).sum();
    let by_id: HashMap<usize, &str> =
        rec.jobs.iter().filter_map(|j| j.job_id.as_deref().map(|id| (j.index, id))).collect();
    for j in &rec.jobs {
        let ids: Vec<String> = j
            .after
            .iter()
            .map(|a| by_id.get(a).map_or(format!("#{a}"), |s| s.to_string()))
            .chain(j.after_ids.iter().cloned())
            .collect();
        let after =
            if ids.is_empty() { String::new() } else { format!(", after {}", ids.join(",")) };
        let id = j.job_id.as_deref().unwrap_or("-");
        let _ = writeln!(
            s,
            "{id:>10}  {}  ({} task(s), {} cpu(s){after})",
            j.name,
            j.tasks.len(),
            j.cpus
        );
    }
    let verb = if rec.dry_run { "planned (dry run, nothing submitted)" } else { "submitted" };
    let queued = if rec.queued.is_empty() {
        String::new()
    } else {
        let ids: BTreeSet<&str> = rec.queued.values().map(String::as_str).collect();
        format!(
            "; {} in earlier jobs still queued or running ({})",
            rec.queued.len(),
            ids.into_iter().collect::<Vec<_>>().join(",")
        )
    };
    let _ = writeln!(
        s,
        "{} job(s) {verb} for {tasks} task(s); {} needed task(s) already cached{queued}; profile {}",
        rec.jobs.len(),
        rec.cached.len(),
        rec.profile
    );
    let _ = writeln!(s, "record: {}", dir.join("submission.json").display());
    let _ = writeln!(s, "logs:   {}", dir.join("logs").display());
    if rec.dry_run {
        let _ = writeln!(s, "submit by hand: bash {}", dir.join("submit.sh").display());
    } else if !rec.jobs.is_empty() {
        let _ = writeln!(s, "cancel: sh {}", dir.join("cancel.sh").display());
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::{InputArtifact, RunContext, TaskError, TaskSpec};
    use serde_json::json;

    struct Nop;
    impl TaskRunner for Nop {
        fn code_fingerprint(&self, _: TaskKind) -> String {
            "v1".into()
        }
        fn run(
            &self,
            _: &TaskSpec,
            _: &[InputArtifact],
            _: &Path,
            _: &RunContext,
        ) -> Result<(), TaskError> {
            Ok(())
        }
    }

    fn task(name: &str, kind: TaskKind, threads: usize) -> TaskSpec {
        let mut t = TaskSpec::new(name, kind, &json!({ "name": name }));
        t.threads = threads;
        t
    }

    /// Two realizations (a: jam -> relax -> analyze; b: jam, analyze) and the gathering tasks.
    fn small_plan() -> Plan {
        let tasks = vec![
            task("jam/a", TaskKind::Jam, 2),
            task("relax/a/step1", TaskKind::Relax, 2),
            task("analyze/a/step0", TaskKind::Analyze, 1),
            task("jam/b", TaskKind::Jam, 1),
            task("analyze/b/step0", TaskKind::Analyze, 1),
            task("aggregate/s", TaskKind::Aggregate, 1),
            task("figure/f", TaskKind::Figure, 1),
        ];
        let deps = vec![vec![], vec![0], vec![0], vec![], vec![3], vec![0, 1, 2, 3, 4], vec![5]];
        Plan::from_tasks(tasks, deps, [("f".to_string(), 6)].into()).unwrap()
    }

    #[test]
    fn realization_groups_are_components_and_edges_follow_the_plan() {
        let tmp = tempfile::tempdir().unwrap();
        let cache = Cache::open(tmp.path()).unwrap();
        let plan = small_plan();
        let g = job_graph(&plan, &cache, &Nop, &[], Granularity::Realization, &BTreeMap::new())
            .unwrap();
        let names: Vec<&str> = g.jobs.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, vec!["jam/a+2", "jam/b+1", "aggregate/s+1"]);
        assert_eq!(g.jobs[0].tasks, vec![0, 1, 2]);
        assert_eq!(g.jobs[0].cpus, 2);
        assert_eq!(g.jobs[1].cpus, 1);
        assert_eq!(g.jobs[2].after, vec![0, 1]);
        assert!(g.jobs[0].after.is_empty() && g.jobs[1].after.is_empty());

        let t = job_graph(&plan, &cache, &Nop, &[], Granularity::Task, &BTreeMap::new()).unwrap();
        assert_eq!(t.jobs.len(), 7);
        for (k, j) in t.jobs.iter().enumerate() {
            let i = j.tasks[0];
            let mut want: Vec<usize> = plan.deps(i).iter().map(|&d| t.job_of[d].unwrap()).collect();
            want.sort_unstable();
            want.dedup();
            assert_eq!(j.after, want, "job {k}");
            assert!(j.after.iter().all(|&a| a < k), "upstream jobs come first");
        }
        // A target restricts the jobs to what it needs.
        let only = job_graph(
            &plan,
            &cache,
            &Nop,
            &["analyze/b/step0".into()],
            Granularity::Realization,
            &BTreeMap::new(),
        )
        .unwrap();
        assert_eq!(only.jobs.len(), 1);
        assert_eq!(only.jobs[0].tasks, vec![3, 4]);
    }

    #[test]
    fn tasks_in_flight_get_no_job_and_their_readers_wait_for_the_earlier_job() {
        let tmp = tempfile::tempdir().unwrap();
        let mut plan = small_plan();
        plan.cache_dir = tmp.path().join("cache");
        let cache = Cache::open(&plan.cache_dir).unwrap();
        let in_flight: BTreeMap<String, String> = [("jam/a".to_string(), "77".to_string())].into();
        let g = job_graph(&plan, &cache, &Nop, &[], Granularity::Realization, &in_flight).unwrap();
        assert_eq!(g.queued, vec![0]);
        let names: Vec<&str> = g.jobs.iter().map(|j| j.name.as_str()).collect();
        // relax/a/step1 and analyze/a/step0 read jam/a but not each other: one job each.
        assert_eq!(names, vec!["relax/a/step1", "analyze/a/step0", "jam/b+1", "aggregate/s+1"]);
        let ids: Vec<Vec<String>> = g.jobs.iter().map(|j| j.after_ids.clone()).collect();
        assert_eq!(ids, vec![vec!["77".to_string()], vec!["77".into()], vec![], vec!["77".into()]]);

        let o = SlurmOptions {
            in_flight,
            granularity: Granularity::Realization,
            ..options(tmp.path())
        };
        let mut m = Mock { calls: vec![], fail_at: None, output: None };
        let rec = submit(&plan, &tmp.path().join("pipeline.yaml"), &Nop, &o, Some(&mut m)).unwrap();
        assert_eq!(m.calls[0][1], "--dependency=afterok:77");
        assert_eq!(m.calls[3][1], "--dependency=afterok:501:502:503:77");
        assert_eq!(rec.queued, [("jam/a".to_string(), "77".to_string())].into());
        assert!(std::fs::read_to_string(o.out_dir.join("submit.sh"))
            .unwrap()
            .contains("\"--dependency=afterok:$J0:$J1:$J2:77\""));
        let text = render(&rec, &o.out_dir);
        assert!(text.contains("4 job(s) submitted for 6 task(s); 0 needed task(s) already cached; 1 in earlier jobs still queued or running (77)"), "{text}");
        assert!(text.contains("relax/a/step1  (1 task(s), 2 cpu(s), after 77)"), "{text}");
    }

    #[test]
    fn job_ids_parse_from_both_sbatch_formats_and_garbage_is_an_error() {
        assert_eq!(parse_job_id("12345\n", "j").unwrap(), "12345");
        assert_eq!(parse_job_id("12345;cluster1\n", "j").unwrap(), "12345");
        assert_eq!(parse_job_id("Submitted batch job 77\n", "j").unwrap(), "77");
        assert_eq!(parse_job_id("sbatch: note: site message\n42\n", "j").unwrap(), "42");
        for bad in ["", "\n", "job 12", "12a", "Submitted batch job x"] {
            let e = parse_job_id(bad, "jam/a").unwrap_err();
            let m = e.to_string();
            assert!(m.contains("jam/a") && m.contains("expected a job id"), "{m}");
        }
    }

    #[test]
    fn time_limits_follow_slurm_formats() {
        for ok in ["90", "30:00", "4:00:00", "2-00", "2-12:00", "1-00:00:00", "UNLIMITED"] {
            check_time_limit(ok).unwrap_or_else(|e| panic!("{ok}: {e}"));
        }
        for bad in ["", "4h", "1:2:3:4", "-1", "1-", "a-1", "1.5"] {
            let e = check_time_limit(bad).unwrap_err();
            assert!(e.is_bad_input() && e.to_string().contains("HH:MM:SS"), "{bad}: {e}");
        }
    }

    #[test]
    fn shell_quoting_round_trips_through_sh() {
        for s in ["plain/name", "with space", "it's", "$HOME `x`", "a#b@c", ""] {
            let out = Command::new("sh")
                .arg("-c")
                .arg(format!("printf %s {}", shell_quote(s)))
                .output()
                .unwrap();
            assert_eq!(String::from_utf8(out.stdout).unwrap(), s);
        }
    }

    #[test]
    fn default_dir_is_the_utc_date_and_never_reuses_a_directory() {
        let tmp = tempfile::tempdir().unwrap();
        // 2026-12-13 14:29:45 UTC.
        let t = 1_797_172_185;
        let p = default_dir(tmp.path(), "quick", t);
        assert_eq!(p, tmp.path().join("slurm/20261213-142945-quick"));
        std::fs::create_dir_all(&p).unwrap();
        assert_eq!(
            default_dir(tmp.path(), "quick", t),
            tmp.path().join("slurm/20261213-142945-quick-2")
        );
        assert!(
            default_dir(tmp.path(), "p", 951_782_400).ends_with("20000229-000000-p"),
            "leap day"
        );
    }

    /// A submitter that accepts `fail_at` - 1 jobs, recording their arguments.
    struct Mock {
        calls: Vec<Vec<String>>,
        fail_at: Option<usize>,
        output: Option<String>,
    }
    impl Submitter for Mock {
        fn program(&self) -> PathBuf {
            "mock-sbatch".into()
        }
        fn submit(&mut self, args: &[String], job: &str) -> Result<String, SlurmError> {
            self.calls.push(args.to_vec());
            if self.fail_at == Some(self.calls.len()) {
                return Err(SlurmError::SbatchFailed {
                    program: self.program(),
                    job: job.into(),
                    detail: "exit status: 1: Invalid account".into(),
                });
            }
            Ok(self.output.clone().unwrap_or_else(|| format!("{};c", 500 + self.calls.len())))
        }
    }

    fn options(dir: &Path) -> SlurmOptions {
        SlurmOptions {
            targets: vec![],
            granularity: Granularity::Task,
            partition: Some("short".into()),
            account: None,
            time_limit: Some("1:00:00".into()),
            command: JobCommand { program: "/opt/jamflow".into(), prefix: vec![] },
            copy_program: false,
            out_dir: dir.join("sub"),
            dry_run: false,
            in_flight: BTreeMap::new(),
        }
    }

    #[test]
    fn submission_chains_job_ids_and_records_everything() {
        let tmp = tempfile::tempdir().unwrap();
        let mut plan = small_plan();
        plan.cache_dir = tmp.path().join("cache");
        plan.root = tmp.path().to_path_buf();
        plan.profile = "quick".into();
        let o = options(tmp.path());
        let mut m = Mock { calls: vec![], fail_at: None, output: None };
        let rec = submit(&plan, &tmp.path().join("pipeline.yaml"), &Nop, &o, Some(&mut m)).unwrap();
        assert!(rec.complete);
        assert_eq!(rec.job_ids(), vec!["501", "502", "503", "504", "505", "506", "507"]);
        // relax/a/step1 (job 1) runs after jam/a (job 0, id 501); aggregate after five jobs.
        assert_eq!(m.calls[1][1], "--dependency=afterok:501");
        assert_eq!(m.calls[1][2], "--kill-on-invalid-dep=yes");
        assert_eq!(m.calls[5][1], "--dependency=afterok:501:502:503:504:505");
        assert_eq!(
            m.calls[0].len(),
            2,
            "a job without upstream has no dependency: {:?}",
            m.calls[0]
        );
        let back = Submission::read(&o.out_dir.join("submission.json")).unwrap();
        assert_eq!(back, rec);
        let script = std::fs::read_to_string(&rec.jobs[1].script).unwrap();
        for line in [
            "#SBATCH --job-name=relax/a/step1",
            "#SBATCH --cpus-per-task=2",
            "#SBATCH --partition=short",
            "#SBATCH --time=1:00:00",
            "--target relax/a/step1",
            "exec /opt/jamflow run --pipeline ",
        ] {
            assert!(script.contains(line), "{line} missing from\n{script}");
        }
        assert!(!script.contains("--account"));
        let tsv = std::fs::read_to_string(o.out_dir.join("jobs.tsv")).unwrap();
        assert_eq!(tsv.lines().count(), 7);
        assert!(tsv.lines().nth(1).unwrap().starts_with("502\t1\trelax/a/step1\t"));
        assert_eq!(
            std::fs::read_to_string(o.out_dir.join("cancel.sh")).unwrap().lines().last().unwrap(),
            "scancel 501 502 503 504 505 506 507"
        );
        // The directory now holds a submission.
        let again = submit(&plan, &tmp.path().join("pipeline.yaml"), &Nop, &o, Some(&mut m));
        assert!(matches!(again, Err(SlurmError::DirInUse(_))));
    }

    #[test]
    fn a_failing_or_garbled_sbatch_stops_and_records_the_partial_submission() {
        let tmp = tempfile::tempdir().unwrap();
        let mut plan = small_plan();
        plan.cache_dir = tmp.path().join("cache");
        let o = options(tmp.path());
        let mut m = Mock { calls: vec![], fail_at: Some(3), output: None };
        let e = submit(&plan, Path::new("/p/pipeline.yaml"), &Nop, &o, Some(&mut m)).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("stopped after 2 of 7 jobs")
                && msg.contains("Invalid account")
                && msg.contains("analyze/a/step0"),
            "{msg}"
        );
        let rec = Submission::read(&o.out_dir.join("submission.json")).unwrap();
        assert!(!rec.complete);
        assert_eq!(rec.job_ids(), vec!["501", "502"]);
        assert!(rec.error.as_deref().unwrap().contains("Invalid account"));
        assert!(std::fs::read_to_string(o.out_dir.join("cancel.sh"))
            .unwrap()
            .contains("scancel 501 502\n"));

        let o2 = SlurmOptions { out_dir: tmp.path().join("sub2"), ..options(tmp.path()) };
        let mut m = Mock { calls: vec![], fail_at: None, output: Some("sbatch: queued\n".into()) };
        let e = submit(&plan, Path::new("/p/pipeline.yaml"), &Nop, &o2, Some(&mut m)).unwrap_err();
        assert!(
            e.to_string().contains("stopped after 0 of 7")
                && e.to_string().contains("\"sbatch: queued\\n\""),
            "{e}"
        );
        assert!(!e.is_bad_input());

        let o3 = SlurmOptions {
            time_limit: Some("4h".into()),
            out_dir: tmp.path().join("sub3"),
            ..options(tmp.path())
        };
        assert!(submit(&plan, Path::new("/p/pipeline.yaml"), &Nop, &o3, None)
            .unwrap_err()
            .is_bad_input());
        assert!(!tmp.path().join("sub3").exists(), "bad arguments write nothing");
        let o4 = SlurmOptions {
            partition: Some("a b".into()),
            out_dir: tmp.path().join("sub4"),
            ..options(tmp.path())
        };
        assert!(submit(&plan, Path::new("/p/pipeline.yaml"), &Nop, &o4, None)
            .unwrap_err()
            .to_string()
            .contains("--partition"));
    }

    #[test]
    fn locate_names_what_it_expected() {
        let e = Sbatch::locate(Some(Path::new("/nonexistent/sbatch"))).unwrap_err();
        assert!(
            e.is_bad_input()
                && e.to_string().contains("--sbatch /nonexistent/sbatch is not a file"),
            "{e}"
        );
    }
}
