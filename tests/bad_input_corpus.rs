//! The bad-input corpus (`tests/fixtures/bad-input/<case>/`): every case is a small project
//! (a pipeline and its studies, a packing file, or nothing) and a `case.txt` that says what to
//! run and what the error must say. Each command runs on a copy of the case under a time limit
//! and must exit with code 2 (bad input), with every `expect:` text in its standard error, and
//! write no cache anywhere: a bad input is reported before anything is computed, and never
//! makes `check`, `plan` or `run` loop or wait.
//!
//! `case.txt`: `# what the case is`, then `run: ARGS` (one command, arguments split on
//! blanks; `run: ARGS => TEXT` adds a text only that command's error must contain),
//! `expect: TEXT` (every command's error contains it), `env: NAME=VALUE`, `cwd: DIR` (run in
//! that subdirectory of the copy), `fifo: PATH` (make a FIFO there, which git cannot hold).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How long one command may take: these all fail in milliseconds; a loop is caught here.
const LIMIT: Duration = Duration::from_secs(20);

struct Case {
    name: String,
    dir: PathBuf,
    runs: Vec<(Vec<String>, Option<String>)>,
    expect: Vec<String>,
    env: Vec<(String, String)>,
    cwd: Option<String>,
    fifos: Vec<String>,
}

fn load(dir: &Path) -> Case {
    let name = dir.file_name().unwrap().to_string_lossy().into_owned();
    let text = std::fs::read_to_string(dir.join("case.txt"))
        .unwrap_or_else(|e| panic!("{name}/case.txt: {e}"));
    let mut c = Case {
        name: name.clone(),
        dir: dir.to_path_buf(),
        runs: Vec::new(),
        expect: Vec::new(),
        env: Vec::new(),
        cwd: None,
        fifos: Vec::new(),
    };
    for (k, line) in text.lines().enumerate() {
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        let (key, value) = line
            .split_once(": ")
            .unwrap_or_else(|| panic!("{name}/case.txt:{}: expected `key: value`", k + 1));
        match key {
            "run" => {
                let (args, own) = match value.split_once(" => ") {
                    Some((a, t)) => (a, Some(t.to_string())),
                    None => (value, None),
                };
                c.runs.push((args.split_whitespace().map(String::from).collect(), own));
            }
            "expect" => c.expect.push(value.to_string()),
            "env" => {
                let (n, v) = value.split_once('=').unwrap_or_else(|| {
                    panic!("{name}/case.txt:{}: expected env: NAME=VALUE", k + 1)
                });
                c.env.push((n.to_string(), v.to_string()));
            }
            "cwd" => c.cwd = Some(value.to_string()),
            "fifo" => c.fifos.push(value.to_string()),
            other => panic!("{name}/case.txt:{}: unknown key `{other}`", k + 1),
        }
    }
    assert!(!c.runs.is_empty(), "{name}: no `run:` line");
    c
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let (src, dst) = (e.path(), to.join(e.file_name()));
        if e.file_type().unwrap().is_dir() {
            copy_dir(&src, &dst);
        } else if e.file_name() != "case.txt" {
            std::fs::copy(&src, &dst).unwrap();
        }
    }
}

/// Every `CACHEDIR.TAG` below `dir`.
fn cache_tags(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            out.extend(cache_tags(&p));
        } else if e.file_name() == "CACHEDIR.TAG" {
            out.push(p);
        }
    }
    out
}

/// Run one command of a case with the time limit: exit code (None when killed), stderr.
fn run_limited(c: &Case, cwd: &Path, args: &[String]) -> (Option<i32>, String, Duration) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_jamflow"));
    cmd.current_dir(cwd)
        .args(args)
        .env_remove("JAMFLOW_CACHE_DIR")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    for (k, v) in &c.env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().expect("jamflow starts");
    let t0 = Instant::now();
    let mut stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut stderr, &mut s);
        s
    });
    let code = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status.code();
        }
        if t0.elapsed() > LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    (code, reader.join().unwrap(), t0.elapsed())
}

#[test]
fn every_bad_input_is_a_prompt_located_error() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bad-input");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    assert!(dirs.len() >= 30, "the corpus has {} cases", dirs.len());
    let mut failures = Vec::new();
    let mut slowest = (Duration::ZERO, String::new());
    for dir in &dirs {
        let c = load(dir);
        for (args, own) in &c.runs {
            // A fresh copy per command: no command sees what another left.
            let tmp = tempfile::tempdir().unwrap();
            copy_dir(&c.dir, tmp.path());
            for f in &c.fifos {
                let p = tmp.path().join(f);
                std::fs::create_dir_all(p.parent().unwrap()).unwrap();
                assert!(
                    Command::new("mkfifo").arg(&p).status().unwrap().success(),
                    "mkfifo {}",
                    p.display()
                );
            }
            let cwd = c.cwd.as_ref().map_or(tmp.path().to_path_buf(), |d| tmp.path().join(d));
            let (code, err, took) = run_limited(&c, &cwd, args);
            let what = format!("{} `jamflow {}`", c.name, args.join(" "));
            if took > slowest.0 {
                slowest = (took, what.clone());
            }
            match code {
                None => failures.push(format!("{what}: still running after {LIMIT:?}, killed")),
                Some(2) => {}
                Some(k) => {
                    failures.push(format!("{what}: exit code {k}, expected 2 (bad input)\n{err}"))
                }
            }
            for needle in c.expect.iter().chain(own) {
                if !err.contains(needle.as_str()) {
                    failures.push(format!("{what}: the error lacks {needle:?}\n{err}"));
                }
            }
            let tags = cache_tags(tmp.path());
            if !tags.is_empty() {
                failures.push(format!("{what}: wrote a cache: {tags:?}"));
            }
        }
    }
    eprintln!(
        "{} cases; slowest command {:.2} s: {}",
        dirs.len(),
        slowest.0.as_secs_f64(),
        slowest.1
    );
    assert!(failures.is_empty(), "{} failure(s):\n{}", failures.len(), failures.join("\n\n"));
}
