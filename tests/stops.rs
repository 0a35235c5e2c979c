//! A run that cannot finish: its cache's file system fills up (a small tmpfs), or it gets
//! SIGINT or SIGTERM. Each stops with a clear message, leaves the cache with no incomplete
//! entry and no staging directory, and the same command then resumes to the end.
//!
//! The tmpfs test mounts one (root only): without the permission it says so and passes, unless
//! `CI` is set, where it must run. The executor's own tests (crates/pipeline/tests/it/stops.rs)
//! cover the same with an injected ENOSPC (/dev/full) on any machine.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{jamflow, text, tiny_setup};

fn jamflow_env(dir: &Path, args: &[&str], cache: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .current_dir(dir)
        .args(args)
        .env("JAMFLOW_CACHE_DIR", cache)
        .output()
        .expect("jamflow runs")
}

/// Entry directories of a cache, sorted.
fn entries(cache: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(cache.join("entries"))
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn staging(cache: &Path) -> Vec<String> {
    std::fs::read_dir(cache.join("tmp"))
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect()
}

/// Bytes a tmpfs needs for the files below `dir` (whole pages per file).
fn pages_bytes(dir: &Path) -> u64 {
    let mut total = 0;
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            total += pages_bytes(&p);
        } else {
            total += e.metadata().map_or(0, |m| m.len().div_ceil(4096) * 4096);
        }
    }
    total
}

/// A tmpfs mounted for the test, unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, bytes: u64) -> Result<Tmpfs, String> {
        std::fs::create_dir_all(dir).unwrap();
        let o = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={bytes}"), "tmpfs"])
            .arg(dir)
            .output()
            .map_err(|e| e.to_string())?;
        if !o.status.success() {
            return Err(String::from_utf8_lossy(&o.stderr).trim().to_string());
        }
        Ok(Tmpfs(dir.to_path_buf()))
    }

    fn resize(&self, bytes: u64) {
        let o = Command::new("mount")
            .args(["-o", &format!("remount,size={bytes}")])
            .arg(&self.0)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_stops_the_run_with_the_path_and_a_rerun_resumes_once_space_is_freed() {
    // The whole run on an ordinary disk first: its cache's size and keys.
    let reference = tiny_setup();
    let o = jamflow(reference.path(), &["run", "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let ref_cache = reference.path().join("cache");
    let need = pages_bytes(&ref_cache);

    let d = tiny_setup();
    let mnt = d.path().join("small-disk");
    // Room for about half of the cache: the run fills it part of the way through.
    let fs = match Tmpfs::mount(&mnt, need / 2) {
        Ok(fs) => fs,
        Err(e) if std::env::var_os("CI").is_none() => {
            eprintln!("skipped: cannot mount a tmpfs here ({e}); run as root to test a full disk (CI does)");
            return;
        }
        Err(e) => panic!("CI must be able to mount a tmpfs for this test: {e}"),
    };
    let cache = mnt.join("cache");
    let o = jamflow_env(d.path(), &["run", "--quiet"], &cache);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(out.contains("STOPPED: the file system is full"), "{out}");
    assert!(out.contains("No space left on device"), "{out}");
    assert!(
        out.contains(&mnt.display().to_string()),
        "the error names the path on the full disk\n{out}"
    );
    // What is stored is complete and intact; nothing half-written is left.
    let stored = entries(&cache);
    assert!(
        !stored.is_empty() && stored.len() < entries(&ref_cache).len(),
        "{} of {} entries\n{out}",
        stored.len(),
        entries(&ref_cache).len()
    );
    assert!(staging(&cache).is_empty(), "{:?}", staging(&cache));
    let v = jamflow_env(d.path(), &["cache", "verify"], &cache);
    assert_eq!(v.status.code(), Some(0), "{}", text(&v));
    assert!(String::from_utf8_lossy(&v.stdout).contains(", 0 damaged, 0 staging"), "{}", text(&v));

    // Space is freed: the same command completes, computing only what was not stored.
    fs.resize(4 * need);
    let o = jamflow_env(d.path(), &["run", "--quiet"], &cache);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains(&format!("{} cached", stored.len())), "{out}");
    assert_eq!(
        entries(&cache),
        entries(&ref_cache),
        "the resumed run made other entries than an uninterrupted one"
    );
}

/// A pipeline whose jams of 100 tetrahedra take a few seconds each (time to send a signal).
fn slow_setup() -> tempfile::TempDir {
    let d = tiny_setup();
    let study = std::fs::read_to_string(d.path().join("studies/tiny.yaml"))
        .unwrap()
        .replace("sizes: [20]", "sizes: [100]");
    std::fs::write(d.path().join("studies/tiny.yaml"), study).unwrap();
    d
}

fn interrupt_with(signal: &str, code: i32, name: &str) {
    let d = slow_setup();
    let cache = d.path().join("cache");
    let child = Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .current_dir(d.path())
        .args(["run", "--quiet", "-j", "2"])
        .env_remove("JAMFLOW_CACHE_DIR")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once a task is running (its staging directory exists), signal the process.
    let t0 = Instant::now();
    while staging(&cache).is_empty() {
        assert!(t0.elapsed() < Duration::from_secs(60), "no task started");
        std::thread::sleep(Duration::from_millis(5));
    }
    let k = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    let t_signal = Instant::now();
    let o = child.wait_with_output().unwrap();
    let took = t_signal.elapsed();
    let out = text(&o);
    assert_eq!(o.status.code(), Some(code), "{out}");
    assert!(
        out.contains(&format!("interrupted by {name}")) && out.contains("running task(s) (jam/"),
        "{out}"
    );
    // Promptly: not after the running jam finishes (the executor looks every 250 ms).
    assert!(took < Duration::from_secs(5), "took {took:?} to stop\n{out}");
    assert!(staging(&cache).is_empty(), "{:?}", staging(&cache));
    let before = entries(&cache);
    let v = jamflow(d.path(), &["cache", "verify"]);
    assert_eq!(v.status.code(), Some(0), "{}", text(&v));

    let o = jamflow(d.path(), &["run", "--quiet"]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains(&format!("{} cached", before.len())), "{out}");
}

#[test]
fn ctrl_c_stops_a_run_with_exit_code_130_and_the_next_run_resumes() {
    interrupt_with("INT", 130, "SIGINT (Ctrl-C)");
}

#[test]
fn sigterm_stops_a_run_with_exit_code_143_and_the_next_run_resumes() {
    interrupt_with("TERM", 143, "SIGTERM");
}
