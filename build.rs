//! Code fingerprints of the task kinds, for the content-hash cache (`pipeline::cache`).
//!
//! Each task kind's fingerprint is blake3 over the sources of the crates it runs plus the
//! runner file that writes its outputs, exported as `JAMFLOW_FP_<KIND>` (`cargo:rustc-env`)
//! and read by `src/tasks/mod.rs`. The hashing is the crate `codehash` (its doc is the
//! specification): files in sorted order under their relative paths, Rust files as their
//! normalized text, so a fingerprint depends on what the sources compute only, not on
//! comments, whitespace, unit tests, directory order or where the checkout lives.
//!
//! | kinds | sources |
//! | --- | --- |
//! | jam, relax | crates geom, cell, packing, sim; src/tasks/{engine,state_json,util}.rs |
//! | phi_j | crates geom, cell, packing, sim; src/tasks/{phi_j,util}.rs |
//! | shear | crates geom, cell, packing, sim; src/tasks/{shear,state_json,util}.rs |
//! | analyze, analyze_shear | crates geom, cell, packing, analysis; src/tasks/{analyze,records,util}.rs |
//! | aggregate | crates report, analysis; src/tasks/{aggregate,records,util}.rs |
//! | figure | crates report, geom, analysis; src/tasks/{figures,records,util}.rs |
//! | tables | crates report, analysis; src/tasks/{tables,records,util}.rs |
//!
//! A crate's sources are what is compiled into its library: `src/` and `Cargo.toml`
//! (`CRATE_SOURCES`) without the `#[cfg(test)]` items in them, not its `tests/`, `examples/`
//! or `benches/`, which change no task's output (editing a test or a comment must not rerun
//! a paper-scale study).
//! So editing `crates/analysis/src` changes only the analysis fingerprints: analysis and what
//! reads it rerun, the jams do not. Left out on purpose: `Cargo.lock` (a dependency added
//! anywhere would rerun everything), the dispatch in `src/tasks/mod.rs` (it writes no
//! output bytes) and the code-generation flags of `.cargo/config.toml` (the target CPU does
//! not change results; see ARCHITECTURE.md).

use std::path::{Path, PathBuf};

/// The fingerprint of `sources` (paths relative to the checkout `root`, directories or files),
/// by the crate `codehash` (the same function `pipeline::fingerprint::hash_sources` exposes).
fn fingerprint(root: &Path, sources: &[String]) -> String {
    let paths: Vec<PathBuf> = sources.iter().map(|s| root.join(s)).collect();
    for p in &paths {
        println!("cargo:rerun-if-changed={}", p.display());
    }
    let roots: Vec<&Path> = paths.iter().map(PathBuf::as_path).collect();
    codehash::hash_sources(&roots, &["rs", "toml"])
        .unwrap_or_else(|e| panic!("fingerprint sources under {}: {e}", root.display()))
}

/// The parts of a library crate that are compiled into it (relative to `crates/<name>`).
const CRATE_SOURCES: [&str; 2] = ["src", "Cargo.toml"];

/// The fingerprint sources of a kind: each crate's [`CRATE_SOURCES`], then the root files.
fn sources(crates: &[&str], files: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = crates
        .iter()
        .flat_map(|c| CRATE_SOURCES.iter().map(move |s| format!("crates/{c}/{s}")))
        .collect();
    v.extend(files.iter().map(|f| f.to_string()));
    v
}

fn main() {
    let root =
        PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let sim = ["geom", "cell", "packing", "sim"];
    let engine =
        sources(&sim, &["src/tasks/engine.rs", "src/tasks/state_json.rs", "src/tasks/util.rs"]);
    let phi_j = sources(&sim, &["src/tasks/phi_j.rs", "src/tasks/util.rs"]);
    let shear =
        sources(&sim, &["src/tasks/shear.rs", "src/tasks/state_json.rs", "src/tasks/util.rs"]);
    let analysis = sources(
        &["geom", "cell", "packing", "analysis"],
        &["src/tasks/analyze.rs", "src/tasks/records.rs", "src/tasks/util.rs"],
    );
    let aggregate = sources(
        &["report", "analysis"],
        &["src/tasks/aggregate.rs", "src/tasks/records.rs", "src/tasks/util.rs"],
    );
    let figure = sources(
        &["report", "geom", "analysis"],
        &["src/tasks/figures.rs", "src/tasks/records.rs", "src/tasks/util.rs"],
    );
    let tables = sources(
        &["report", "analysis"],
        &["src/tasks/tables.rs", "src/tasks/records.rs", "src/tasks/util.rs"],
    );
    for (var, srcs) in [
        ("ENGINE", &engine[..]),
        ("PHI_J", &phi_j[..]),
        ("SHEAR", &shear[..]),
        ("ANALYSIS", &analysis[..]),
        ("AGGREGATE", &aggregate[..]),
        ("FIGURE", &figure[..]),
        ("TABLES", &tables[..]),
    ] {
        println!("cargo:rustc-env=JAMFLOW_FP_{var}={}", fingerprint(&root, srcs));
    }
    println!("cargo:rerun-if-changed=build.rs");
}
