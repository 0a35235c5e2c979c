//! Where the cache may live: a directory of its own.
//!
//! The cache writes `CACHEDIR.TAG`, which backup tools honour by skipping the directory, and
//! `cache gc` deletes what it does not know. So the cache directory must not be the pipeline's
//! own directory, one of its ancestors, the report directory, inside it or around it, nor an
//! existing directory that holds other files and is not a cache. [`cache_dir_problem`] says
//! which rule a path breaks; `resolve` reports it at the `cache_dir` key (or names
//! `JAMFLOW_CACHE_DIR`).
//!
//! Paths are compared after making them absolute and resolving symbolic links of the part
//! that exists (so `./cache/..` and a link to the project both count as the project).

use std::path::{Component, Path, PathBuf};

/// `p` absolute, with `.` and `..` removed and the longest existing prefix canonicalized.
pub fn normalize(p: &Path) -> PathBuf {
    let abs = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(p)
    };
    let mut lexical = PathBuf::new();
    for c in abs.components() {
        match c {
            Component::ParentDir => {
                lexical.pop();
            }
            Component::CurDir => {}
            other => lexical.push(other),
        }
    }
    // Canonicalize the longest prefix that exists; keep the rest as written.
    let mut rest = Vec::new();
    let mut head = lexical.clone();
    loop {
        if let Ok(c) = head.canonicalize() {
            return rest.iter().rev().fold(c, |acc: PathBuf, seg| acc.join(seg));
        }
        match (head.file_name().map(|s| s.to_os_string()), head.parent().map(Path::to_path_buf)) {
            (Some(name), Some(parent)) => {
                rest.push(name);
                head = parent;
            }
            _ => return lexical,
        }
    }
}

/// Why `cache` cannot be the cache directory of the pipeline in `root` publishing into
/// `reports`, as "what it is: what was expected", or `None` when it can.
pub fn cache_dir_problem(cache: &Path, root: &Path, reports: &Path) -> Option<String> {
    const OWN: &str = "expected a directory of its own, such as `cache` beside pipeline.yaml";
    let (c, r, rep) = (normalize(cache), normalize(root), normalize(reports));
    if c == r {
        return Some(format!("{} is the pipeline's own directory: {OWN}", c.display()));
    }
    if r.starts_with(&c) {
        return Some(format!(
            "{} contains the pipeline's directory {}: {OWN}",
            c.display(),
            r.display()
        ));
    }
    if c == rep {
        return Some(format!("{} is also the report directory: {OWN}", c.display()));
    }
    if c.starts_with(&rep) {
        return Some(format!(
            "{} is inside the report directory {}: {OWN}",
            c.display(),
            rep.display()
        ));
    }
    if rep.starts_with(&c) {
        return Some(format!(
            "{} contains the report directory {}: {OWN}",
            c.display(),
            rep.display()
        ));
    }
    if let Some(what) = foreign_contents(&c) {
        return Some(format!(
            "{} already holds {what} and is not a jamflow cache (no CACHEDIR.TAG, no entries/): expected a new or empty directory, or an existing cache",
            c.display()
        ));
    }
    None
}

/// The first entry of an existing, non-empty directory that is not a cache, if it is one.
fn foreign_contents(dir: &Path) -> Option<String> {
    if !dir.is_dir() || dir.join("CACHEDIR.TAG").is_file() || dir.join("entries").is_dir() {
        return None;
    }
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let first = names.first()?;
    Some(if names.len() == 1 {
        format!("`{first}`")
    } else {
        format!("`{first}` and {} other entries", names.len() - 1)
    })
}

/// Whether a directory value from YAML is blank (empty or whitespace: it would name the
/// pipeline's own directory).
pub fn is_blank(v: &str) -> bool {
    v.trim().is_empty()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cache_must_be_a_directory_of_its_own() {
        let d = tempfile::tempdir().unwrap();
        let root = d.path().join("project");
        std::fs::create_dir_all(root.join("studies")).unwrap();
        std::fs::write(root.join("pipeline.yaml"), "").unwrap();
        let reports = root.join("reports");
        let ok = |c: &Path| cache_dir_problem(c, &root, &reports);
        assert_eq!(ok(&root.join("cache")), None);
        assert_eq!(ok(&d.path().join("elsewhere/cache")), None);
        for (cache, says) in [
            (root.join(""), "is the pipeline's own directory"),
            (root.join("studies/.."), "is the pipeline's own directory"),
            (root.join("./."), "is the pipeline's own directory"),
            (d.path().to_path_buf(), "contains the pipeline's directory"),
            (PathBuf::from("/"), "contains the pipeline's directory"),
            (reports.clone(), "is also the report directory"),
            (reports.join("cache"), "is inside the report directory"),
        ] {
            let p = ok(&cache).unwrap_or_else(|| panic!("{} accepted", cache.display()));
            assert!(p.contains(says) && p.contains("expected"), "{}: {p}", cache.display());
        }
        std::fs::write(root.join("studies/a.yaml"), "").unwrap();
        let p = ok(&root.join("studies")).unwrap();
        assert!(
            p.contains("already holds `a.yaml`") && p.contains("expected a new or empty directory"),
            "{p}"
        );
        // Reports inside the cache.
        let p = cache_dir_problem(&root.join("out"), &root, &root.join("out/reports")).unwrap();
        assert!(p.contains("contains the report directory"), "{p}");
        // An empty directory and an existing cache are fine.
        std::fs::create_dir_all(root.join("empty")).unwrap();
        assert_eq!(ok(&root.join("empty")), None);
        std::fs::create_dir_all(root.join("old/entries")).unwrap();
        std::fs::write(root.join("old/x"), "").unwrap();
        assert_eq!(ok(&root.join("old")), None);
    }

    #[test]
    fn a_symbolic_link_to_the_project_is_the_project() {
        let d = tempfile::tempdir().unwrap();
        let root = d.path().join("project");
        std::fs::create_dir_all(&root).unwrap();
        std::os::unix::fs::symlink(&root, d.path().join("link")).unwrap();
        let p = cache_dir_problem(&d.path().join("link"), &root, &root.join("reports")).unwrap();
        assert!(p.contains("is the pipeline's own directory"), "{p}");
    }
}
