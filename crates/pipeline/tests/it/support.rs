//! A stand-in runner and a scratch copy of the test pipeline.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use pipeline::task::{JamParams, RelaxParams};
use pipeline::{
    ExecOptions, InputArtifact, ProgressMode, RunContext, TaskError, TaskKind, TaskRunner, TaskSpec,
};
use serde_json::{json, Value};

/// Stand-in task kinds: deterministic arithmetic on the parameters and inputs, written as
/// JSON with fixed precision.
pub struct StandIn {
    /// Code fingerprint per kind ("v1" unless set).
    pub fingerprints: BTreeMap<TaskKind, String>,
    /// Version of the stand-in analysis; written into analyze outputs, so changing it
    /// changes their bytes (as a real analysis change would).
    pub analyze_version: u32,
    /// Task that fails with an error.
    pub fail_on: Option<String>,
    /// Task that writes half an output and aborts the process.
    pub abort_on: Option<String>,
    /// Task whose output write fails as on a full file system (it writes to /dev/full, which
    /// returns ENOSPC).
    pub full_on: Option<String>,
    /// Sleep per task, milliseconds (to make runs overlap).
    pub sleep_ms: u64,
    /// Append each executed task's name to this file (counts across processes).
    pub log: Option<PathBuf>,
    /// Names of the tasks run by this runner.
    pub runs: Mutex<Vec<String>>,
    /// Cores in use by running tasks now, and the most seen.
    pub busy: AtomicUsize,
    /// The most cores in use at once.
    pub peak: AtomicUsize,
    /// Per run: the task's name, the number of threads of the rayon pool it ran on, the
    /// threads its context granted, and whether no other task was running when it started.
    pub pools: Mutex<Vec<(String, usize, usize, bool)>>,
}

impl Default for StandIn {
    fn default() -> Self {
        StandIn {
            fingerprints: BTreeMap::new(),
            analyze_version: 1,
            fail_on: None,
            abort_on: None,
            full_on: None,
            sleep_ms: 0,
            log: None,
            runs: Mutex::new(Vec::new()),
            busy: AtomicUsize::new(0),
            peak: AtomicUsize::new(0),
            pools: Mutex::new(Vec::new()),
        }
    }
}

/// Read an input's JSON file; errors name the file, as the real task kinds' do.
fn read(input: &InputArtifact, file: &str) -> Result<Value, TaskError> {
    let path = input.file(file);
    let named =
        |e: &dyn std::fmt::Display| -> TaskError { format!("{}: {e}", path.display()).into() };
    serde_json::from_slice(&std::fs::read(&path).map_err(|e| named(&e))?).map_err(|e| named(&e))
}

fn write(out: &Path, file: &str, v: &Value) -> Result<(), TaskError> {
    std::fs::write(out.join(file), serde_json::to_vec_pretty(v)?)?;
    Ok(())
}

fn fixed(x: f64) -> String {
    format!("{x:.12}")
}

impl TaskRunner for StandIn {
    fn code_fingerprint(&self, kind: TaskKind) -> String {
        self.fingerprints.get(&kind).cloned().unwrap_or_else(|| "v1".into())
    }

    fn run(
        &self,
        task: &TaskSpec,
        inputs: &[InputArtifact],
        out: &Path,
        ctx: &RunContext,
    ) -> Result<(), TaskError> {
        let before = self.busy.fetch_add(ctx.threads, Ordering::SeqCst);
        let now = before + ctx.threads;
        self.peak.fetch_max(now, Ordering::SeqCst);
        self.pools.lock().unwrap().push((
            task.name.clone(),
            rayon::current_num_threads(),
            ctx.threads,
            before == 0,
        ));
        let r = self.compute(task, inputs, out);
        self.busy.fetch_sub(ctx.threads, Ordering::SeqCst);
        r?;
        self.runs.lock().unwrap().push(task.name.clone());
        if let Some(log) = &self.log {
            let mut f = std::fs::OpenOptions::new().create(true).append(true).open(log)?;
            f.write_all(format!("{}\n", task.name).as_bytes())?;
        }
        Ok(())
    }
}

