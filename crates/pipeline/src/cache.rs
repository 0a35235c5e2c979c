//! The content-hash cache. This doc is its specification.
//!
//! # Layout
//! ```text
//! <cache>/
//!   CACHEDIR.TAG                  marks the directory for backup tools
//!   run.lock                      held shared by every run, exclusively by `gc`
//!   entries/<key>/                one finished task; <key> = 64 hex chars (see Key)
//!     key.json                    the key's ingredients, readable (plus name and identity)
//!     manifest.json               output files with their blake3 and size, the output hash,
//!                                 the run's wall seconds and the CPU seconds of its threads
//!     out/...                     the task's output files
//!     COMPLETE                    the output hash; written last
//!   tmp/<key>.<pid>.<n>/          staging of an entry while its task runs
//!   locks/<key>.lock              per-task lock (flock): one process runs a key at a time
//!   slots/<hash of name>.json     per task name, the ingredients, key, output hash and run
//!                                 times (wall, CPU) of the last completion in that slot
//! ```
//!
//! # Atomicity
//! A task writes into a fresh staging directory; then `key.json`, `manifest.json` and last
//! `COMPLETE` are written and synced, and the staging directory is renamed to
//! `entries/<key>` (one atomic rename on a single filesystem). So `entries/<key>` either does
//! not exist or is complete: a process killed at any instant leaves at most a staging
//! directory, which the next run of that key (holding its lock) or `gc` removes. An entry is
//! valid only if `COMPLETE` exists; `verify` re-hashes everything.
//!
//! A write that fails (a full file system: ENOSPC, or an exhausted quota) fails the task or
//! the commit, and the staging directory is removed; nothing is renamed into `entries/`, so a
//! full disk leaves no entry a later run would take as complete, and a rerun after space is
//! freed runs exactly the tasks that were not stored. A run stopped by SIGINT or SIGTERM
//! removes the staging directories of its running tasks ([`Cache::discard_own_staging`]).
//!
//! # Concurrency
//! Before running a key, a process takes `locks/<key>.lock` exclusively, waiting if another
//! process holds it, then looks for the entry again: two runs on one cache never run the same
//! key twice, and the second one uses the first one's result. The kernel releases a lock when
//! its process dies, so a killed run never blocks another. `gc` takes `run.lock` exclusively
//! without waiting and refuses to run while any run holds it shared.
//!
//! # Key
//! `key = blake3("jamflow-cache-key" 0x00 canonical({schema, kind, params, inputs,
//! fingerprint}))`, canonical as in [`crate::canonical`] (sorted keys, floats by bit pattern):
//! - `schema`: [`KEY_SCHEMA`], bumped when this layout or encoding changes;
//! - `kind`: the task kind's name;
//! - `params`: the task's canonical parameters (they include the seed and, for a ladder
//!   step, the whole pressure history);
//! - `inputs`: the output hashes of the upstream tasks, in input order. Keying on upstream
//!   *outputs*, not upstream keys, gives early cutoff: a rerun that produces identical bytes
//!   leaves every dependent's key, and so its entry, valid;
//! - `fingerprint`: the runner's code fingerprint for the kind (for the jamflow binary: blake3
//!   over the normalized sources of the crates the kind runs, computed at build time by the
//!   crate `codehash`, so comments and unit tests do not count; see `build.rs`).
//!
//! Left out, on purpose: the task name and study (presentation; the same computation asked
//! for by two studies is one entry), thread counts and `-j` (results must not depend on
//! them), paths, time, and the profile.
//!
//! The output hash of an entry is `blake3("jamflow-output" 0x00 canonical([[path, blake3 of
//! file], ...]))` over its files sorted by relative path (`/`-separated).

use std::collections::HashSet;
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use crate::error::{Error, Result};

/// Version of the key encoding and entry layout.
pub const KEY_SCHEMA: u32 = 1;

