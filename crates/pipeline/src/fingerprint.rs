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
