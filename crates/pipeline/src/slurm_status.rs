//! What became of a submission's jobs (`jamflow slurm --status DIR`): for every job of a
//! [`Submission`], how many of its tasks the cache holds, what Slurm says of it (`squeue -t all`,
//! while Slurm still remembers the job: `MinJobAge`), and for a failed job the log path and the
//! `FAILED <task>: <error>` lines `jamflow run` wrote into it.
//!
//! The cache decides first: a job whose tasks are all cached is done, whatever Slurm says (and
//! after Slurm has forgotten it). Otherwise Slurm's state decides, and when Slurm has no record
//! (or no `squeue` is at hand) the log does: a log with `FAILED` lines is a failed job.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::explain::State;
use crate::slurm::{SlurmError, Submission};
use crate::task::TaskRunner;

/// Slurm's state of one job (`%T`) and its reason (`%r`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlurmState {
    /// `PENDING`, `RUNNING`, `COMPLETED`, `FAILED`, `CANCELLED`, `TIMEOUT`, ...
    pub state: String,
    /// `None`, `Dependency`, `DependencyNeverSatisfied`, `NonZeroExitCode`, ...
    pub reason: String,
}

/// Ask `squeue` (the program given) about `ids`, finished jobs included. Jobs Slurm no longer
/// knows are absent from the map. The error names the program and what it printed.
pub fn query_squeue(program: &Path, ids: &[&str]) -> Result<BTreeMap<String, SlurmState>, String> {
    if ids.is_empty() {
        return Ok(BTreeMap::new());
    }
    let out = Command::new(program)
        .args(["-h", "-t", "all", "-o", "%i|%T|%r", "-j", &ids.join(",")])
        .output()
        .map_err(|e| format!("cannot run {}: {e}", program.display()))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        // Every id unknown (all past MinJobAge) is an answer, not a failure.
        if stderr.contains("Invalid job id") {
            return Ok(BTreeMap::new());
        }
        return Err(format!("{} {}: {}", program.display(), out.status, stderr.trim()));
    }
    let mut m = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let f: Vec<&str> = line.trim().split('|').collect();
        if let [id, state, reason] = f[..] {
            m.insert(
                id.to_string(),
                SlurmState { state: state.to_string(), reason: reason.to_string() },
            );
        }
    }
    Ok(m)
}

/// `squeue` beside the submission's `sbatch` when there is one, else `squeue` on `PATH`.
pub fn squeue_for(rec: &Submission) -> PathBuf {
    rec.sbatch
        .as_ref()
        .and_then(|s| s.parent())
        .map(|d| d.join("squeue"))
        .filter(|p| p.is_file())
        .unwrap_or_else(|| PathBuf::from("squeue"))
}

/// The record in `dir` with the job ids of its `jobs.tsv` filled in: a submission interrupted
/// part way (Ctrl-C) has its accepted jobs' ids only there.
pub fn read_record(dir: &Path) -> Result<Submission, SlurmError> {
    let mut rec = Submission::read(&dir.join("submission.json"))?;
    for line in std::fs::read_to_string(dir.join("jobs.tsv")).unwrap_or_default().lines() {
        let f: Vec<&str> = line.split('\t').collect();
        if let [id, k, ..] = f[..] {
            if let Some(j) = k.parse::<usize>().ok().and_then(|k| rec.jobs.get_mut(k)) {
                j.job_id.get_or_insert_with(|| id.to_string());
            }
        }
    }
    Ok(rec)
}

/// The status of the submission recorded in `dir`: its pipeline loaded again with the record's
/// profile, the cache explained with `runner` (which tasks are complete), Slurm asked with
/// [`squeue_for`].
pub fn of_dir(dir: &Path, runner: &dyn TaskRunner) -> Result<SubmissionStatus, SlurmError> {
    let rec = read_record(dir)?;
    let plan = crate::load(&rec.pipeline, Some(&rec.profile))?;
    let cache = crate::cli::open_cache(&plan)?;
    let e = plan.explain(&cache, runner, &[])?;
    let cached: BTreeSet<&str> =
        e.items.iter().filter(|i| i.state == State::Cached).map(|i| i.name.as_str()).collect();
    let ids = rec.job_ids();
    Ok(SubmissionStatus::gather(
        &rec,
        &|t| cached.contains(t),
        query_squeue(&squeue_for(&rec), &ids),
    ))
}

