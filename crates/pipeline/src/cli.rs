//! Glue for the `jamflow` subcommands `check`, `plan`, `dag`, `run`, `cache verify` and
//! `cache gc`, so the binary only parses arguments and supplies the runner. Each function
//! writes its report to `out` and returns the process exit code (0 ok, 1 some task failed or
//! the cache is damaged); bad input is an `Err` with [`Error::is_bad_input`] true (exit 2).

use std::collections::HashSet;
use std::io::Write;
use std::path::Path;

use crate::cache::Cache;
use crate::error::{Diagnostics, Error, Result};
use crate::exec::{execute, ExecOptions};
use crate::plan::Plan;
use crate::task::TaskRunner;

fn w(out: &mut dyn Write, s: &str) -> Result<()> {
    out.write_all(s.as_bytes()).map_err(|e| Error::io("<stdout>", e))
}

/// Largest `-j` (cores) a run accepts: the executor starts that many worker threads.
pub const MAX_JOBS: usize = 1024;

/// What to do about a damaged cache entry (printed with `cache verify`'s reports and with run
/// failures that name a file in the cache).
pub const VERIFY_HINT: &str = "`jamflow cache verify` re-hashes every entry and `jamflow cache verify --fix` removes damaged ones (they rerun)";

/// Open the plan's cache; when [`crate::resolve::CACHE_DIR_ENV`] named it, errors say so.
pub fn open_cache(plan: &Plan) -> Result<Cache> {
    Cache::open(&plan.cache_dir).map_err(|e| {
        match std::env::var_os(crate::resolve::CACHE_DIR_ENV) {
            Some(_) => Error::EnvCacheDir {
                var: crate::resolve::CACHE_DIR_ENV,
                dir: plan.cache_dir.clone(),
                error: Box::new(e),
            },
            None => e,
        }
    })
}

/// Every profile of the pipeline, loaded (all problems of all profiles reported at once).
pub fn load_all(pipeline: &Path) -> Result<Vec<Plan>> {
    let first = crate::load(pipeline, None)?;
    let mut plans = Vec::new();
    let mut diags = Vec::new();
    for p in first.profiles.clone() {
        if p == first.profile {
            continue;
        }
        match crate::load(pipeline, Some(&p)) {
            Ok(plan) => plans.push(plan),
            Err(Error::Invalid(d)) => diags.extend(d.0),
            Err(e) => return Err(e),
        }
    }
    if !diags.is_empty() {
        let mut d = Diagnostics(diags);
        d.normalize();
        return Err(Error::Invalid(d));
    }
    plans.insert(0, first);
    Ok(plans)
}

/// `jamflow check`: validate the pipeline and its studies in every profile without running.
pub fn check(pipeline: &Path, out: &mut dyn Write) -> Result<i32> {
    let plans = load_all(pipeline)?;
    for p in &plans {
        let counts: Vec<String> = p.counts().iter().map(|(k, n)| format!("{n} {k}")).collect();
        w(
            out,
            &format!(
                "profile {}: {} studies, {} tasks ({})\n",
                p.profile,
                p.studies.len(),
                p.tasks().len(),
                counts.join(", ")
            ),
        )?;
    }
    w(out, &format!("{}: ok\n", pipeline.display()))?;
    Ok(0)
}

/// `jamflow plan` (and `run --dry-run`): every needed task, cached or to run, and why.
pub fn plan(
    pipeline: &Path,
    profile: Option<&str>,
    targets: &[String],
    runner: &dyn TaskRunner,
    all: bool,
    out: &mut dyn Write,
) -> Result<i32> {
    let plan = crate::load(pipeline, profile)?;
    let cache = open_cache(&plan)?;
    let e = plan.explain(&cache, runner, targets)?;
    w(out, &format!("profile {} · cache {}\n", plan.profile, plan.cache_dir.display()))?;
    w(out, &e.render(all))?;
    Ok(0)
}

