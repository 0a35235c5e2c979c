//! The executor: runs a plan's needed tasks, at most `-j` cores' worth at a time, in
//! dependency order, using and filling the cache.
//!
//! - A task starts when its inputs are done and enough of the `-j` cores are free for its
//!   thread demand ([`TaskRunner::thread_demand`], capped at `-j`). It runs on its own rayon
//!   pool of exactly that many threads (started from a plain dispatch thread that waits for
//!   it), so rayon parallelism inside a task uses the cores reserved for it and no others:
//!   nothing oversubscribes, and tasks do not steal each other's work. A task that
//!   would run alone (nothing else running or ready: the tail of a chain of ladder steps, the
//!   final tables) gets all `-j` cores, since nothing can become ready before it finishes.
//! - Each run records its wall seconds and the CPU seconds of its pool's threads
//!   ([`crate::cputime`]) in the manifest and the slot: CPU time does not count waiting for a
//!   core on a loaded host or a suspended process, so it is the measure of what a task costs.
//! - A task's key is computed when its inputs are done (it contains their output hashes); if
//!   the entry exists the task is a hit and does not run.
//! - A failing (or panicking) task does not stop the others: its dependents are skipped, and
//!   the [`Summary`] lists each failure with its error.
//! - The progress line (a terminal only) shows an ETA from [`crate::estimate`], redone as
//!   tasks finish from the recorded times of this run's finished tasks and the slots', and
//!   corrected by the share of the cores' time that has gone into tasks so far.
//! - Outputs are whatever the runner writes, so they are the same whatever `-j` is as long as
//!   the runner is deterministic; the executor adds nothing order-dependent.
//! - A full file system (a task's or the cache's write failing with ENOSPC or EDQUOT,
//!   [`crate::error::is_storage_full`]) stops the run: that task fails with the error, which
//!   names the path, no task starts after it (the rest is [`Outcome::Deferred`]), running
//!   tasks finish, [`Summary::halted`] says why, and the exit code is 1. No entry is stored
//!   for a task whose writes failed, so a rerun once space is freed resumes where it stopped.
//! - With [`ExecOptions::stop_on_signal`], SIGINT or SIGTERM stops the run: the staging
//!   directories of the running tasks are removed and the process exits with 128 + the
//!   signal's number (130, 143), ending those tasks ([`crate::interrupt`]); completed tasks
//!   are in the cache, so rerunning resumes.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::{mpsc, RwLock};
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::cache::{Cache, KeyIngredients, Manifest, SlotRecord};
use crate::error::{is_storage_full, Error, Result};
use crate::estimate::{Estimator, Eta, Expected};
use crate::explain::{fingerprints, ingredients};
use crate::interrupt::Watch;
use crate::plan::Plan;
use crate::task::{InputArtifact, RunContext, TaskKind, TaskRunner};

/// When to draw progress bars.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ProgressMode {
    /// Only when stderr is a terminal.
    #[default]
    Auto,
    /// Always (on stderr).
    Always,
    /// Never.
    Never,
}

/// Options of [`execute`].
#[derive(Debug, Clone)]
pub struct ExecOptions {
    /// Cores to use (`-j`); 0 means all available.
    pub jobs: usize,
    /// Targets (figure ids, study names, `tables`, task names); empty: everything.
    pub targets: Vec<String>,
    /// Progress display.
    pub progress: ProgressMode,
    /// Copy figure and table outputs into the report directory.
    pub publish: bool,
    /// Use this cache directory instead of the plan's.
    pub cache_dir: Option<PathBuf>,
    /// Use this report directory instead of the plan's.
    pub reports_dir: Option<PathBuf>,
    /// Time budget of the run (`--stop-after`): once this much wall time has passed no task is
    /// started (tasks already running finish and are cached; cached tasks still complete), and
    /// what is left is [`Outcome::Deferred`]. `None`: no budget. Rerunning resumes.
    pub stop_after: Option<Duration>,
    /// Stop on SIGINT and SIGTERM: remove the running tasks' staging directories and end the
    /// process with exit code 128 + the signal ([`crate::interrupt`]). For a program's main
    /// run only (it ends the process); off by default.
    pub stop_on_signal: bool,
}