/// What a job came to.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum JobVerdict {
    /// Every task of the job is in the cache.
    Done,
    /// Queued or running (Slurm's state says which).
    Waiting,
    /// Its tasks failed, or Slurm ended it (time limit, node failure, ...).
    Failed,
    /// Slurm cancelled it: an upstream job failed (`DependencyNeverSatisfied`), or someone
    /// cancelled it.
    Cancelled,
    /// sbatch never accepted it (the submission stopped before it).
    NotSubmitted,
    /// Not done, and neither Slurm nor its log tells why (Slurm forgot it, no squeue).
    Unknown,
}

/// One job's status.
#[derive(Debug, Clone, PartialEq)]
pub struct JobStatus {
    /// Index in the submission.
    pub index: usize,
    /// Job name.
    pub name: String,
    /// Slurm job id, if it was submitted.
    pub job_id: Option<String>,
    /// Slurm's record, if Slurm still has one.
    pub slurm: Option<SlurmState>,
    /// Tasks of the job, and how many of them the cache holds.
    pub tasks: usize,
    /// Tasks complete in the cache.
    pub cached: usize,
    /// The job's log.
    pub log: PathBuf,
    /// The `FAILED <task>: <error>` lines of its log.
    pub failures: Vec<String>,
    /// The verdict.
    pub verdict: JobVerdict,
}

/// A submission's status.
#[derive(Debug, Clone, PartialEq)]
pub struct SubmissionStatus {
    /// Per job, in submission order.
    pub jobs: Vec<JobStatus>,
    /// Why Slurm could not be asked, if it could not.
    pub slurm_error: Option<String>,
}

/// Slurm states of a job that has not ended.
pub(crate) const WAITING: [&str; 7] =
    ["PENDING", "RUNNING", "CONFIGURING", "COMPLETING", "SUSPENDED", "REQUEUED", "RESIZING"];

fn verdict(
    all_cached: bool,
    submitted: bool,
    slurm: Option<&SlurmState>,
    failures: &[String],
) -> JobVerdict {
    if all_cached {
        return JobVerdict::Done;
    }
    if !submitted {
        return JobVerdict::NotSubmitted;
    }
    match slurm.map(|s| s.state.as_str()) {
        Some(s) if WAITING.contains(&s) => JobVerdict::Waiting,
        Some("CANCELLED") => JobVerdict::Cancelled,
        Some("COMPLETED") | None if failures.is_empty() => JobVerdict::Unknown,
        _ => JobVerdict::Failed,
    }
}

impl SubmissionStatus {
    /// The status of `rec`'s jobs: `cached(task name)` tells whether the cache holds a task,
    /// `slurm` is what [`query_squeue`] returned for the submitted ids.
    pub fn gather(
        rec: &Submission,
        cached: &dyn Fn(&str) -> bool,
        slurm: Result<BTreeMap<String, SlurmState>, String>,
    ) -> SubmissionStatus {
        let (states, slurm_error) = match slurm {
            Ok(m) => (m, None),
            Err(e) => (BTreeMap::new(), Some(e)),
        };
        let jobs = rec
            .jobs
            .iter()
            .map(|j| {
                let n_cached = j.tasks.iter().filter(|t| cached(t)).count();
                let failures: Vec<String> = std::fs::read_to_string(&j.log)
                    .unwrap_or_default()
                    .lines()
                    .filter(|l| l.starts_with("FAILED "))
                    .map(str::to_string)
                    .collect();
                let slurm = j.job_id.as_ref().and_then(|id| states.get(id)).cloned();
                let verdict = verdict(
                    n_cached == j.tasks.len(),
                    j.job_id.is_some(),
                    slurm.as_ref(),
                    &failures,
                );
                JobStatus {
                    index: j.index,
                    name: j.name.clone(),
                    job_id: j.job_id.clone(),
                    slurm,
                    tasks: j.tasks.len(),
                    cached: n_cached,
                    log: j.log.clone(),
                    failures,
                    verdict,
                }
            })
            .collect();
        SubmissionStatus { jobs, slurm_error }
    }

    /// How many jobs have each verdict.
    pub fn counts(&self) -> BTreeMap<JobVerdict, usize> {
        let mut c = BTreeMap::new();
        for j in &self.jobs {
            *c.entry(j.verdict.clone()).or_insert(0) += 1;
        }
        c
    }

