//! Code fingerprints from source trees, for a runner's [`crate::TaskRunner::code_fingerprint`]
//! (typically computed in a build script over the crates a task kind runs, or at start-up).

use std::path::Path;

/// blake3 over every file below each root whose name ends in one of `exts` (e.g. `["rs",
/// "toml"]`), hashed as (root index, `/`-separated relative path, contents) in sorted order,
/// so the fingerprint does not depend on directory iteration order or on where the checkout
/// lives. Hex, 64 chars.
pub fn hash_sources(roots: &[&Path], exts: &[&str]) -> std::io::Result<String> {
    fn walk(base: &Path, dir: &Path, exts: &[&str], out: &mut Vec<(String, std::path::PathBuf)>) -> std::io::Result<()> {
        for e in std::fs::read_dir(dir)? {
            let e = e?;
            let p = e.path();
            if e.file_type()?.is_dir() {
                if e.file_name() != "target" {
                    walk(base, &p, exts, out)?;
                }
            } else if p.extension().and_then(|x| x.to_str()).is_some_and(|x| exts.contains(&x)) {
                let rel: Vec<String> =
                    p.strip_prefix(base).unwrap_or(&p).components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
                out.push((rel.join("/"), p));
            }
        }
        Ok(())
    }
    let mut h = blake3::Hasher::new();
    for (k, root) in roots.iter().enumerate() {
        let mut files = Vec::new();
        walk(root, root, exts, &mut files)?;
        files.sort();
        for (rel, p) in files {
            let bytes = std::fs::read(&p)?;
            h.update(&(k as u64).to_le_bytes());
            h.update(&(rel.len() as u64).to_le_bytes());
            h.update(rel.as_bytes());
            h.update(&(bytes.len() as u64).to_le_bytes());
            h.update(&bytes);
        }
    }
    Ok(h.finalize().to_hex().to_string())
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