impl Default for ExecOptions {
    fn default() -> Self {
        ExecOptions {
            jobs: 0,
            targets: Vec::new(),
            progress: ProgressMode::Auto,
            publish: true,
            cache_dir: None,
            reports_dir: None,
            stop_after: None,
            stop_on_signal: false,
        }
    }
}

/// What happened to one task.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Its entry existed.
    Cached,
    /// Another run on the same cache completed it while this one waited for its lock.
    CachedByOther,
    /// It ran, taking this many seconds of wall time.
    Ran {
        /// Wall time, seconds.
        seconds: f64,
        /// CPU time of its threads, seconds (`None` where the clock is missing).
        cpu_seconds: Option<f64>,
    },
    /// It failed with this error.
    Failed {
        /// The error and its causes.
        error: String,
    },
    /// An upstream task failed.
    Skipped {
        /// The failed upstream task.
        failed: String,
    },
    /// Not needed by the targets.
    NotNeeded,
    /// Needed but not started: the run's time budget ([`ExecOptions::stop_after`]) was
    /// reached first (or an upstream task was deferred). A rerun resumes from the cache.
    Deferred,
}

/// One task's result.
#[derive(Debug, Clone)]
pub struct TaskResult {
    /// Task name.
    pub name: String,
    /// Kind.
    pub kind: TaskKind,
    /// Outcome.
    pub outcome: Outcome,
    /// Its cache key, when its inputs were available.
    pub key: Option<String>,
    /// Its output hash, when it completed.
    pub output_hash: Option<String>,
    /// Wall seconds the cache recorded for the run that produced its entry (this run's or an
    /// earlier one's), when it completed.
    pub recorded_seconds: Option<f64>,
    /// CPU seconds likewise, when recorded.
    pub recorded_cpu_seconds: Option<f64>,
}

/// The result of a run, one entry per task in plan order.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Per task, in plan order (task index).
    pub tasks: Vec<TaskResult>,
    /// Wall time of the run, seconds.
    pub seconds: f64,
    /// The error of [`TaskRunner::after_run`], if it failed.
    pub after_run_error: Option<String>,
    /// Why the run stopped starting tasks before the end, other than the time budget: the
    /// file system filled up (the failing task and its error, which names the path).
    pub halted: Option<String>,
}

impl Summary {
    /// Names of the tasks that ran, in plan order.
    pub fn executed(&self) -> Vec<&str> {
        self.tasks
            .iter()
            .filter(|t| matches!(t.outcome, Outcome::Ran { .. }))
            .map(|t| t.name.as_str())
            .collect()
    }

    /// Failed tasks with their errors.
    pub fn failures(&self) -> Vec<(&str, &str)> {
        self.tasks
            .iter()
            .filter_map(|t| match &t.outcome {
                Outcome::Failed { error } => Some((t.name.as_str(), error.as_str())),
                _ => None,
            })
            .collect()
    }

    /// The result of task `name`.
    pub fn get(&self, name: &str) -> Option<&TaskResult> {
        self.tasks.iter().find(|t| t.name == name)
    }

    /// 0 when every needed task completed, 1 when some task failed (or was skipped for it),
    /// 3 when none failed but the time budget left tasks [`Outcome::Deferred`].
    pub fn exit_code(&self) -> i32 {
        if self.halted.is_some()
            || self.after_run_error.is_some()
            || self
                .tasks
                .iter()
                .any(|t| matches!(t.outcome, Outcome::Failed { .. } | Outcome::Skipped { .. }))
        {
            1
        } else if self.deferred() > 0 {
            3
        } else {
            0
        }
    }

    /// Number of tasks left for a later run by the time budget.
    pub fn deferred(&self) -> usize {
        self.tasks.iter().filter(|t| t.outcome == Outcome::Deferred).count()
    }

