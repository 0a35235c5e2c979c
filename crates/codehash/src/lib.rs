//! Code fingerprints of source trees, the code ingredient of the content-hash cache's task keys
//! (the key is specified in `pipeline::cache`; ARCHITECTURE.md, "Data flow"). Used by the root crate's build script and by `pipeline`.
//!
//! A fingerprint is blake3 over the files below some roots, in sorted order, each hashed as
//! (root index, `/`-separated path relative to its root, length, bytes), so it depends on the
//! sources only, not on where the checkout lives or on directory order. A root that is a file
//! is hashed under its file name.
//!
//! For Rust files the bytes hashed are the file's **normalized text** ([`rust_normalized`]),
//! which leaves out what cannot change what the library computes:
//! - comments, doc comments included;
//! - the amount of whitespace: each run of whitespace and comments becomes one space, so
//!   re-indenting or re-wrapping a line changes nothing, while `a b` and `ab` stay distinct;
//! - items under `#[cfg(test)]` (unit-test modules), and the files of modules declared
//!   `#[cfg(test)] mod name;`.
//!
//! Literals are kept verbatim. A file the lexer cannot read (an unterminated literal or
//! comment) is hashed as raw bytes, which is only more sensitive, never less. Other files
//! (`Cargo.toml`) are hashed as raw bytes.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// One lexical piece of Rust source: a literal (string, raw string, char), or a run of other
/// non-whitespace text up to the next literal, comment or whitespace.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Tok<'a> {
    text: &'a str,
    /// Whitespace or a comment came before it.
    space_before: bool,
    literal: bool,
}

fn is_ident_char(c: char) -> bool {
    c == '_' || c.is_alphanumeric()
}

/// Split `src` into pieces; `None` on an unterminated literal or block comment.
// (`flush!` clears `space` also where the caller sets it again at once.)
#[allow(unused_assignments)]
fn lex(src: &str) -> Option<Vec<Tok<'_>>> {
    let b = src.as_bytes();
    let n = b.len();
    let mut out = Vec::new();
    let mut i = 0;
    let mut space = false;
    // Start of the current run of plain text.
    let mut run: Option<usize> = None;
    macro_rules! flush {
        ($end:expr) => {
            if let Some(s) = run.take() {
                out.push(Tok { text: &src[s..$end], space_before: space, literal: false });
                space = false;
            }
        };
    }
    while i < n {
        let c = b[i];
        if c.is_ascii_whitespace() {
            flush!(i);
            space = true;
            i += 1;
            continue;
        }
        if c == b'/' && i + 1 < n && b[i + 1] == b'/' {
            flush!(i);
            while i < n && b[i] != b'\n' {
                i += 1;
            }
            space = true;
            continue;
        }
        if c == b'/' && i + 1 < n && b[i + 1] == b'*' {
            flush!(i);
            let mut depth = 1;
            i += 2;
            while depth > 0 {
                if i + 1 >= n {
                    return None;
                }
                if b[i] == b'/' && b[i + 1] == b'*' {
                    depth += 1;
                    i += 2;
                } else if b[i] == b'*' && b[i + 1] == b'/' {
                    depth -= 1;
                    i += 2;
                } else {
                    i += 1;
                }
            }
            space = true;
            continue;
        }
        // Raw strings: r"..", r#".."#, br.., cr.. (a prefix only where an identifier cannot
        // continue: `r` must not be the tail of an identifier such as `bar`).
        if !src[..i].chars().next_back().is_some_and(is_ident_char) {
            let plen = if c == b'r' {
                1
            } else if (c == b'b' || c == b'c') && i + 1 < n && b[i + 1] == b'r' {
                2
            } else {
                0
            };
            if plen > 0 {
                let mut j = i + plen;
                let mut hashes = 0;
                while j < n && b[j] == b'#' {
                    hashes += 1;
                    j += 1;
                }
                if j < n && b[j] == b'"' {
                    flush!(i);
                    j += 1;
                    let close: Vec<u8> = std::iter::once(b'"').chain(std::iter::repeat_n(b'#', hashes)).collect();
                    let end = b[j..].windows(close.len()).position(|w| w == close.as_slice())? + j + close.len();
                    out.push(Tok { text: &src[i..end], space_before: space, literal: true });
                    space = false;
                    i = end;
                    continue;
                }
            }
        }
        if c == b'"' {
            // A `b` or `c` prefix directly before stays in the run before it.
            flush!(i);
            let mut j = i + 1;
            loop {
                if j >= n {
                    return None;
                }
                match b[j] {
                    b'\\' => j += 2,
                    b'"' => break,
                    _ => j += 1,
                }
            }
            out.push(Tok { text: &src[i..=j], space_before: space, literal: true });
            space = false;
            i = j + 1;
            continue;
        }
        if c == b'\'' {
            // A char literal ('x', '\n', '\u{..}', '"') or a lifetime / label ('a).
            let rest = &src[i + 1..];
            let mut chars = rest.char_indices();
            let end = match chars.next() {
                Some((_, '\\')) => {
                    // Escape: the literal ends at the next quote after the escaped character.
                    let after = rest.get(2..)?;
                    Some(i + 1 + 2 + after.find('\'')? + 1)
                }
                Some(_) => match chars.next() {
                    Some((k, '\'')) => Some(i + 1 + k + 1),
                    _ => None,
                },
                None => return None,
            };
            if let Some(end) = end {
                flush!(i);
                out.push(Tok { text: &src[i..end], space_before: space, literal: true });
                space = false;
                i = end;
                continue;
            }
            // Lifetime: part of the plain run.
        }
        if run.is_none() {
            run = Some(i);
        }
        i += src[i..].chars().next().map_or(1, char::len_utf8);
    }
    flush!(n);
    Some(out)
}