/// What goes into a key (and, with `name` and `identity`, into `key.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeyIngredients {
    /// [`KEY_SCHEMA`] when made.
    pub schema: u32,
    /// Task kind name.
    pub kind: String,
    /// Canonical parameters.
    pub params: Value,
    /// Upstream outputs, in input order.
    pub inputs: Vec<InputRef>,
    /// Code fingerprint of the kind.
    pub fingerprint: String,
    /// Task name (not hashed).
    pub name: String,
    /// Task identity (not hashed; a function of kind and params).
    pub identity: String,
}

/// One upstream output in a key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputRef {
    /// Upstream task name (not hashed).
    pub name: String,
    /// Upstream output hash (hashed).
    pub output: String,
}

impl KeyIngredients {
    /// The cache key (64 hex chars).
    pub fn key(&self) -> String {
        let inputs: Vec<Value> =
            self.inputs.iter().map(|i| Value::String(i.output.clone())).collect();
        let v = json!({
            "schema": self.schema,
            "kind": self.kind,
            "params": self.params,
            "inputs": inputs,
            "fingerprint": self.fingerprint,
        });
        crate::canonical::hash("jamflow-cache-key", &v)
    }
}

/// One output file of an entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileRecord {
    /// Path relative to `out/`, `/`-separated.
    pub path: String,
    /// blake3 of the contents, hex.
    pub blake3: String,
    /// Size in bytes.
    pub bytes: u64,
}

/// `manifest.json` of an entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The entry's key.
    pub key: String,
    /// Output hash over `files`.
    pub output_hash: String,
    /// Output files, sorted by path.
    pub files: Vec<FileRecord>,
    /// Wall time of the run, seconds.
    pub seconds: f64,
    /// CPU time of the task's threads during the run, seconds
    /// ([`crate::cputime::thread_cpu_seconds`] summed over the task's pool). Absent where the
    /// clock is missing and in entries of the older manifest layout without this field.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu_seconds: Option<f64>,
}

impl Manifest {
    /// The run's CPU seconds when recorded, else its wall seconds.
    pub fn task_seconds(&self) -> f64 {
        self.cpu_seconds.unwrap_or(self.seconds)
    }
}

/// `slots/<hash>.json`: the last completion in a task slot (by name), for explaining misses
/// and estimating run times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlotRecord {
    /// The ingredients of the last key.
    pub ingredients: KeyIngredients,
    /// That key.
    pub key: String,
    /// Its output hash.
    pub output_hash: String,
    /// Its run time, seconds (of the run that made the entry).
    pub seconds: f64,
    /// Its CPU seconds (see [`Manifest::cpu_seconds`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu_seconds: Option<f64>,
}

impl SlotRecord {
    /// The run's CPU seconds when recorded, else its wall seconds.
    pub fn task_seconds(&self) -> f64 {
        self.cpu_seconds.unwrap_or(self.seconds)
    }
}

/// A cache directory.
#[derive(Debug, Clone)]
pub struct Cache {
    root: PathBuf,
}

/// A held per-task lock; released on drop.
#[derive(Debug)]
pub struct TaskLock {
    _file: File,
}

/// A held run lock (shared); released on drop.
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

/// A staging directory for one task's run.
#[derive(Debug)]
pub struct Staging {
    dir: PathBuf,
    key: String,
}

impl Staging {
    /// Where the task writes its outputs.
    pub fn out_dir(&self) -> PathBuf {
        self.dir.join("out")
    }
}

/// Result of [`Cache::verify`].
#[derive(Debug, Clone, Default)]
pub struct VerifyReport {
    /// Entries checked.
    pub checked: usize,
    /// Damaged entries: key and what is wrong.
    pub damaged: Vec<(String, String)>,
    /// Staging directories left by interrupted runs.
    pub stale_staging: usize,
}