    /// Totals, then each failure with its error and the number of tasks it skipped.
    pub fn render(&self) -> String {
        let mut ran = 0;
        let mut cached = 0;
        let mut other = 0;
        let mut failed = 0;
        let mut skipped: BTreeMap<&str, usize> = BTreeMap::new();
        let mut wall = 0.0;
        let mut cpu = 0.0;
        for t in &self.tasks {
            match &t.outcome {
                Outcome::Ran { seconds, cpu_seconds } => {
                    ran += 1;
                    wall += seconds;
                    cpu += cpu_seconds.unwrap_or(*seconds);
                }
                Outcome::Cached => cached += 1,
                Outcome::CachedByOther => other += 1,
                Outcome::Failed { .. } => failed += 1,
                Outcome::Skipped { failed } => *skipped.entry(failed.as_str()).or_insert(0) += 1,
                Outcome::NotNeeded | Outcome::Deferred => {}
            }
        }
        let mut s = format!(
            "{ran} ran ({wall:.1} s of task time, {cpu:.1} CPU s), {cached} cached, {other} completed by another run, {failed} failed, {} skipped; {:.1} s wall\n",
            skipped.values().sum::<usize>(),
            self.seconds
        );
        if let Some(why) = &self.halted {
            let left = self.deferred() + skipped.values().sum::<usize>();
            let _ = writeln!(s, "STOPPED: {why}\n         {left} task(s) left; free space, then rerun the same command to resume from the cache");
        } else if self.deferred() > 0 {
            let _ = writeln!(
                s,
                "time budget reached: {} task(s) not started; rerun the same command to resume from the cache",
                self.deferred()
            );
        }
        if let Some(e) = &self.after_run_error {
            let _ = writeln!(s, "FAILED after the run: {e}");
        }
        for (name, err) in self.failures() {
            let _ = writeln!(s, "FAILED {name}: {err}");
            if let Some(k) = skipped.get(name) {
                let _ = writeln!(s, "       {k} dependent task(s) skipped");
            }
        }
        s
    }
}

enum Msg {
    Done { task: usize, key: String, result: Done },
}

enum Done {
    Ran(Manifest, f64, Option<f64>),
    ByOther(Manifest),
    Failed(String),
    /// Failed because the file system is full (or the quota exhausted): the run stops.
    Full(String),
}

/// `Failed`, or `Full` when the error is a full file system.
fn failed(full: bool, error: String) -> Done {
    if full {
        Done::Full(error)
    } else {
        Done::Failed(error)
    }
}

fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        let m = c.to_string();
        if !s.contains(&m) {
            let _ = write!(s, ": {m}");
        }
        cur = c.source();
    }
    s
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "(non-string panic payload)".into()
    }
}

/// Run task `i` into a staging directory and commit it. Commits happen under `stopping`'s
/// read lock; a run stopped by a signal takes the write lock (waiting for commits under way)
/// and sets it, so no entry is committed after the stop begins.
#[allow(clippy::too_many_arguments)]
fn run_one(
    cache: &Cache,
    plan: &Plan,
    runner: &dyn TaskRunner,
    i: usize,
    ing: &KeyIngredients,
    inputs: &[InputArtifact],
    threads: usize,
    stopping: &RwLock<bool>,
) -> Done {
    let key = ing.key();
    let lock = match cache.lock_task(&key) {
        Ok(l) => l,
        Err(e) => return failed(is_storage_full(&e), format!("cannot lock the cache entry: {e}")),
    };
    if let Some(m) = cache.lookup(&key) {
        return Done::ByOther(m);
    }
    let staging = match cache.stage(&key, &lock) {
        Ok(s) => s,
        Err(e) => return failed(is_storage_full(&e), format!("cannot stage the cache entry: {e}")),
    };
    let task = &plan.tasks()[i];
    // The task's own pool: its rayon parallelism runs on exactly the threads reserved for it.
    let pool = match rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(move |k| format!("jamflow-task-{i}-{k}"))
        .build()
    {
        Ok(p) => p,
        Err(e) => {
            cache.abandon(staging);
            return Done::Failed(format!("cannot start the task's {threads} thread(s): {e}"));
        }
    };
    let t0 = Instant::now();
    let cpu0 = pool.broadcast(|_| crate::cputime::thread_cpu_seconds());
    let r = pool.install(|| {
        catch_unwind(AssertUnwindSafe(|| {
            runner.run(task, inputs, &staging.out_dir(), &RunContext { threads })
        }))
    });
    let cpu1 = pool.broadcast(|_| crate::cputime::thread_cpu_seconds());
    let secs = t0.elapsed().as_secs_f64();
    let cpu: Option<f64> =
        cpu0.iter().zip(&cpu1).map(|(a, b)| Some(b.as_ref()? - a.as_ref()?)).sum();
    match r {
        Ok(Ok(())) => {
            let stopped = stopping.read().unwrap_or_else(|p| p.into_inner());
            if *stopped {
                cache.abandon(staging);
                return Done::Failed("stopped by a signal before its outputs were stored".into());
            }
            match cache.commit(staging, ing, secs, cpu) {
                Ok(m) => Done::Ran(m, secs, cpu),
                Err(e) => failed(is_storage_full(&e), format!("storing outputs: {e}")),
            }
        }
        Ok(Err(e)) => {
            cache.abandon(staging);
            failed(is_storage_full(e.as_ref()), error_chain(e.as_ref()))
        }
        Err(p) => {
            cache.abandon(staging);
            Done::Failed(format!("panicked: {}", panic_message(p.as_ref())))
        }
    }
}

