//! Tasks that earlier submissions still have in Slurm's queue, which a new submission must not
//! submit again (after an interrupted submission, or while one is running).
//!
//! An earlier submission is a directory in one of the searched directories (those beside the
//! new submission directory, and `<root>/slurm/`) whose `submission.json` names the same
//! pipeline file, profile and cache. Its accepted jobs are the lines of its `jobs.tsv`, which is
//! appended as each job is accepted, so an interrupted submission lists them too
//! ([`read_record`]). Slurm is asked
//! which of those jobs are still pending or running (`squeue`); a job it does not know any more
//! has ended, and its tasks are either in the cache or missing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::slurm_status::{query_squeue, read_record, WAITING};

/// What the earlier submissions still run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InFlight {
    /// Task name -> id of the queued or running job that has it.
    pub tasks: BTreeMap<String, String>,
    /// Why Slurm could not be asked about the earlier jobs, if it could not (their tasks are then
    /// submitted again).
    pub warning: Option<String>,
}

/// The tasks of earlier submissions of `pipeline` (absolute), `profile` and `cache_dir`
/// (absolute) found in the directories of `search` whose jobs `squeue` reports queued or
/// running.
pub fn in_flight(
    search: &[PathBuf],
    pipeline: &Path,
    profile: &str,
    cache_dir: &Path,
    squeue: &Path,
) -> InFlight {
    let mut earlier: BTreeMap<String, String> = BTreeMap::new();
    for dir in search {
        let Ok(entries) = std::fs::read_dir(dir) else { continue };
        for e in entries.flatten() {
            let d = e.path();
            let Ok(rec) = read_record(&d) else { continue };
            if rec.pipeline == pipeline && rec.profile == profile && rec.cache_dir == cache_dir {
                for j in &rec.jobs {
                    if let Some(id) = &j.job_id {
                        earlier.extend(j.tasks.iter().map(|t| (t.clone(), id.clone())));
                    }
                }
            }
        }
    }
    if earlier.is_empty() {
        return InFlight::default();
    }
    let mut ids: Vec<&str> = earlier.values().map(String::as_str).collect();
    ids.sort_unstable();
    ids.dedup();
    match query_squeue(squeue, &ids) {
        Ok(states) => {
            let live = |id: &String| states.get(id).is_some_and(|s| WAITING.contains(&s.state.as_str()));
            InFlight { tasks: earlier.iter().filter(|(_, id)| live(id)).map(|(t, id)| (t.clone(), id.clone())).collect(), warning: None }
        }
        Err(e) => InFlight {
            tasks: BTreeMap::new(),
            warning: Some(format!("could not ask Slurm whether the {} job(s) of earlier submissions still run ({e}); their tasks that the cache lacks are submitted again", ids.len())),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_an_earlier_submission_slurm_is_not_asked() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::create_dir(tmp.path().join("not-a-submission")).unwrap();
        let none = in_flight(
            &[tmp.path().to_path_buf()],
            Path::new("/p/pipeline.yaml"),
            "quick",
            Path::new("/p/cache"),
            Path::new("/nonexistent/squeue"),
        );
        assert_eq!(none, InFlight::default());
    }
}