/// The normalized text of Rust source `src` (see the crate doc) and the names of the modules it
/// declares as `#[cfg(test)] mod name;` (whose files are test-only). `None` when the lexer
/// cannot read it.
pub fn rust_normalized(src: &str) -> Option<(String, Vec<String>)> {
    let toks = lex(src)?;
    // Plain runs split further at punctuation, for matching attributes and brackets.
    let mut pieces: Vec<(String, bool, bool)> = Vec::new(); // (text, space_before, literal)
    for t in &toks {
        if t.literal {
            pieces.push((t.text.to_string(), t.space_before, true));
            continue;
        }
        let mut first = true;
        let mut cur = String::new();
        for ch in t.text.chars() {
            if is_ident_char(ch) || ch == '\'' {
                cur.push(ch);
            } else {
                if !cur.is_empty() {
                    pieces.push((std::mem::take(&mut cur), first && t.space_before, false));
                    first = false;
                }
                pieces.push((ch.to_string(), first && t.space_before, false));
                first = false;
            }
        }
        if !cur.is_empty() {
            pieces.push((cur, first && t.space_before, false));
        }
    }
    let is = |k: usize, s: &str| pieces.get(k).is_some_and(|p| !p.2 && p.0 == s);
    let mut keep = vec![true; pieces.len()];
    let mut test_mods = Vec::new();
    let mut k = 0;
    while k < pieces.len() {
        let attr = ["#", "[", "cfg", "(", "test", ")", "]"];
        if (0..attr.len()).all(|a| is(k + a, attr[a])) {
            // Skip the attribute and the item after it: up to a `;` at depth 0 or the `}`
            // closing a block opened at depth 0.
            let start = k;
            let mut j = k + attr.len();
            let mut depth = 0i32;
            let item_start = j;
            while j < pieces.len() {
                let p = &pieces[j];
                if !p.2 {
                    match p.0.as_str() {
                        "(" | "[" | "{" => depth += 1,
                        ")" | "]" => depth -= 1,
                        "}" => {
                            depth -= 1;
                            if depth == 0 {
                                break;
                            }
                        }
                        ";" if depth == 0 => break,
                        _ => {}
                    }
                }
                j += 1;
            }
            // `mod name;` (after optional visibility): a test-only module file.
            let words: Vec<&str> = pieces[item_start..j.min(pieces.len())].iter().map(|p| p.0.as_str()).collect();
            if is(j, ";") {
                if let Some(m) = words.iter().position(|w| *w == "mod") {
                    if m + 2 == words.len() {
                        test_mods.push(words[m + 1].to_string());
                    }
                }
            }
            for x in keep.iter_mut().take((j + 1).min(pieces.len())).skip(start) {
                *x = false;
            }
            k = j + 1;
            continue;
        }
        k += 1;
    }
    let mut out = String::with_capacity(src.len());
    let mut pending_space = false;
    for (p, keep) in pieces.iter().zip(&keep) {
        if !keep {
            pending_space = true;
            continue;
        }
        if (p.1 || pending_space) && !out.is_empty() {
            out.push(' ');
        }
        pending_space = false;
        out.push_str(&p.0);
    }
    Some((out, test_mods))
}

