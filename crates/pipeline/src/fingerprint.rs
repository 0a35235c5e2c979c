//! Code fingerprints from source trees, for a runner's [`crate::TaskRunner::code_fingerprint`]
//! (typically computed in a build script over the crates a task kind runs, or at start-up).

use std::path::Path;

/// blake3 over every file below each root whose name ends in one of `exts` (e.g. `["rs",
/// "toml"]`), in sorted order, with Rust files reduced to their normalized text (comments,
/// whitespace amounts and `#[cfg(test)]` items left out), so the fingerprint depends on what
/// the code computes, not on its comments, its unit tests, directory order or where the
/// checkout lives. Hex, 64 chars. The same function the root crate's build script uses
/// ([`codehash`], whose doc is the specification).
pub fn hash_sources(roots: &[&Path], exts: &[&str]) -> std::io::Result<String> {
    codehash::hash_sources(roots, exts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn content_changes_the_fingerprint_location_does_not() {
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        for d in [a.path(), b.path()] {
            std::fs::create_dir_all(d.join("src")).unwrap();
            std::fs::write(d.join("src/lib.rs"), "fn f() {}").unwrap();
            std::fs::write(d.join("notes.txt"), "ignored").unwrap();
        }
        let fa = hash_sources(&[a.path()], &["rs"]).unwrap();
        assert_eq!(fa, hash_sources(&[b.path()], &["rs"]).unwrap());
        std::fs::write(a.path().join("notes.txt"), "changed").unwrap();
        assert_eq!(fa, hash_sources(&[a.path()], &["rs"]).unwrap());
        std::fs::write(a.path().join("src/lib.rs"), "fn f() { }").unwrap();
        assert_ne!(fa, hash_sources(&[a.path()], &["rs"]).unwrap());
    }
}