/// Result of [`Cache::gc`].
#[derive(Debug, Clone, Default)]
pub struct GcReport {
    /// Entries kept.
    pub kept: usize,
    /// Entries removed (or that would be, in a dry run).
    pub removed: Vec<String>,
    /// Bytes freed (or that would be).
    pub bytes: u64,
    /// Staging directories removed.
    pub staging: usize,
}

static STAGING_COUNTER: AtomicU64 = AtomicU64::new(0);

fn io<T>(path: &Path, r: std::io::Result<T>) -> Result<T> {
    r.map_err(|e| Error::io(path, e))
}

/// Write `bytes` to `path` through a temporary file in the same directory and a rename
/// (synced, so the rename never exposes an empty file after a crash).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, bytes, true)
}

fn write_atomic_with(path: &Path, bytes: &[u8], sync: bool) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let n = STAGING_COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(
        ".{}.{}.{n}.tmp",
        path.file_name().and_then(|s| s.to_str()).unwrap_or("f"),
        std::process::id()
    ));
    let written = (|| {
        let mut f = io(&tmp, File::create(&tmp))?;
        io(&tmp, f.write_all(bytes))?;
        if sync {
            io(&tmp, f.sync_all())?;
        }
        io(path, fs::rename(&tmp, path))
    })();
    if written.is_err() {
        // A full file system must not also keep the partial temporary file.
        let _ = fs::remove_file(&tmp);
    }
    written
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut f = io(path, File::create(path))?;
    io(path, f.write_all(bytes))?;
    io(path, f.sync_all())
}

/// Hash a staging directory's outputs and write its key.json, manifest.json and, last,
/// COMPLETE (each synced).
fn write_records(
    staging: &Staging,
    ing: &KeyIngredients,
    seconds: f64,
    cpu_seconds: Option<f64>,
) -> Result<Manifest> {
    let files = hash_outputs(&staging.out_dir())?;
    let m = Manifest {
        key: staging.key.clone(),
        output_hash: output_hash(&files),
        files,
        seconds,
        cpu_seconds,
    };
    write_synced(&staging.dir.join("key.json"), &pretty(ing))?;
    write_synced(&staging.dir.join("manifest.json"), &pretty(&m))?;
    write_synced(&staging.dir.join("COMPLETE"), format!("{}\n", m.output_hash).as_bytes())?;
    Ok(m)
}

fn sync_dir(dir: &Path) {
    // Makes the rename durable; not all platforms allow opening a directory, so best effort.
    if let Ok(f) = File::open(dir) {
        let _ = f.sync_all();
    }
}

fn dir_bytes(dir: &Path) -> u64 {
    let mut total = 0;
    if let Ok(rd) = fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            match e.file_type() {
                Ok(t) if t.is_dir() => total += dir_bytes(&p),
                Ok(_) => total += e.metadata().map(|m| m.len()).unwrap_or(0),
                Err(_) => {}
            }
        }
    }
    total
}

