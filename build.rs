//! Code fingerprints of the task kinds, for the content-hash cache (issue 5 item 3).
//!
//! Each task kind's fingerprint is blake3 over the sources of the crates it runs plus the
//! runner file that writes its outputs, exported as `JAMFLOW_FP_<KIND>` (`cargo:rustc-env`)
//! and read by `src/tasks/mod.rs`. Files are hashed as (root index, `/`-separated relative
//! path, length, contents) in sorted order, the same encoding as
//! `pipeline::fingerprint::hash_sources`, so a fingerprint depends on the sources only, not
//! on where the checkout lives or on directory order.
//!
//! | kinds | sources |
//! | --- | --- |
//! | jam, relax, phi_j, shear | crates geom, cell, packing, sim; src/tasks/{engine,util}.rs |
//! | analyze, analyze_shear | crates geom, cell, packing, analysis; src/tasks/{analyze,util}.rs |
//! | aggregate | crate report; src/tasks/{aggregate,util}.rs |
//! | figure | crates report, geom; src/tasks/{figures,util}.rs |
//! | tables | crate report; src/tasks/{tables,util}.rs |
//!
//! A crate's sources are what is compiled into its library: `src/` and `Cargo.toml`
//! (`CRATE_SOURCES`), not its `tests/`, `examples/` or `benches/`, which change no task's
//! output (editing a test must not rerun a paper-scale study).
//! So editing `crates/analysis/src` changes only the analysis fingerprints: analysis and what
//! reads it rerun, the jams do not. Left out on purpose: `Cargo.lock` (a dependency added
//! anywhere would rerun everything), the dispatch in `src/tasks/mod.rs` (it writes no
//! output bytes) and the code-generation flags of `.cargo/config.toml` (the target CPU does
//! not change results; see ARCHITECTURE.md).

use std::path::{Path, PathBuf};

fn walk(base: &Path, dir: &Path, out: &mut Vec<(String, PathBuf)>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    for e in rd.flatten() {
        let p = e.path();
        let Ok(ft) = e.file_type() else { continue };
        if ft.is_dir() {
            if e.file_name() != "target" {
                walk(base, &p, out);
            }
        } else if p.extension().and_then(|x| x.to_str()).is_some_and(|x| x == "rs" || x == "toml") {
            let rel: Vec<String> = p.strip_prefix(base).unwrap_or(&p).components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
            out.push((rel.join("/"), p));
        }
    }
}

fn fingerprint(root: &Path, sources: &[String]) -> String {
    let mut h = blake3::Hasher::new();
    for (k, src) in sources.iter().map(String::as_str).enumerate() {
        let path = root.join(src);
        println!("cargo:rerun-if-changed={}", path.display());
        let mut files = Vec::new();
        if path.is_dir() {
            walk(&path, &path, &mut files);
        } else {
            files.push((src.rsplit('/').next().unwrap_or(src).to_string(), path.clone()));
        }
        files.sort();
        for (rel, p) in files {
            let bytes = std::fs::read(&p).unwrap_or_default();
            h.update(&(k as u64).to_le_bytes());
            h.update(&(rel.len() as u64).to_le_bytes());
            h.update(rel.as_bytes());
            h.update(&(bytes.len() as u64).to_le_bytes());
            h.update(&bytes);
        }
    }
    h.finalize().to_hex().to_string()
}

/// The parts of a library crate that are compiled into it (relative to `crates/<name>`).
const CRATE_SOURCES: [&str; 2] = ["src", "Cargo.toml"];

/// The fingerprint sources of a kind: each crate's [`CRATE_SOURCES`], then the root files.
fn sources(crates: &[&str], files: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = crates.iter().flat_map(|c| CRATE_SOURCES.iter().map(move |s| format!("crates/{c}/{s}"))).collect();
    v.extend(files.iter().map(|f| f.to_string()));
    v
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let engine = sources(&["geom", "cell", "packing", "sim"], &["src/tasks/engine.rs", "src/tasks/util.rs"]);
    let analysis = sources(&["geom", "cell", "packing", "analysis"], &["src/tasks/analyze.rs", "src/tasks/util.rs"]);
    let aggregate = sources(&["report"], &["src/tasks/aggregate.rs", "src/tasks/util.rs"]);
    let figure = sources(&["report", "geom"], &["src/tasks/figures.rs", "src/tasks/util.rs"]);
    let tables = sources(&["report"], &["src/tasks/tables.rs", "src/tasks/util.rs"]);
    for (var, srcs) in [
        ("ENGINE", &engine[..]),
        ("ANALYSIS", &analysis[..]),
        ("AGGREGATE", &aggregate[..]),
        ("FIGURE", &figure[..]),
        ("TABLES", &tables[..]),
    ] {
        println!("cargo:rustc-env=JAMFLOW_FP_{var}={}", fingerprint(&root, srcs));
    }
    println!("cargo:rerun-if-changed=build.rs");
}