/// Every file below `dir` whose extension is in `exts`, skipping `target/` directories.
fn walk(dir: &Path, exts: &[&str], out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let p = e.path();
        if e.file_type()?.is_dir() {
            if e.file_name() != "target" {
                walk(&p, exts, out)?;
            }
        } else if p.extension().and_then(|x| x.to_str()).is_some_and(|x| exts.contains(&x)) {
            out.push(p);
        }
    }
    Ok(())
}

/// The directory holding the files of the modules that `file` declares (`mod x;` in
/// `src/lib.rs` or `a/mod.rs` lives next to it; in `a/b.rs`, in `a/b/`).
fn module_dir(file: &Path) -> PathBuf {
    let parent = file.parent().unwrap_or(Path::new("")).to_path_buf();
    match file.file_name().and_then(|f| f.to_str()) {
        Some("lib.rs" | "main.rs" | "mod.rs") => parent,
        _ => parent.join(file.file_stem().unwrap_or_default()),
    }
}

/// The fingerprint of `roots` (directories walked for files with an extension in `exts`, or
/// single files), hex, 64 characters. See the crate doc for the encoding.
pub fn hash_sources(roots: &[&Path], exts: &[&str]) -> std::io::Result<String> {
    let mut h = blake3::Hasher::new();
    for (k, root) in roots.iter().enumerate() {
        let mut files = Vec::new();
        if root.is_dir() {
            walk(root, exts, &mut files)?;
        } else {
            files.push(root.to_path_buf());
        }
        // Read and normalize everything first: a test-only module's file is left out.
        let mut texts = Vec::with_capacity(files.len());
        let mut test_only: BTreeSet<PathBuf> = BTreeSet::new();
        for p in &files {
            let bytes = std::fs::read(p)?;
            let is_rust = p.extension().is_some_and(|x| x == "rs");
            let norm = if is_rust { std::str::from_utf8(&bytes).ok().and_then(rust_normalized) } else { None };
            let bytes = match norm {
                Some((text, mods)) => {
                    let dir = module_dir(p);
                    for m in mods {
                        test_only.insert(dir.join(format!("{m}.rs")));
                        test_only.insert(dir.join(&m).join("mod.rs"));
                    }
                    text.into_bytes()
                }
                None => bytes,
            };
            let rel = if root.is_dir() {
                let c: Vec<String> = p.strip_prefix(root).unwrap_or(p).components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
                c.join("/")
            } else {
                p.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()
            };
            texts.push((rel, p.clone(), bytes));
        }
        texts.sort_by(|a, b| a.0.cmp(&b.0));
        for (rel, p, bytes) in texts {
            if test_only.contains(&p) {
                continue;
            }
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

    fn norm(s: &str) -> String {
        rust_normalized(s).expect("lexes").0
    }

    #[test]
    fn comments_and_whitespace_do_not_count_code_does() {
        let a = norm("fn f(x: u32) -> u32 {\n    // double it\n    x * 2 /* twice */\n}\n");
        assert_eq!(a, norm("/// Doc.\nfn f(x: u32) -> u32 { x * 2 }"));
        assert_eq!(a, "fn f(x: u32) -> u32 { x * 2 }");
        assert_ne!(a, norm("fn f(x: u32) -> u32 { x * 3 }"));
        // Whitespace presence is kept: `a & &b` and `a && b` differ, so do `ab` and `a b`.
        assert_ne!(norm("a & &b"), norm("a && b"));
        assert_ne!(norm("ab"), norm("a b"));
        // A comment between two pieces separates them.
        assert_eq!(norm("a/**/b"), "a b");
    }

    #[test]
    fn literals_are_kept_verbatim() {
        assert_eq!(norm(r#"let s = "a  // not a comment   b";"#), r#"let s = "a  // not a comment   b";"#);
        assert_eq!(norm(r##"let s = r#"x " /* y */ "#;"##), r##"let s = r#"x " /* y */ "#;"##);
        assert_eq!(norm(r#"let s = r"\"; // c"#), r#"let s = r"\";"#);
        assert_eq!(norm(r#"let c = '"'; let d = '\''; // x"#), r#"let c = '"'; let d = '\'';"#);
        assert_eq!(norm(r#"let b = b"\"/*"; x"#), r#"let b = b"\"/*"; x"#);
        assert_eq!(norm("fn f<'a>(x: &'a str) -> &'a str { 'l: loop { break 'l x; } }"), "fn f<'a>(x: &'a str) -> &'a str { 'l: loop { break 'l x; } }");
        assert_ne!(norm(r#"let s = "a b";"#), norm(r#"let s = "a  b";"#));
        // An identifier ending in r before a string is not a raw-string prefix.
        assert_eq!(norm(r#"bar"\"" x"#), r#"bar"\"" x"#);
    }

    #[test]
    fn test_items_are_left_out() {
        let lib = "pub fn f() -> u32 { 1 }\n";
        let with = format!("{lib}\n#[cfg(test)]\nmod tests {{\n    use super::*;\n    #[test]\n    fn t() {{ assert_eq!(f(), 1); let s = \"}}\"; }}\n}}\n");
        assert_eq!(norm(&with), norm(lib));
        assert_eq!(norm("#[cfg(test)]\nuse std::fmt;\nfn g() {}"), "fn g() {}");
        let (_, mods) = rust_normalized("#[cfg(test)]\nmod testutil;\npub mod real;").unwrap();
        assert_eq!(mods, vec!["testutil".to_string()]);
        // Not only test: kept.
        assert_eq!(norm("#[cfg(any(test, feature = \"x\"))] fn h() {}"), "#[cfg(any(test, feature = \"x\"))] fn h() {}");
    }

    /// Every Rust file of this workspace lexes (none falls back to raw bytes), and stripping
    /// `#[cfg(test)]` items removes every unit-test module: no `#[test]` is left.
    #[test]
    fn the_workspace_sources_lex_and_lose_their_tests() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut files = Vec::new();
        walk(&root.join("crates"), &["rs"], &mut files).unwrap();
        walk(&root.join("src"), &["rs"], &mut files).unwrap();
        files.retain(|p| p.components().any(|c| c.as_os_str() == "src"));
        assert!(files.len() > 50, "{} files", files.len());
        for p in &files {
            let src = std::fs::read_to_string(p).unwrap();
            let (norm, _) = rust_normalized(&src).unwrap_or_else(|| panic!("{} does not lex", p.display()));
            assert!(norm.len() < src.len(), "{}", p.display());
            if !p.ends_with("testutil.rs") {
                assert!(!norm.contains("#[test]"), "{}: a unit test survived", p.display());
            }
        }
    }

    #[test]
    fn unreadable_sources_are_hashed_raw() {
        assert!(rust_normalized("let s = \"open").is_none());
        assert!(rust_normalized("/* open").is_none());
    }

    #[test]
    fn tree_fingerprint_ignores_location_comments_tests_and_other_files() {
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        for d in [a.path(), b.path()] {
            std::fs::create_dir_all(d.join("src")).unwrap();
            std::fs::write(d.join("src/lib.rs"), "pub fn f() {}\n#[cfg(test)]\nmod testutil;\n").unwrap();
            std::fs::write(d.join("src/testutil.rs"), "pub fn helper() {}").unwrap();
            std::fs::write(d.join("notes.txt"), "ignored").unwrap();
        }
        let fp = |d: &Path| hash_sources(&[d], &["rs"]).unwrap();
        let fa = fp(a.path());
        assert_eq!(fa.len(), 64);
        assert_eq!(fa, fp(b.path()), "location");
        std::fs::write(a.path().join("notes.txt"), "changed").unwrap();
        std::fs::write(a.path().join("src/testutil.rs"), "pub fn helper() { changed() }").unwrap();
        std::fs::write(a.path().join("src/lib.rs"), "// a comment\npub fn f() {}\n#[cfg(test)]\nmod testutil;\n").unwrap();
        assert_eq!(fa, fp(a.path()), "comments, test-only files and other extensions");
        std::fs::write(a.path().join("src/lib.rs"), "pub fn f() { g() }\n#[cfg(test)]\nmod testutil;\n").unwrap();
        assert_ne!(fa, fp(a.path()), "code");
        std::fs::write(a.path().join("src/extra.rs"), "").unwrap();
        assert_ne!(fp(a.path()), fp(b.path()), "a new file");
        // A single-file root hashes under its file name.
        let f1 = hash_sources(&[&a.path().join("src/lib.rs")], &["rs"]).unwrap();
        std::fs::write(b.path().join("src/lib.rs"), "pub fn f() { g() }").unwrap();
        assert_eq!(f1, hash_sources(&[&b.path().join("src/lib.rs")], &["rs"]).unwrap());
    }
}