/// Hash every file below `dir`: records sorted by `/`-separated relative path.
pub fn hash_outputs(dir: &Path) -> Result<Vec<FileRecord>> {
    fn walk(base: &Path, dir: &Path, out: &mut Vec<FileRecord>) -> Result<()> {
        for e in io(dir, fs::read_dir(dir))? {
            let e = io(dir, e)?;
            let p = e.path();
            let t = io(&p, e.file_type())?;
            if t.is_dir() {
                walk(base, &p, out)?;
            } else {
                let bytes = io(&p, fs::read(&p))?;
                let rel = p.strip_prefix(base).unwrap_or(&p);
                let rel: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                out.push(FileRecord {
                    path: rel.join("/"),
                    blake3: blake3::hash(&bytes).to_hex().to_string(),
                    bytes: bytes.len() as u64,
                });
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out)?;
    out.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(out)
}

/// The output hash of sorted file records (see the module doc).
pub fn output_hash(files: &[FileRecord]) -> String {
    let v: Vec<Value> = files.iter().map(|f| json!([f.path, f.blake3])).collect();
    crate::canonical::hash("jamflow-output", &Value::Array(v))
}

impl Cache {
    /// Open (creating if needed) the cache at `root`.
    pub fn open(root: impl Into<PathBuf>) -> Result<Cache> {
        let root = root.into();
        for d in ["entries", "tmp", "locks", "slots"] {
            let p = root.join(d);
            io(&p, fs::create_dir_all(&p))?;
        }
        let tag = root.join("CACHEDIR.TAG");
        if !tag.exists() {
            write_atomic(&tag, b"Signature: 8a477f597d28d172789f06886806bc55\n# jamflow task cache; see the pipeline crate's cache module.\n")?;
        }
        Ok(Cache { root })
    }

    /// The cache directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Directory of an entry (whether or not it exists).
    pub fn entry_dir(&self, key: &str) -> PathBuf {
        self.root.join("entries").join(key)
    }

    /// The manifest of a complete entry, or `None` when there is no complete entry.
    pub fn lookup(&self, key: &str) -> Option<Manifest> {
        let dir = self.entry_dir(key);
        if !dir.join("COMPLETE").is_file() {
            return None;
        }
        let m: Manifest =
            serde_json::from_slice(&fs::read(dir.join("manifest.json")).ok()?).ok()?;
        (m.key == key).then_some(m)
    }

    /// Take the shared run lock (waits only while a `gc` runs).
    pub fn run_lock(&self) -> Result<RunLock> {
        let p = self.root.join("run.lock");
        let f = io(&p, OpenOptions::new().create(true).truncate(false).write(true).open(&p))?;
        io(&p, f.lock_shared())?;
        Ok(RunLock { _file: f })
    }

    /// Take the per-task lock of `key`, waiting while another process holds it.
    pub fn lock_task(&self, key: &str) -> Result<TaskLock> {
        let p = self.root.join("locks").join(format!("{key}.lock"));
        let f = io(&p, OpenOptions::new().create(true).truncate(false).write(true).open(&p))?;
        io(&p, f.lock())?;
        Ok(TaskLock { _file: f })
    }

    /// A fresh staging directory for `key`, after removing stale ones of the same key. Call
    /// with the key's lock held (so any other staging directory of the key is stale).
    pub fn stage(&self, key: &str, _lock: &TaskLock) -> Result<Staging> {
        let tmp = self.root.join("tmp");
        if let Ok(rd) = fs::read_dir(&tmp) {
            for e in rd.flatten() {
                if e.file_name().to_string_lossy().starts_with(&format!("{key}.")) {
                    let _ = fs::remove_dir_all(e.path());
                }
            }
        }
        let n = STAGING_COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = tmp.join(format!("{key}.{}.{n}", std::process::id()));
        io(&dir, fs::create_dir_all(dir.join("out")))?;
        Ok(Staging { dir, key: key.to_string() })
    }

    /// Hash the staged outputs, write key.json, manifest.json and COMPLETE, and move the
    /// staging directory into place. Returns the manifest. On any error (a full file system
    /// while writing the records, say) the staging directory is removed and no entry appears.
    pub fn commit(
        &self,
        staging: Staging,
        ing: &KeyIngredients,
        seconds: f64,
        cpu_seconds: Option<f64>,
    ) -> Result<Manifest> {
        let m = match write_records(&staging, ing, seconds, cpu_seconds) {
            Ok(m) => m,
            Err(e) => {
                self.abandon(staging);
                return Err(e);
            }
        };
        let dest = self.entry_dir(&staging.key);
        if dest.exists() {
            if self.lookup(&staging.key).is_some() {
                // Someone committed the same key (possible only without the task lock).
                let _ = fs::remove_dir_all(&staging.dir);
                return Ok(self.lookup(&staging.key).unwrap_or(m));
            }
            if let Err(e) = self.discard(&dest) {
                self.abandon(staging);
                return Err(e);
            }
        }
        if let Err(e) = fs::rename(&staging.dir, &dest) {
            self.abandon(staging);
            return Err(Error::io(&dest, e));
        }
        sync_dir(&self.root.join("entries"));
        Ok(m)
    }

    /// Drop a staging directory (the task failed).
    pub fn abandon(&self, staging: Staging) {
        let _ = fs::remove_dir_all(&staging.dir);
    }

    /// Remove the staging directories of `key` that this process made, while their task may
    /// still be writing into them (a run stopped by a signal): each is first renamed out of
    /// the way, so later writes into its old path fail instead of filling it again. Returns
    /// how many there were.
    pub fn discard_own_staging(&self, key: &str) -> usize {
        let tmp = self.root.join("tmp");
        let prefix = format!("{key}.{}.", std::process::id());
        let mut k = 0;
        for e in fs::read_dir(&tmp).into_iter().flatten().flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                let n = STAGING_COUNTER.fetch_add(1, Ordering::Relaxed);
                let trash = tmp.join(format!("trash.{}.{n}", std::process::id()));
                let gone = match fs::rename(e.path(), &trash) {
                    Ok(()) => fs::remove_dir_all(&trash),
                    Err(_) => fs::remove_dir_all(e.path()),
                };
                k += usize::from(gone.is_ok());
            }
        }
        k
    }

    /// Move a directory out of `entries/` then delete it, so no reader sees half of it.
    fn discard(&self, dir: &Path) -> Result<()> {
        let n = STAGING_COUNTER.fetch_add(1, Ordering::Relaxed);
        let trash = self.root.join("tmp").join(format!("trash.{}.{n}", std::process::id()));
        io(dir, fs::rename(dir, &trash))?;
        io(&trash, fs::remove_dir_all(&trash))
    }

    fn slot_path(&self, name: &str) -> PathBuf {
        let h = blake3::hash(name.as_bytes()).to_hex();
        self.root.join("slots").join(format!("{}.json", &h[..32]))
    }

    /// The last completion recorded in the slot `name`.
    pub fn slot(&self, name: &str) -> Option<SlotRecord> {
        let r: SlotRecord = serde_json::from_slice(&fs::read(self.slot_path(name)).ok()?).ok()?;
        (r.ingredients.name == name).then_some(r)
    }

    /// Record a completion (run or hit) in its slot. Not synced: a slot record only explains
    /// misses and estimates times, and a lost one costs nothing but a less precise `plan`.
    pub fn record_slot(&self, rec: &SlotRecord) -> Result<()> {
        if self.slot(&rec.ingredients.name).is_some_and(|old| old == *rec) {
            return Ok(());
        }
        write_atomic_with(&self.slot_path(&rec.ingredients.name), &pretty(rec), false)
    }

    /// Keys of all complete entries.
    pub fn keys(&self) -> Result<Vec<String>> {
        let dir = self.root.join("entries");
        let mut v = Vec::new();
        for e in io(&dir, fs::read_dir(&dir))? {
            let e = io(&dir, e)?;
            v.push(e.file_name().to_string_lossy().into_owned());
        }
        v.sort();
        Ok(v)
    }

    /// Re-hash every entry: files against the manifest, the output hash, COMPLETE, and the key
    /// recomputed from key.json against the directory name.
    pub fn verify(&self) -> Result<VerifyReport> {
        let mut rep = VerifyReport::default();
        for key in self.keys()? {
            rep.checked += 1;
            if let Err(why) = self.verify_entry(&key) {
                rep.damaged.push((key, why));
            }
        }
        rep.stale_staging = fs::read_dir(self.root.join("tmp")).map(|rd| rd.count()).unwrap_or(0);
        Ok(rep)
    }

    fn verify_entry(&self, key: &str) -> std::result::Result<(), String> {
        let dir = self.entry_dir(key);
        let complete = fs::read_to_string(dir.join("COMPLETE"))
            .map_err(|e| format!("no COMPLETE marker: {e}"))?;
        let m: Manifest = serde_json::from_slice(
            &fs::read(dir.join("manifest.json")).map_err(|e| format!("manifest.json: {e}"))?,
        )
        .map_err(|e| format!("manifest.json does not parse: {e}"))?;
        let ing: KeyIngredients = serde_json::from_slice(
            &fs::read(dir.join("key.json")).map_err(|e| format!("key.json: {e}"))?,
        )
        .map_err(|e| format!("key.json does not parse: {e}"))?;
        if ing.key() != key || m.key != key {
            return Err(format!("key.json hashes to {}, not to the entry's key", ing.key()));
        }
        let files = hash_outputs(&dir.join("out")).map_err(|e| e.to_string())?;
        if files != m.files {
            let bad: Vec<String> = m
                .files
                .iter()
                .filter(|f| !files.contains(f))
                .map(|f| f.path.clone())
                .chain(
                    files
                        .iter()
                        .filter(|f| !m.files.iter().any(|g| g.path == f.path))
                        .map(|f| format!("{} (unlisted)", f.path)),
                )
                .collect();
            return Err(format!("output files differ from the manifest: {}", bad.join(", ")));
        }
        let h = output_hash(&files);
        if h != m.output_hash || complete.trim() != h {
            return Err(format!("output hash {h} differs from the recorded {}", m.output_hash));
        }
        Ok(())
    }

    /// Remove damaged entries found by `verify` (they will rerun).
    pub fn remove_entries(&self, keys: &[String]) -> Result<()> {
        for k in keys {
            let d = self.entry_dir(k);
            if d.exists() {
                self.discard(&d)?;
            }
        }
        Ok(())
    }

    /// Remove every entry whose key is not in `keep`, and staging directories of interrupted
    /// runs. Refuses (with [`Error::CacheBusy`]) while a run holds the cache.
    pub fn gc(&self, keep: &HashSet<String>, dry_run: bool) -> Result<GcReport> {
        let p = self.root.join("run.lock");
        let f = io(&p, OpenOptions::new().create(true).truncate(false).write(true).open(&p))?;
        match f.try_lock() {
            Ok(()) => {}
            Err(fs::TryLockError::WouldBlock) => return Err(Error::CacheBusy(self.root.clone())),
            Err(fs::TryLockError::Error(e)) => return Err(Error::io(&p, e)),
        }
        let mut rep = GcReport::default();
        for key in self.keys()? {
            if keep.contains(&key) {
                rep.kept += 1;
                continue;
            }
            let d = self.entry_dir(&key);
            rep.bytes += dir_bytes(&d);
            if !dry_run {
                self.discard(&d)?;
            }
            rep.removed.push(key);
        }
        // Lock files of keys not kept: safe to delete only because no run holds the cache (a
        // process waiting on an unlinked lock file would no longer exclude a new one).
        if !dry_run {
            if let Ok(rd) = fs::read_dir(self.root.join("locks")) {
                for e in rd.flatten() {
                    let name = e.file_name().to_string_lossy().into_owned();
                    if name.strip_suffix(".lock").is_some_and(|k| !keep.contains(k)) {
                        let _ = fs::remove_file(e.path());
                    }
                }
            }
        }
        let tmp = self.root.join("tmp");
        if let Ok(rd) = fs::read_dir(&tmp) {
            for e in rd.flatten() {
                rep.staging += 1;
                if !dry_run {
                    let _ = fs::remove_dir_all(e.path());
                }
            }
        }
        Ok(rep)
    }
}