/// Copy a completed task's outputs to `dir` (each file through a temp file and a rename).
fn publish(cache: &Cache, key: &str, m: &Manifest, dir: &Path) -> Result<()> {
    for f in &m.files {
        let src = cache.entry_dir(key).join("out").join(&f.path);
        let dst = dir.join(&f.path);
        if let Some(p) = dst.parent() {
            std::fs::create_dir_all(p).map_err(|e| Error::io(p, e))?;
        }
        let bytes = std::fs::read(&src).map_err(|e| Error::io(&src, e))?;
        crate::cache::write_atomic(&dst, &bytes)?;
    }
    Ok(())
}

struct Ui {
    mp: Option<MultiProgress>,
    main: ProgressBar,
    bars: HashMap<usize, ProgressBar>,
    /// Only while progress is shown (nothing else reads it).
    eta: Option<EtaState>,
    jobs: usize,
}

/// The ETA's inputs: each task's recorded task-seconds (its slot's at the start, replaced by
/// its run in this run as it finishes), and the estimate made from them, redone as tasks
/// finish ([`EtaState::REFRESH`]) so that a first run on an empty cache gets one from its own
/// finished tasks.
struct EtaState {
    estimator: Estimator,
    own: Vec<Option<f64>>,
    expected: Vec<Expected>,
    /// Recorded tasks at the last estimate, and when it was made.
    at: (usize, Option<Instant>),
    recorded: usize,
    /// Task-seconds of the tasks run in this run, and when the first one started.
    ran: f64,
    started: Option<Instant>,
}

impl EtaState {
    /// Re-estimate at most this often, unless the number of timed tasks grew by a quarter.
    const REFRESH: Duration = Duration::from_secs(1);

    fn new(plan: &Plan, own: Vec<Option<f64>>) -> EtaState {
        let estimator = Estimator::new(plan);
        let expected = estimator.estimate(&own);
        let recorded = own.iter().flatten().count();
        EtaState {
            estimator,
            own,
            expected,
            at: (recorded, Some(Instant::now())),
            recorded,
            ran: 0.0,
            started: None,
        }
    }

    /// Task `i` completed with `seconds` task-seconds recorded, its run in this run if `ran`.
    fn record(&mut self, i: usize, seconds: f64, ran: bool) {
        if ran {
            self.ran += seconds;
        }
        if self.own[i].is_none() {
            self.recorded += 1;
        }
        self.own[i] = Some(seconds);
        if self.recorded >= self.at.0 + self.at.0.div_ceil(4)
            || self.at.1.is_none_or(|t| t.elapsed() >= Self::REFRESH)
        {
            self.refresh();
        }
    }

    fn refresh(&mut self) {
        self.expected = self.estimator.estimate(&self.own);
        self.at = (self.recorded, Some(Instant::now()));
    }
}