    /// 0: every job done; 3: none failed but some are still queued, running or unknown;
    /// 1: some job failed, was cancelled or was never submitted.
    pub fn exit_code(&self) -> i32 {
        let c = self.counts();
        if [JobVerdict::Failed, JobVerdict::Cancelled, JobVerdict::NotSubmitted]
            .iter()
            .any(|v| c.contains_key(v))
        {
            1
        } else if c.keys().all(|v| *v == JobVerdict::Done) {
            0
        } else {
            3
        }
    }

    /// One line per job (id, verdict with Slurm's state, tasks cached, name), under a failed
    /// job its `FAILED` lines and log path, then a summary with what to do next.
    pub fn render(&self) -> String {
        let mut s = String::new();
        for j in &self.jobs {
            let id = j.job_id.as_deref().unwrap_or("-");
            let slurm = j.slurm.as_ref().map_or(String::new(), |x| {
                if x.reason == "None" {
                    format!(" (Slurm: {})", x.state)
                } else {
                    format!(" (Slurm: {}, {})", x.state, x.reason)
                }
            });
            let verdict = match j.verdict {
                JobVerdict::Done => "done",
                JobVerdict::Waiting => "waiting",
                JobVerdict::Failed => "FAILED",
                JobVerdict::Cancelled => "cancelled",
                JobVerdict::NotSubmitted => "not submitted",
                JobVerdict::Unknown => "unknown",
            };
            let _ = writeln!(
                s,
                "{id:>10}  {verdict}{slurm}  {}/{} task(s) cached  {}",
                j.cached, j.tasks, j.name
            );
            if j.verdict == JobVerdict::Failed {
                for f in &j.failures {
                    let _ = writeln!(s, "{:>12}{f}", "");
                }
                let _ = writeln!(s, "{:>12}log: {}", "", j.log.display());
            }
        }
        if let Some(e) = &self.slurm_error {
            let _ = writeln!(s, "Slurm was not asked ({e}); verdicts from the cache and the logs");
        }
        let c = self.counts();
        let n = |v: JobVerdict| c.get(&v).copied().unwrap_or(0);
        let _ = write!(
            s,
            "{} job(s): {} done, {} waiting, {} failed, {} cancelled, {} not submitted, {} unknown",
            self.jobs.len(),
            n(JobVerdict::Done),
            n(JobVerdict::Waiting),
            n(JobVerdict::Failed),
            n(JobVerdict::Cancelled),
            n(JobVerdict::NotSubmitted),
            n(JobVerdict::Unknown)
        );
        if self.exit_code() == 1 {
            s.push_str("; fix the cause and run `jamflow slurm` again: it submits only what the cache lacks");
        }
        s.push('\n');
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slurm::{Granularity, JobCommand, JobRecord, RECORD_SCHEMA};

    fn record(dir: &Path) -> Submission {
        let job = |index: usize, name: &str, tasks: &[&str], id: Option<&str>| JobRecord {
            index,
            name: name.into(),
            tasks: tasks.iter().map(|t| t.to_string()).collect(),
            cpus: 1,
            after: vec![],
            after_ids: vec![],
            script: dir.join(format!("{index}.sh")),
            log: dir.join(format!("{index}.out")),
            sbatch_args: vec![],
            job_id: id.map(str::to_string),
        };
        Submission {
            schema: RECORD_SCHEMA,
            created_unix: 0,
            pipeline: dir.join("pipeline.yaml"),
            profile: "p".into(),
            cache_dir: dir.join("cache"),
            command: JobCommand { program: "/bin/jamflow".into(), prefix: vec![] },
            sbatch: None,
            granularity: Granularity::Realization,
            targets: vec![],
            dry_run: false,
            cached: vec![],
            queued: BTreeMap::new(),
            jobs: vec![
                job(0, "jam/a+1", &["jam/a", "relax/a"], Some("11")),
                job(1, "jam/b+1", &["jam/b", "shear/b"], Some("12")),
                job(2, "aggregate/s", &["aggregate/s"], Some("13")),
                job(3, "jam/c", &["jam/c"], Some("14")),
                job(4, "jam/d", &["jam/d"], None),
            ],
            complete: false,
            error: None,
        }
    }

    fn st(state: &str, reason: &str) -> SlurmState {
        SlurmState { state: state.into(), reason: reason.into() }
    }

    #[test]
    fn the_cache_then_slurm_then_the_log_decide_and_failures_name_their_log() {
        let tmp = tempfile::tempdir().unwrap();
        let rec = record(tmp.path());
        std::fs::write(
            &rec.jobs[1].log,
            "1 ran, 1 failed\nFAILED shear/b: the packing to shear is not jammed (p_int = 0)\n",
        )
        .unwrap();
        let cached = |t: &str| ["jam/a", "relax/a", "jam/b"].contains(&t);
        let slurm: BTreeMap<String, SlurmState> = [
            ("11".into(), st("COMPLETED", "None")),
            ("12".into(), st("FAILED", "NonZeroExitCode")),
            ("13".into(), st("CANCELLED", "DependencyNeverSatisfied")),
        ]
        .into();
        let s = SubmissionStatus::gather(&rec, &cached, Ok(slurm));
        let verdicts: Vec<JobVerdict> = s.jobs.iter().map(|j| j.verdict.clone()).collect();
        assert_eq!(
            verdicts,
            vec![
                JobVerdict::Done,
                JobVerdict::Failed,
                JobVerdict::Cancelled,
                JobVerdict::Unknown,
                JobVerdict::NotSubmitted
            ]
        );
        assert_eq!(s.exit_code(), 1);
        let text = s.render();
        let log = rec.jobs[1].log.display().to_string();
        assert!(text.contains("        12  FAILED (Slurm: FAILED, NonZeroExitCode)  1/2 task(s) cached  jam/b+1\n"), "{text}");
        assert!(
            text.contains("FAILED shear/b: the packing to shear is not jammed (p_int = 0)\n")
                && text.contains(&format!("log: {log}\n")),
            "{text}"
        );
        assert!(text.contains("cancelled (Slurm: CANCELLED, DependencyNeverSatisfied)"), "{text}");
        assert!(text.ends_with("5 job(s): 1 done, 0 waiting, 1 failed, 1 cancelled, 1 not submitted, 1 unknown; fix the cause and run `jamflow slurm` again: it submits only what the cache lacks\n"), "{text}");

        // Slurm forgot the jobs (or cannot be asked): the failed job is still known by its log.
        let s = SubmissionStatus::gather(&rec, &cached, Err("cannot run squeue: not found".into()));
        assert_eq!(s.jobs[1].verdict, JobVerdict::Failed);
        assert_eq!(s.jobs[2].verdict, JobVerdict::Unknown);
        assert!(s.render().contains("Slurm was not asked (cannot run squeue: not found)"));
    }

    #[test]
    fn an_interrupted_record_takes_its_job_ids_from_jobs_tsv() {
        let tmp = tempfile::tempdir().unwrap();
        let mut rec = record(tmp.path());
        for j in &mut rec.jobs {
            j.job_id = None;
        }
        std::fs::write(tmp.path().join("submission.json"), serde_json::to_vec(&rec).unwrap())
            .unwrap();
        std::fs::write(
            tmp.path().join("jobs.tsv"),
            "11\t0\tjam/a\ts\tl\n11\t0\trelax/a\ts\tl\n12\t1\tjam/b\ts\tl\n",
        )
        .unwrap();
        let back = read_record(tmp.path()).unwrap();
        assert_eq!(back.job_ids(), vec!["11", "12"]);
        assert!(back.jobs[2].job_id.is_none());
    }

    #[test]
    fn exit_codes_say_done_waiting_or_failed() {
        let tmp = tempfile::tempdir().unwrap();
        let mut rec = record(tmp.path());
        rec.jobs.truncate(2);
        let all = |_: &str| true;
        assert_eq!(SubmissionStatus::gather(&rec, &all, Ok(BTreeMap::new())).exit_code(), 0);
        let none = |_: &str| false;
        let running: BTreeMap<String, SlurmState> =
            [("11".into(), st("RUNNING", "None")), ("12".into(), st("PENDING", "Dependency"))]
                .into();
        let s = SubmissionStatus::gather(&rec, &none, Ok(running));
        assert!(s.jobs.iter().all(|j| j.verdict == JobVerdict::Waiting));
        assert_eq!(s.exit_code(), 3);
        assert!(s.render().contains("waiting (Slurm: PENDING, Dependency)"));
    }
}
