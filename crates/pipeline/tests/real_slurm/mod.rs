//! The real Slurm the tests submit to, chosen by `JAMFLOW_SLURM`:
//! - `local`: the one-node cluster of `scripts/slurm-local.sh`, started (once per test process)
//!   if it is not running; a cluster that does not start fails the test with the script's
//!   output. `.ci/run` sets this, so in CI these tests always run.
//! - `system`: the Slurm already configured for this user (`sbatch`, `squeue` on PATH, its
//!   `SLURM_CONF`); the test directories must be on a file system the nodes share.
//! - unset: the tests print why they are skipped and pass, so `cargo test` needs no Slurm.
//!
//! Shared by the pipeline crate's and the root's tests.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The variable that selects the cluster.
pub const VAR: &str = "JAMFLOW_SLURM";

/// A cluster to submit to.
#[derive(Debug, Clone)]
pub struct RealSlurm {
    /// `SLURM_CONF` for every Slurm client (None: the environment's own).
    pub conf: Option<PathBuf>,
}

/// Job states after which a job does not change any more.
const FINAL: [&str; 9] = [
    "COMPLETED",
    "FAILED",
    "CANCELLED",
    "TIMEOUT",
    "NODE_FAIL",
    "OUT_OF_MEMORY",
    "BOOT_FAIL",
    "DEADLINE",
    "PREEMPTED",
];

fn script() -> PathBuf {
    let mut d = Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf();
    loop {
        let s = d.join("scripts/slurm-local.sh");
        if s.is_file() {
            return s;
        }
        assert!(d.pop(), "scripts/slurm-local.sh not found above {}", env!("CARGO_MANIFEST_DIR"));
    }
}

/// Start the local cluster; its `SLURM_CONF`, or the reason it did not start.
fn start_local() -> Result<PathBuf, String> {
    let s = script();
    let out = Command::new("bash")
        .arg(&s)
        .arg("start")
        .output()
        .map_err(|e| format!("cannot run {}: {e}", s.display()))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report = format!(
        "{} start: {}\nstdout:\n{stdout}\nstderr:\n{}",
        s.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    if !out.status.success() {
        return Err(report);
    }
    stdout
        .lines()
        .find_map(|l| l.strip_prefix("export SLURM_CONF="))
        .map(PathBuf::from)
        .ok_or(report)
}

impl RealSlurm {
    /// The cluster `JAMFLOW_SLURM` asks for, or None (after printing why `test` is skipped).
    /// Panics, loudly, when the local cluster was asked for and does not start.
    pub fn get(test: &str) -> Option<RealSlurm> {
        match std::env::var(VAR).unwrap_or_default().as_str() {
            "" => {
                eprintln!("skipped {test}: no real Slurm asked for; set {VAR}=local to start the one-node cluster of scripts/slurm-local.sh (root, Debian), or {VAR}=system to use the Slurm configured here");
                None
            }
            "system" => Some(RealSlurm { conf: None }),
            "local" => {
                static LOCAL: OnceLock<Result<PathBuf, String>> = OnceLock::new();
                match LOCAL.get_or_init(start_local) {
                    Ok(conf) => Some(RealSlurm { conf: Some(conf.clone()) }),
                    Err(e) => panic!("{VAR}=local but the one-node Slurm did not start:\n{e}"),
                }
            }
            other => panic!("{VAR}={other:?}: expected `local`, `system` or unset"),
        }
    }

    /// A command for a Slurm client (or for jamflow, which runs sbatch) on this cluster.
    pub fn command(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new(program);
        if let Some(conf) = &self.conf {
            c.env("SLURM_CONF", conf);
        }
        c
    }

    /// An `sbatch` for this cluster written into `dir`, for code that runs sbatch itself:
    /// the real one with this cluster's `SLURM_CONF`.
    pub fn sbatch_in(&self, dir: &Path) -> PathBuf {
        let p = dir.join("sbatch");
        let conf = self
            .conf
            .as_ref()
            .map_or(String::new(), |c| format!("export SLURM_CONF='{}'\n", c.display()));
        std::fs::write(&p, format!("#!/bin/sh\n{conf}exec sbatch \"$@\"\n")).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
        p
    }

    /// Slurm's state of each job (`squeue -t all`); jobs Slurm has forgotten are absent.
    pub fn states(&self, ids: &[&str]) -> BTreeMap<String, String> {
        if ids.is_empty() {
            return BTreeMap::new();
        }
        let out = self
            .command("squeue")
            .args(["-h", "-t", "all", "-o", "%i %T", "-j", &ids.join(",")])
            .output()
            .expect("squeue runs");
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| l.split_once(' '))
            .map(|(i, s)| (i.to_string(), s.trim().to_string()))
            .collect()
    }

    /// Wait until every job is in a final state (or forgotten) and return the states; panics
    /// with the queue after `limit`.
    pub fn wait(&self, ids: &[&str], limit: Duration) -> BTreeMap<String, String> {
        let t0 = Instant::now();
        loop {
            let s = self.states(ids);
            if s.values().all(|v| FINAL.contains(&v.as_str())) {
                return s;
            }
            assert!(t0.elapsed() < limit, "jobs {ids:?} not finished after {limit:?}: {s:?}");
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}