/// `jamflow dag --dot`: Graphviz of the plan, coloured by cache state when a runner is given.
pub fn dag(
    pipeline: &Path,
    profile: Option<&str>,
    targets: &[String],
    runner: Option<&dyn TaskRunner>,
    out: &mut dyn Write,
) -> Result<i32> {
    let plan = crate::load(pipeline, profile)?;
    let e = match runner {
        Some(r) => Some(plan.explain(&open_cache(&plan)?, r, targets)?),
        None => None,
    };
    w(out, &plan.dot(e.as_ref(), targets)?)?;
    Ok(0)
}

/// `jamflow run`: execute (or explain, with `dry_run`) and print the summary.
pub fn run(
    pipeline: &Path,
    profile: Option<&str>,
    runner: &dyn TaskRunner,
    opts: &ExecOptions,
    dry_run: bool,
    out: &mut dyn Write,
) -> Result<i32> {
    if dry_run {
        return plan(pipeline, profile, &opts.targets, runner, false, out);
    }
    let plan = crate::load(pipeline, profile)?;
    if opts.cache_dir.is_none() {
        open_cache(&plan)?;
    }
    let s = execute(&plan, runner, opts)?;
    w(out, &s.render())?;
    // A task that failed reading a file of the cache may have read a damaged entry.
    let entries = plan.cache_dir.join("entries").display().to_string();
    if s.tasks.iter().any(|t| matches!(&t.outcome, crate::exec::Outcome::Failed { error } if error.contains(&entries))) {
        w(out, &format!("a failure names a file in the cache, whose entry may be damaged: {VERIFY_HINT}\n"))?;
    }
    Ok(s.exit_code())
}

/// `jamflow cache verify [--fix]`: re-hash every entry; with `fix`, remove damaged ones.
pub fn cache_verify(pipeline: &Path, fix: bool, out: &mut dyn Write) -> Result<i32> {
    let plan = crate::load(pipeline, None)?;
    let cache = open_cache(&plan)?;
    let rep = cache.verify()?;
    for (k, why) in &rep.damaged {
        w(out, &format!("DAMAGED {k}: {why}\n"))?;
    }
    w(
        out,
        &format!(
            "{} entries checked, {} damaged, {} staging directories of interrupted runs\n",
            rep.checked,
            rep.damaged.len(),
            rep.stale_staging
        ),
    )?;
    if !fix && !rep.damaged.is_empty() {
        w(out, "run `jamflow cache verify --fix` to remove the damaged entries; they rerun next time\n")?;
    }
    if fix && !rep.damaged.is_empty() {
        let keys: Vec<String> = rep.damaged.iter().map(|(k, _)| k.clone()).collect();
        cache.remove_entries(&keys)?;
        w(out, &format!("removed {} damaged entries; they will rerun\n", keys.len()))?;
        return Ok(0);
    }
    Ok(if rep.damaged.is_empty() { 0 } else { 1 })
}

/// `jamflow cache gc [--dry-run]`: remove entries that no profile's plan references (cached
/// tasks, and the last entry of each task that waits on an upstream rerun).
pub fn cache_gc(
    pipeline: &Path,
    runner: &dyn TaskRunner,
    dry_run: bool,
    out: &mut dyn Write,
) -> Result<i32> {
    let plans = load_all(pipeline)?;
    let cache = open_cache(&plans[0])?;
    let mut keep = HashSet::new();
    for p in &plans {
        keep.extend(p.explain(&cache, runner, &[])?.reusable_keys());
    }
    let rep = cache.gc(&keep, dry_run)?;
    let verb = if dry_run { "would remove" } else { "removed" };
    w(
        out,
        &format!(
            "kept {} entries; {verb} {} entries ({:.1} MB) and {} staging directories\n",
            rep.kept,
            rep.removed.len(),
            rep.bytes as f64 / 1e6,
            rep.staging
        ),
    )?;
    Ok(0)
}