impl StandIn {
    fn compute(
        &self,
        task: &TaskSpec,
        inputs: &[InputArtifact],
        out: &Path,
    ) -> Result<(), TaskError> {
        if self.sleep_ms > 0 {
            std::thread::sleep(std::time::Duration::from_millis(self.sleep_ms));
        }
        if self.abort_on.as_deref() == Some(task.name.as_str()) {
            std::fs::write(out.join("partial.json"), b"{\"half\": ")?;
            std::process::abort();
        }
        if self.fail_on.as_deref() == Some(task.name.as_str()) {
            return Err("stand-in failure: minimizer diverged".into());
        }
        if self.full_on.as_deref() == Some(task.name.as_str()) {
            std::fs::write(out.join("partial.json"), b"{\"half\": ")?;
            let full = Path::new("/dev/full");
            std::fs::write(full, b"the rest of the output")
                .map_err(|e| -> TaskError { format!("writing {}: {e}", full.display()).into() })?;
        }
        match task.kind {
            TaskKind::Jam => {
                let p: JamParams = task.params_as()?;
                let phi = 0.60
                    + 0.001 * (p.realization.seed % 7) as f64
                    + 0.0001 * (p.realization.n % 10) as f64;
                let phi = if p.realization.cell == pipeline::study::CellMode::Fixed {
                    phi - 0.005
                } else {
                    phi
                };
                write(
                    out,
                    "packing.json",
                    &json!({"phi": fixed(phi), "p": fixed(p.p_ext), "delta": fixed(p.p_ext * 100.0)}),
                )
            }
            TaskKind::Relax => {
                let p: RelaxParams = task.params_as()?;
                let prev = read(&inputs[0], "packing.json")?;
                let phi: f64 = prev["phi"].as_str().unwrap_or("0").parse()?;
                let p_in: f64 = prev["p"].as_str().unwrap_or("0").parse()?;
                let phi = phi - 20.0 * (p_in - p.p_ext);
                write(
                    out,
                    "packing.json",
                    &json!({"phi": fixed(phi), "p": fixed(p.p_ext), "delta": fixed(p.p_ext * 100.0)}),
                )
            }
            TaskKind::PhiJ => {
                // Least-squares line phi = phi_J + b <delta>; phi_J is the intercept.
                let pts: Vec<(f64, f64)> = inputs
                    .iter()
                    .map(|i| {
                        let v = read(i, "packing.json")?;
                        let d: f64 = v["delta"].as_str().unwrap_or("0").parse()?;
                        let phi: f64 = v["phi"].as_str().unwrap_or("0").parse()?;
                        Ok((d, phi))
                    })
                    .collect::<Result<_, TaskError>>()?;
                let n = pts.len() as f64;
                let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
                let (mx, my) = (sx / n, sy / n);
                let sxx: f64 = pts.iter().map(|(x, _)| (x - mx) * (x - mx)).sum();
                let sxy: f64 = pts.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
                let slope = sxy / sxx;
                write(
                    out,
                    "phi_j.json",
                    &json!({"phi_j": fixed(my - slope * mx), "points": pts.len()}),
                )
            }
            TaskKind::Analyze => {
                let v = read(&inputs[0], "packing.json")?;
                let phi: f64 = v["phi"].as_str().unwrap_or("0").parse()?;
                let theta = task.params["analysis"]["theta_ff_deg"].as_f64().unwrap_or(1.0);
                let t = 0.1 * phi + 0.001 * theta * self.analyze_version as f64;
                write(
                    out,
                    "analysis.json",
                    &json!({"T": fixed(t), "version": self.analyze_version}),
                )
            }
            TaskKind::Shear => {
                let seg = task.params["segment"].as_u64().unwrap_or(0);
                let base = match inputs.get(1) {
                    Some(prev) => {
                        read(prev, "history.json")?["end"].as_str().unwrap_or("0").parse::<f64>()?
                    }
                    None => read(&inputs[0], "packing.json")?["phi"]
                        .as_str()
                        .unwrap_or("0")
                        .parse::<f64>()?,
                };
                write(out, "history.json", &json!({"segment": seg, "end": fixed(base + 1e-4)}))
            }
            TaskKind::AnalyzeShear
            | TaskKind::Aggregate
            | TaskKind::Figure
            | TaskKind::Tables
            | TaskKind::Report => {
                let rows: Vec<String> =
                    inputs.iter().map(|i| format!("{},{}", i.name, &i.output_hash[..16])).collect();
                let file = match task.kind {
                    TaskKind::Figure => {
                        format!("{}.svg", task.params["id"].as_str().unwrap_or("figure"))
                    }
                    TaskKind::Tables => "packings.csv".into(),
                    TaskKind::Report => "REPORT.md".into(),
                    _ => "rows.csv".into(),
                };
                std::fs::write(out.join(file), format!("{}\n{}\n", task.name, rows.join("\n")))?;
                Ok(())
            }
        }
    }
}

/// A scratch copy of `tests/data/good` with its own cache and reports.
pub struct Scratch {
    pub dir: tempfile::TempDir,
}

impl Scratch {
    pub fn new() -> Scratch {
        let dir = tempfile::tempdir().unwrap();
        copy_dir(&data_dir().join("good"), dir.path());
        Scratch { dir }
    }

    pub fn at(path: &Path) -> PathBuf {
        path.join("pipeline.yaml")
    }

    pub fn pipeline(&self) -> PathBuf {
        Scratch::at(self.dir.path())
    }

    pub fn plan(&self, profile: Option<&str>) -> pipeline::Plan {
        pipeline::load(&self.pipeline(), profile).unwrap()
    }

    pub fn cache(&self) -> pipeline::Cache {
        pipeline::Cache::open(self.dir.path().join("cache")).unwrap()
    }

    /// Replace `from` by `to` in a file of the scratch copy (it must occur).
    pub fn edit(&self, file: &str, from: &str, to: &str) {
        let p = self.dir.path().join(file);
        let s = std::fs::read_to_string(&p).unwrap();
        assert!(s.contains(from), "{file} does not contain {from:?}");
        std::fs::write(&p, s.replacen(from, to, 1)).unwrap();
    }
}

/// This test binary run again as a child process that runs only the ignored test `test`
/// (`module::name`), with `env` set: how the crash and signal tests get a real process.
pub fn child_test(test: &str, env: &[(&str, &std::ffi::OsStr)]) -> std::process::Command {
    let mut c = std::process::Command::new(std::env::current_exe().unwrap());
    c.args(["--ignored", "--exact", test, "--test-threads=1", "--nocapture"])
        .stdout(std::process::Stdio::null());
    for (k, v) in env {
        c.env(k, v);
    }
    c
}

pub fn opts(jobs: usize) -> ExecOptions {
    ExecOptions { jobs, progress: ProgressMode::Never, ..Default::default() }
}

pub fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dst = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), dst).unwrap();
        }
    }
}

/// Sorted names, for set comparisons.
pub fn sorted<S: AsRef<str>>(v: impl IntoIterator<Item = S>) -> Vec<String> {
    let mut v: Vec<String> = v.into_iter().map(|s| s.as_ref().to_string()).collect();
    v.sort();
    v
}