fn pretty<T: Serialize>(v: &T) -> Vec<u8> {
    let mut s = serde_json::to_vec_pretty(v).expect("cache records serialize");
    s.push(b'\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ing(p: f64) -> KeyIngredients {
        KeyIngredients {
            schema: KEY_SCHEMA,
            kind: "jam".into(),
            params: json!({"p": p}),
            inputs: vec![InputRef { name: "a".into(), output: "00".into() }],
            fingerprint: "f".into(),
            name: "t".into(),
            identity: "i".into(),
        }
    }

    #[test]
    fn key_ignores_names_but_not_values() {
        let a = ing(1.0);
        let mut b = a.clone();
        b.name = "other".into();
        b.inputs[0].name = "z".into();
        assert_eq!(a.key(), b.key());
        assert_ne!(a.key(), ing(1.0 + f64::EPSILON).key());
        let mut c = a.clone();
        c.fingerprint = "g".into();
        assert_ne!(a.key(), c.key());
        let mut d = a.clone();
        d.inputs[0].output = "01".into();
        assert_ne!(a.key(), d.key());
    }

    #[test]
    fn commit_lookup_verify_and_damage() {
        let tmp = tempfile::tempdir().unwrap();
        let cache = Cache::open(tmp.path()).unwrap();
        let i = ing(2.0);
        let key = i.key();
        assert!(cache.lookup(&key).is_none());
        let lock = cache.lock_task(&key).unwrap();
        let st = cache.stage(&key, &lock).unwrap();
        fs::create_dir_all(st.out_dir().join("sub")).unwrap();
        fs::write(st.out_dir().join("sub/x.txt"), b"hello").unwrap();
        let m = cache.commit(st, &i, 0.5, Some(0.25)).unwrap();
        drop(lock);
        assert_eq!((m.seconds, m.cpu_seconds, m.task_seconds()), (0.5, Some(0.25), 0.25));
        // A manifest written before CPU seconds were recorded still reads, with wall time as
        // its task time.
        let old: Manifest = serde_json::from_str(
            r#"{"key": "k", "output_hash": "h", "files": [], "seconds": 2.5}"#,
        )
        .unwrap();
        assert_eq!((old.cpu_seconds, old.task_seconds()), (None, 2.5));
        assert_eq!(cache.lookup(&key), Some(m.clone()));
        assert_eq!(m.files[0].path, "sub/x.txt");
        assert_eq!(m.files[0].blake3, blake3::hash(b"hello").to_hex().to_string());
        let rep = cache.verify().unwrap();
        assert_eq!((rep.checked, rep.damaged.len(), rep.stale_staging), (1, 0, 0));
        fs::write(cache.entry_dir(&key).join("out/sub/x.txt"), b"hellO").unwrap();
        let rep = cache.verify().unwrap();
        assert_eq!(rep.damaged.len(), 1);
        assert!(rep.damaged[0].1.contains("sub/x.txt"), "{:?}", rep.damaged);
        cache.remove_entries(std::slice::from_ref(&key)).unwrap();
        assert!(cache.lookup(&key).is_none());
    }

    #[test]
    fn gc_keeps_referenced_and_refuses_while_a_run_holds_the_cache() {
        let tmp = tempfile::tempdir().unwrap();
        let cache = Cache::open(tmp.path()).unwrap();
        let mut keys = Vec::new();
        for p in [1.0, 2.0] {
            let i = ing(p);
            let lock = cache.lock_task(&i.key()).unwrap();
            let st = cache.stage(&i.key(), &lock).unwrap();
            fs::write(st.out_dir().join("o"), format!("{p}")).unwrap();
            cache.commit(st, &i, 0.0, None).unwrap();
            keys.push(i.key());
        }
        let keep: HashSet<String> = [keys[0].clone()].into();
        {
            let _run = cache.run_lock().unwrap();
            assert!(matches!(cache.gc(&keep, false), Err(Error::CacheBusy(_))));
        }
        let rep = cache.gc(&keep, false).unwrap();
        assert_eq!((rep.kept, rep.removed.clone()), (1, vec![keys[1].clone()]));
        assert!(tmp.path().join("locks").join(format!("{}.lock", keys[0])).exists());
        assert!(!tmp.path().join("locks").join(format!("{}.lock", keys[1])).exists());
        assert!(cache.lookup(&keys[0]).is_some() && cache.lookup(&keys[1]).is_none());
    }
}