impl Ui {
    fn new(mode: ProgressMode, total: u64, plan: &Plan, cache: &Cache, jobs: usize) -> Ui {
        let on = match mode {
            ProgressMode::Auto => std::io::stderr().is_terminal(),
            ProgressMode::Always => true,
            ProgressMode::Never => false,
        };
        if !on {
            return Ui {
                mp: None,
                main: ProgressBar::hidden(),
                bars: HashMap::new(),
                eta: None,
                jobs,
            };
        }
        // Recorded times from the slots; this run's completions are added as they finish.
        let own: Vec<Option<f64>> =
            plan.tasks().iter().map(|t| cache.slot(&t.name).map(|r| r.task_seconds())).collect();
        let eta = Some(EtaState::new(plan, own));
        let mp = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
        let main = mp.add(ProgressBar::new(total));
        main.set_style(
            ProgressStyle::with_template("{bar:30.cyan/blue} {pos}/{len} {msg}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        Ui { mp: Some(mp), main, bars: HashMap::new(), eta, jobs }
    }

    fn start(&mut self, i: usize, name: &str) {
        if let Some(e) = &mut self.eta {
            e.started.get_or_insert_with(Instant::now);
        }
        if let Some(mp) = &self.mp {
            let b = mp.add(ProgressBar::new_spinner());
            b.set_style(
                ProgressStyle::with_template("  {spinner} {elapsed:>4} {msg}")
                    .expect("valid template"),
            );
            b.set_message(name.to_string());
            b.enable_steady_tick(Duration::from_millis(250));
            self.bars.insert(i, b);
        }
    }

    fn finish(&mut self, i: usize) {
        if let Some(b) = self.bars.remove(&i) {
            b.finish_and_clear();
            if let Some(mp) = &self.mp {
                mp.remove(&b);
            }
        }
    }

    /// Task `i` completed in this run with `seconds` task-seconds recorded (its run, or the
    /// entry of a hit whose slot had no time): an input to the estimate of the tasks left.
    fn timed(&mut self, i: usize, seconds: f64, ran: bool) {
        if let Some(e) = &mut self.eta {
            if ran || e.own[i].is_none() {
                e.record(i, seconds, ran);
            }
        }
    }

    /// Update the totals line; the ETA is the expected work left over the cores
    /// ([`crate::estimate::Eta`]), with how many of the tasks left are estimated on each basis.
    fn update(
        &self,
        done: u64,
        running: &HashMap<usize, Instant>,
        pending: usize,
        failed: usize,
        left: &[usize],
    ) {
        let Some(e) = &self.eta else { return };
        self.main.set_position(done);
        let elapsed = |i: &usize| running.get(i).map(|t0| t0.elapsed().as_secs_f64());
        let wall = e.started.map_or(0.0, |t| t.elapsed().as_secs_f64());
        let efficiency = crate::estimate::efficiency(
            e.ran,
            running.keys().filter_map(elapsed).sum(),
            self.jobs,
            wall,
        );
        let eta = Eta::of(&e.expected, left, |i| elapsed(&i), self.jobs, efficiency);
        self.main.set_message(format!(
            "done · {} running · {pending} pending · {failed} failed · {}",
            running.len(),
            eta.render()
        ));
    }

    fn close(&mut self) {
        for (_, b) in self.bars.drain() {
            b.finish_and_clear();
        }
        self.main.finish_and_clear();
    }
}

/// A signal stops the run ([`ExecOptions::stop_on_signal`]): no commit may start (waiting for
/// those under way), the running tasks' staging directories are removed, and the process ends
/// with 128 + the signal, which ends the running tasks too.
#[allow(clippy::too_many_arguments)]
fn stop_by_signal(
    sig: i32,
    stopping: &RwLock<bool>,
    ui: &mut Ui,
    cache: &Cache,
    plan: &Plan,
    running: &HashMap<usize, Instant>,
    keys: &[Option<String>],
    finished: u64,
) -> ! {
    let mut closed = stopping.write().unwrap_or_else(|p| p.into_inner());
    *closed = true;
    ui.close();
    let mut names: Vec<&str> = running.keys().map(|&i| plan.tasks()[i].name.as_str()).collect();
    names.sort_unstable();
    let removed: usize = running
        .keys()
        .filter_map(|&i| keys[i].as_deref())
        .map(|k| cache.discard_own_staging(k))
        .sum();
    eprintln!(
        "interrupted by {}: stopped {} running task(s){} and removed {removed} staging director{} in {}; {finished} task(s) had completed (they are in the cache); rerun the same command to resume",
        crate::interrupt::name(sig),
        names.len(),
        if names.is_empty() { String::new() } else { format!(" ({})", names.join(", ")) },
        if removed == 1 { "y" } else { "ies" },
        cache.root().join("tmp").display(),
    );
    std::process::exit(crate::interrupt::exit_code(sig))
}

/// Run the tasks `opts.targets` need (all when empty). Errors only for an unusable cache or
/// an unknown target; task failures are in the [`Summary`].
pub fn execute(plan: &Plan, runner: &dyn TaskRunner, opts: &ExecOptions) -> Result<Summary> {
    let t_start = Instant::now();
    let cache = Cache::open(opts.cache_dir.clone().unwrap_or_else(|| plan.cache_dir.clone()))?;
    let reports = opts.reports_dir.clone().unwrap_or_else(|| plan.reports_dir.clone());
    let _run = cache.run_lock()?;
    let need = plan.needed(&opts.targets)?;
    let jobs = if opts.jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        opts.jobs
    };
    let fps = fingerprints(runner);
    let n = plan.tasks().len();
    let rank: Vec<usize> = {
        let mut r = vec![0; n];
        for (k, &i) in plan.order().iter().enumerate() {
            r[i] = k;
        }
        r
    };
    let mut remaining: Vec<usize> = (0..n).map(|i| plan.deps(i).len()).collect();
    let mut done: Vec<Option<(String, Manifest)>> = vec![None; n];
    let mut outcome: Vec<Option<Outcome>> =
        (0..n).map(|i| if need[i] { None } else { Some(Outcome::NotNeeded) }).collect();
    let mut keys: Vec<Option<String>> = vec![None; n];
    let mut ready: BTreeSet<(usize, usize)> =
        (0..n).filter(|&i| need[i] && remaining[i] == 0).map(|i| (rank[i], i)).collect();

    let total = need.iter().filter(|&&x| x).count();
    let mut ui = Ui::new(opts.progress, total as u64, plan, &cache, jobs);

    let (tx, rx) = mpsc::channel::<Msg>();
    let mut running: HashMap<usize, Instant> = HashMap::new();
    let mut demand_of: HashMap<usize, usize> = HashMap::new();
    let mut free = jobs;
    let mut finished = 0u64;
    let mut failed = 0usize;
    // Set when the file system fills up: nothing starts after it.
    let mut halted: Option<String> = None;
    let stopping = RwLock::new(false);
    let watch = if opts.stop_on_signal {
        Some(Watch::start().map_err(|e| Error::io("<signal handlers>", e))?)
    } else {
        None
    };

    // Record a completion and release dependents.
    let complete = |i: usize,
                    key: String,
                    m: Manifest,
                    oc: Outcome,
                    done: &mut Vec<Option<(String, Manifest)>>,
                    outcome: &mut Vec<Option<Outcome>>,
                    remaining: &mut Vec<usize>,
                    ready: &mut BTreeSet<(usize, usize)>,
                    ing: &KeyIngredients,
                    halted: &mut Option<String>| {
        let t = &plan.tasks()[i];
        let mut oc = oc;
        let rec = SlotRecord {
            ingredients: ing.clone(),
            key: key.clone(),
            output_hash: m.output_hash.clone(),
            seconds: m.seconds,
            cpu_seconds: m.cpu_seconds,
        };
        // The slot record only explains misses and times runs; failing to write it loses no result.
        let _ = cache.record_slot(&rec);
        if let (true, Some(sub)) = (opts.publish, &t.publish) {
            if let Err(e) = publish(&cache, &key, &m, &reports.join(sub)) {
                let error = format!("publishing to {}: {e}", reports.join(sub).display());
                if is_storage_full(&e) && halted.is_none() {
                    *halted = Some(format!("the file system is full: {} failed: {error}", t.name));
                }
                oc = Outcome::Failed { error };
            }
        }
        let ok = !matches!(oc, Outcome::Failed { .. });
        outcome[i] = Some(oc);
        done[i] = Some((key, m));
        if ok {
            for &j in plan.dependents(i) {
                if need[j] {
                    remaining[j] -= plan.deps(j).iter().filter(|&&d| d == i).count();
                    if remaining[j] == 0 {
                        ready.insert((rank[j], j));
                    }
                }
            }
        }
        ok
    };
    let skip_downstream = |i: usize, outcome: &mut Vec<Option<Outcome>>| -> usize {
        let mut stack: Vec<usize> = plan.dependents(i).to_vec();
        let mut k = 0;
        while let Some(j) = stack.pop() {
            if need[j] && outcome[j].is_none() {
                outcome[j] = Some(Outcome::Skipped { failed: plan.tasks()[i].name.clone() });
                k += 1;
                stack.extend(plan.dependents(j).iter().copied());
            }
        }
        k
    };

    // One dispatch thread per running task; it waits while the task runs on its own pool.
    std::thread::scope(|scope| loop {
        let mut deferred = Vec::new();
        while let Some((r, i)) = ready.pop_first() {
            if let Some(sig) = watch.as_ref().and_then(Watch::received) {
                stop_by_signal(sig, &stopping, &mut ui, &cache, plan, &running, &keys, finished);
            }
            if halted.is_some() {
                // The file system is full: start nothing more (a rerun resumes).
                outcome[i] = Some(Outcome::Deferred);
                continue;
            }
            let hashes: Vec<String> = plan
                .deps(i)
                .iter()
                .map(|&d| done[d].as_ref().expect("inputs are done").1.output_hash.clone())
                .collect();
            let ing = ingredients(plan, i, &fps[&plan.tasks()[i].kind], &hashes);
            let key = ing.key();
            keys[i] = Some(key.clone());
            if let Some(m) = cache.lookup(&key) {
                ui.timed(i, m.task_seconds(), false);
                let ok = complete(
                    i,
                    key,
                    m,
                    Outcome::Cached,
                    &mut done,
                    &mut outcome,
                    &mut remaining,
                    &mut ready,
                    &ing,
                    &mut halted,
                );
                finished += 1;
                if !ok {
                    failed += 1;
                    finished += skip_downstream(i, &mut outcome) as u64;
                }
                continue;
            }
            if opts.stop_after.is_some_and(|b| t_start.elapsed() >= b) {
                // Over budget: start nothing new; the task (and so its dependents) is deferred.
                outcome[i] = Some(Outcome::Deferred);
                continue;
            }
            let demand = runner.thread_demand(&plan.tasks()[i]).clamp(1, jobs);
            if demand > free {
                deferred.push((r, i));
                continue;
            }
            // A task that would run alone (nothing else running, ready or waiting for cores)
            // gets every core: nothing can become ready before it finishes, so no other task
            // waits for them. Results do not depend on the thread count.
            let demand = if running.is_empty() && ready.is_empty() && deferred.is_empty() {
                jobs
            } else {
                demand
            };
            free -= demand;
            demand_of.insert(i, demand);
            running.insert(i, Instant::now());
            ui.start(i, &plan.tasks()[i].name);
            let inputs: Vec<InputArtifact> = plan
                .deps(i)
                .iter()
                .map(|&d| {
                    let (k, m) = done[d].as_ref().expect("inputs are done");
                    let t = &plan.tasks()[d];
                    InputArtifact {
                        name: t.name.clone(),
                        kind: t.kind,
                        params: t.params.clone(),
                        dir: cache.entry_dir(k).join("out"),
                        output_hash: m.output_hash.clone(),
                        files: m.files.iter().map(|f| f.path.clone()).collect(),
                    }
                })
                .collect();
            let (tx, tx_spawn, key_spawn) = (tx.clone(), tx.clone(), key.clone());
            let (cache, stopping) = (&cache, &stopping);
            let spawned = std::thread::Builder::new()
                .name(format!("jamflow-dispatch-{i}"))
                .spawn_scoped(scope, move || {
                    let result = run_one(cache, plan, runner, i, &ing, &inputs, demand, stopping);
                    let _ = tx.send(Msg::Done { task: i, key, result });
                });
            if let Err(e) = spawned {
                // Reported like any failure: its dependents are skipped, the others go on.
                let _ = tx_spawn.send(Msg::Done {
                    task: i,
                    key: key_spawn,
                    result: Done::Failed(format!("cannot start a thread for the task: {e}")),
                });
            }
        }
        ready.extend(deferred);
        let left: Vec<usize> = (0..n).filter(|&i| need[i] && outcome[i].is_none()).collect();
        ui.update(finished, &running, left.len() - running.len(), failed, &left);
        if let Some(sig) = watch.as_ref().and_then(Watch::received) {
            stop_by_signal(sig, &stopping, &mut ui, &cache, plan, &running, &keys, finished);
        }
        if running.is_empty() {
            debug_assert!(ready.is_empty(), "a ready task always fits when nothing runs");
            break;
        }
        match rx.recv_timeout(Duration::from_millis(250)) {
            Ok(Msg::Done { task: i, key, result }) => {
                running.remove(&i);
                free += demand_of.remove(&i).unwrap_or(1);
                ui.finish(i);
                finished += 1;
                let hashes: Vec<String> = plan
                    .deps(i)
                    .iter()
                    .map(|&d| done[d].as_ref().expect("inputs are done").1.output_hash.clone())
                    .collect();
                let ing = ingredients(plan, i, &fps[&plan.tasks()[i].kind], &hashes);
                let ok = match result {
                    Done::Ran(m, secs, cpu) => {
                        ui.timed(i, cpu.unwrap_or(secs), true);
                        complete(
                            i,
                            key,
                            m,
                            Outcome::Ran { seconds: secs, cpu_seconds: cpu },
                            &mut done,
                            &mut outcome,
                            &mut remaining,
                            &mut ready,
                            &ing,
                            &mut halted,
                        )
                    }
                    Done::ByOther(m) => {
                        ui.timed(i, m.task_seconds(), false);
                        complete(
                            i,
                            key,
                            m,
                            Outcome::CachedByOther,
                            &mut done,
                            &mut outcome,
                            &mut remaining,
                            &mut ready,
                            &ing,
                            &mut halted,
                        )
                    }
                    Done::Failed(error) => {
                        outcome[i] = Some(Outcome::Failed { error });
                        false
                    }
                    Done::Full(error) => {
                        halted.get_or_insert_with(|| {
                            format!(
                                "the file system is full: {} failed: {error}",
                                plan.tasks()[i].name
                            )
                        });
                        outcome[i] = Some(Outcome::Failed { error });
                        false
                    }
                };
                if !ok {
                    failed += 1;
                    finished += skip_downstream(i, &mut outcome) as u64;
                    if let Some(mp) = &ui.mp {
                        if let Some(Outcome::Failed { error }) = &outcome[i] {
                            let _ = mp.println(format!("FAILED {}: {error}", plan.tasks()[i].name));
                        }
                    }
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    });
    ui.close();
    // From here a signal has its default action again: what is left only reads the cache
    // and publishes the machine times.
    drop(watch);

    let tasks = plan
        .tasks()
        .iter()
        .enumerate()
        .map(|(i, t)| TaskResult {
            name: t.name.clone(),
            kind: t.kind,
            // A needed task with no outcome never became ready: an upstream task was deferred.
            outcome: outcome[i].clone().unwrap_or(if need[i] {
                Outcome::Deferred
            } else {
                Outcome::NotNeeded
            }),
            key: keys[i].clone(),
            output_hash: done[i].as_ref().map(|(_, m)| m.output_hash.clone()),
            recorded_seconds: done[i].as_ref().map(|(_, m)| m.seconds),
            recorded_cpu_seconds: done[i].as_ref().and_then(|(_, m)| m.cpu_seconds),
        })
        .collect();
    let mut summary =
        Summary { tasks, seconds: t_start.elapsed().as_secs_f64(), after_run_error: None, halted };
    if opts.publish && summary.halted.is_none() {
        summary.after_run_error =
            runner.after_run(plan, &summary, &reports).err().map(|e| error_chain(e.as_ref()));
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::Basis;
    use crate::task::TaskSpec;

    /// A first run's ETA state: nothing is estimated before a task finishes, and the first
    /// finished task prices its like tasks at once (re-estimates are then spaced out by the
    /// growth of the timed tasks and by time, which this test does not depend on).
    #[test]
    fn the_eta_is_re_estimated_as_tasks_finish() {
        let names = [
            "jam/sphere/N20/seed1/variable",
            "jam/sphere/N20/seed2/variable",
            "relax/sphere/N20/seed1/variable/step1",
        ];
        let kinds = [TaskKind::Jam, TaskKind::Jam, TaskKind::Relax];
        let tasks: Vec<TaskSpec> = names
            .iter()
            .zip(kinds)
            .map(|(n, k)| TaskSpec::new(*n, k, &serde_json::json!({ "name": n })))
            .collect();
        let plan = Plan::from_tasks(tasks, vec![vec![], vec![], vec![0]], BTreeMap::new()).unwrap();
        let mut eta = EtaState::new(&plan, vec![None; 3]);
        assert!(eta.expected.iter().all(|e| e.basis == Basis::Unknown));
        eta.record(0, 4.0, true);
        assert_eq!(eta.expected[1], Expected { seconds: Some(4.0), basis: Basis::Like });
        assert_eq!(eta.expected[2].basis, Basis::Unknown);
        let left = [1, 2];
        assert_eq!(
            Eta::of(&eta.expected, &left, |_| None, 2, 1.0).render(),
            "ETA 2s (1 like · 1 untimed)"
        );
    }
}
