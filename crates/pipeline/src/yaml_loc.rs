//! Source locations for YAML paths.
//!
//! serde_yaml reports a line and column for syntax and type errors, but a value deserialized
//! into a struct carries no position, so a semantic error ("ladder pressures must decrease")
//! found later would have none. This module re-locates a path such as `shapes[1].s[0]` in the
//! source text: [`Outline`] is a small parser of the block-YAML subset used by studies (block
//! mappings and sequences, single-line flow collections, plain and quoted scalars, comments).
//! It does not need to accept all of YAML: serde_yaml has already accepted the file, and for a
//! construct the outline does not understand, [`Outline::locate`] falls back to the nearest
//! enclosing key it did find.
//!
//! Nesting: the outline descends at most [`MAX_DEPTH`] collections (block or flow) and treats
//! anything deeper as one leaf, recording where ([`Outline::too_deep`]), so a hostile file
//! (`[[[[...` 200 000 deep, or 200 000 `- ` on one line) cannot overflow the stack. The limit
//! is serde_yaml's own recursion limit, so no file that serde_yaml accepts is cut; the schema
//! stage rejects a too-deep file from the outline before serde_yaml sees it (libyaml's scanner
//! takes time quadratic in the depth of flow collections: minutes at 200 000).

use std::collections::HashMap;
use std::fmt;

/// The deepest nesting of collections (lists and mappings) the outline follows and a file may
/// have: serde_yaml's recursion limit (see the module doc).
pub const MAX_DEPTH: usize = 128;

/// One step of a path into a YAML document.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    /// A mapping key.
    Key(String),
    /// A sequence index (0-based).
    Index(usize),
}

/// A path into a YAML document, displayed like serde_yaml's: `shapes[1].s`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct YamlPath(pub Vec<Seg>);

impl YamlPath {
    /// The empty path (the document).
    pub fn root() -> YamlPath {
        YamlPath(Vec::new())
    }

    /// This path extended by a key.
    pub fn key(&self, k: &str) -> YamlPath {
        let mut p = self.clone();
        p.0.push(Seg::Key(k.to_string()));
        p
    }

    /// This path extended by an index.
    pub fn index(&self, i: usize) -> YamlPath {
        let mut p = self.clone();
        p.0.push(Seg::Index(i));
        p
    }

    /// Parse serde_yaml's path notation (`.` for the root, `a.b[2].c`, `?` for an unknown
    /// step). Unknown steps end the path: a prefix still locates something useful.
    pub fn parse_serde(s: &str) -> YamlPath {
        let mut segs = Vec::new();
        if s == "." {
            return YamlPath(segs);
        }
        let mut rest = s.strip_prefix('.').unwrap_or(s);
        while !rest.is_empty() {
            if let Some(r) = rest.strip_prefix('[') {
                let Some(end) = r.find(']') else { break };
                let Ok(i) = r[..end].parse() else { break };
                segs.push(Seg::Index(i));
                rest = &r[end + 1..];
            } else if let Some(r) = rest.strip_prefix('.') {
                rest = r;
            } else {
                let end = rest.find(['.', '[']).unwrap_or(rest.len());
                let key = &rest[..end];
                if key == "?" {
                    break;
                }
                segs.push(Seg::Key(key.to_string()));
                rest = &rest[end..];
            }
        }
        YamlPath(segs)
    }
}

impl fmt::Display for YamlPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() {
            return f.write_str("(document)");
        }
        for (i, s) in self.0.iter().enumerate() {
            match s {
                Seg::Key(k) if i == 0 => write!(f, "{k}")?,
                Seg::Key(k) => write!(f, ".{k}")?,
                Seg::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

/// A 1-based line and column (characters).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pos {
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub col: usize,
}

#[derive(Debug)]
enum Node {
    Map(Vec<(String, Pos, Node)>),
    Seq(Vec<(Pos, Node)>),
    Leaf(Pos),
}

/// One logical line: `- ` prefixes are split off into their own entries so that a sequence
/// item's mapping starts at the column after the dash, as YAML's indentation rules say.
#[derive(Debug)]
struct VLine {
    line: usize,
    indent: usize,
    text: String,
}

/// The block structure of a YAML text, for locating paths.
#[derive(Debug)]
pub struct Outline {
    root: Node,
    start: Pos,
    too_deep: Option<Pos>,
}

impl Outline {
    /// Build the outline of `text` (never fails; unknown constructs become leaves).
    pub fn parse(text: &str) -> Outline {
        let lines = vlines(text);
        let start = lines
            .first()
            .map(|l| Pos { line: l.line, col: l.indent + 1 })
            .unwrap_or(Pos { line: 1, col: 1 });
        let mut i = 0;
        let mut deep = None;
        let root = if lines.is_empty() {
            Node::Leaf(start)
        } else {
            block(&lines, &mut i, lines[0].indent, 0, &mut deep)
        };
        Outline { root, start, too_deep: deep }
    }

    /// The first collection nested deeper than [`MAX_DEPTH`], if any (the outline stops there).
    pub fn too_deep(&self) -> Option<Pos> {
        self.too_deep
    }

    /// Position of `path`: the value when it is a scalar, else its key (or sequence dash).
    /// A path that leaves the outline resolves to the deepest step found.
    pub fn locate(&self, path: &YamlPath) -> Pos {
        let mut node = &self.root;
        let mut best = self.start;
        for seg in &path.0 {
            match (seg, node) {
                (Seg::Key(k), Node::Map(es)) => match es.iter().find(|(key, _, _)| key == k) {
                    Some((_, p, child)) => {
                        best = *p;
                        node = child;
                    }
                    None => return best,
                },
                (Seg::Index(i), Node::Seq(items)) => match items.get(*i) {
                    Some((p, child)) => {
                        best = *p;
                        node = child;
                    }
                    None => return best,
                },
                _ => return best,
            }
        }
        match node {
            Node::Leaf(p) if !path.0.is_empty() => *p,
            _ => best,
        }
    }

    /// Position of the key `path` itself (for "this key is not allowed here").
    pub fn locate_key(&self, path: &YamlPath) -> Pos {
        let mut node = &self.root;
        let mut best = self.start;
        for seg in &path.0 {
            let next = match (seg, node) {
                (Seg::Key(k), Node::Map(es)) => {
                    es.iter().find(|(key, _, _)| key == k).map(|(_, p, c)| (*p, c))
                }
                (Seg::Index(i), Node::Seq(items)) => items.get(*i).map(|(p, c)| (*p, c)),
                _ => None,
            };
            match next {
                Some((p, c)) => {
                    best = p;
                    node = c;
                }
                None => return best,
            }
        }
        best
    }
}

impl Outline {
    /// Every key given twice in one mapping, in file order: the path of the mapping, the key,
    /// the position of the repeat and of the first occurrence.
    pub fn duplicate_keys(&self) -> Vec<(YamlPath, String, Pos, Pos)> {
        let mut out = Vec::new();
        // An explicit stack: the outline is at most MAX_DEPTH deep, but no recursion is needed.
        let mut stack = vec![(YamlPath::root(), &self.root)];
        while let Some((path, node)) = stack.pop() {
            match node {
                Node::Map(es) => {
                    let mut seen: HashMap<&str, Pos> = HashMap::new();
                    for (k, p, child) in es {
                        match seen.get(k.as_str()) {
                            Some(first) => out.push((path.clone(), k.clone(), *p, *first)),
                            None => {
                                seen.insert(k, *p);
                            }
                        }
                        stack.push((path.key(k), child));
                    }
                }
                Node::Seq(items) => {
                    for (j, (_, child)) in items.iter().enumerate() {
                        stack.push((path.index(j), child));
                    }
                }
                Node::Leaf(_) => {}
            }
        }
        out.sort_by_key(|d| (d.2.line, d.2.col));
        out
    }
}

/// Remove a trailing comment: `#` at the start or after whitespace, outside quotes.
fn strip_comment(line: &str) -> &str {
    let mut quote: Option<char> = None;
    let mut prev_ws = true;
    for (i, c) in line.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => quote = Some(c),
            None if c == '#' && prev_ws => return &line[..i],
            None => {}
        }
        prev_ws = c.is_whitespace();
    }
    line
}

fn vlines(text: &str) -> Vec<VLine> {
    let mut out = Vec::new();
    for (n, raw) in text.lines().enumerate() {
        let s = strip_comment(raw).trim_end();
        if s.trim().is_empty() || s.starts_with("---") || s.starts_with("...") || s.starts_with('%')
        {
            continue;
        }
        let indent = s.len() - s.trim_start_matches(' ').len();
        let mut col = indent;
        let mut rest = &s[indent..];
        loop {
            if rest == "-" || rest.starts_with("- ") {
                out.push(VLine { line: n + 1, indent: col, text: "-".into() });
                let after = &rest[1..];
                let trimmed = after.trim_start();
                // Count only the skipped whitespace: a line of 200 000 dashes stays linear.
                col += 1 + after[..after.len() - trimmed.len()].chars().count();
                rest = trimmed;
                if rest.is_empty() {
                    break;
                }
            } else {
                out.push(VLine { line: n + 1, indent: col, text: rest.to_string() });
                break;
            }
        }
    }
    out
}

/// Split `key: rest` into the key, the column offset (characters) of `rest`, and `rest`.
fn split_key(text: &str) -> Option<(String, usize, &str)> {
    let first = text.chars().next()?;
    let (key, after_key_byte) = if first == '"' || first == '\'' {
        let close = text[1..].find(first)? + 1;
        (text[1..close].to_string(), close + 1)
    } else if first == '[' || first == '{' {
        return None;
    } else {
        let b = text.as_bytes();
        let mut idx = None;
        for i in 0..b.len() {
            if b[i] == b':' && (i + 1 == b.len() || b[i + 1] == b' ') {
                idx = Some(i);
                break;
            }
        }
        let i = idx?;
        (text[..i].trim_end().to_string(), i)
    };
    let after = text[after_key_byte..].trim_start();
    let after = after.strip_prefix(':')?;
    let rest = after.trim_start();
    let offset = text.chars().count() - rest.chars().count();
    Some((key, offset, rest))
}

fn block(v: &[VLine], i: &mut usize, indent: usize, depth: usize, deep: &mut Option<Pos>) -> Node {
    let first = &v[*i];
    let collection =
        first.text == "-" || first.text.starts_with(['[', '{']) || split_key(&first.text).is_some();
    if depth >= MAX_DEPTH && collection {
        // Too deep to follow: this line and everything indented at least as far is one leaf.
        let pos = Pos { line: first.line, col: indent + 1 };
        deep.get_or_insert(pos);
        *i += 1;
        while *i < v.len() && v[*i].indent >= indent {
            *i += 1;
        }
        return Node::Leaf(pos);
    }
    if first.text == "-" {
        let mut items = Vec::new();
        while *i < v.len() && v[*i].indent == indent && v[*i].text == "-" {
            let pos = Pos { line: v[*i].line, col: indent + 1 };
            *i += 1;
            let child = if *i < v.len() && v[*i].indent > indent {
                let ci = v[*i].indent;
                block(v, i, ci, depth + 1, deep)
            } else {
                Node::Leaf(pos)
            };
            items.push((pos, child));
        }
        Node::Seq(items)
    } else if split_key(&first.text).is_some() {
        let mut entries = Vec::new();
        while *i < v.len() && v[*i].indent == indent {
            let Some((key, off, rest)) = split_key(&v[*i].text) else { break };
            let kpos = Pos { line: v[*i].line, col: indent + 1 };
            let line = v[*i].line;
            let rest = rest.to_string();
            *i += 1;
            let child = if !rest.is_empty() {
                // Continuation lines of a multi-line scalar or block literal belong to this value.
                while *i < v.len() && v[*i].indent > indent {
                    *i += 1;
                }
                inline(&rest, line, indent + off, depth + 1, deep)
            } else if *i < v.len()
                && (v[*i].indent > indent || (v[*i].indent == indent && v[*i].text == "-"))
            {
                let ci = v[*i].indent;
                block(v, i, ci, depth + 1, deep)
            } else {
                Node::Leaf(kpos)
            };
            entries.push((key, kpos, child));
        }
        Node::Map(entries)
    } else {
        let pos = Pos { line: first.line, col: indent + 1 };
        let text = first.text.clone();
        *i += 1;
        while *i < v.len() && v[*i].indent > indent {
            *i += 1;
        }
        inline(&text, pos.line, indent, depth, deep)
    }
}

/// A value written on one line starting at 0-based column `col0`, at nesting `depth`.
fn inline(text: &str, line: usize, col0: usize, depth: usize, deep: &mut Option<Pos>) -> Node {
    let chars: Vec<char> = text.chars().collect();
    let mut k = 0;
    flow(&chars, &mut k, line, col0, depth, deep)
}

fn skip_ws(c: &[char], k: &mut usize) {
    while *k < c.len() && c[*k].is_whitespace() {
        *k += 1;
    }
}

fn flow(
    c: &[char],
    k: &mut usize,
    line: usize,
    col0: usize,
    depth: usize,
    deep: &mut Option<Pos>,
) -> Node {
    skip_ws(c, k);
    let pos = Pos { line, col: col0 + *k + 1 };
    if *k >= c.len() {
        return Node::Leaf(pos);
    }
    if depth >= MAX_DEPTH && matches!(c[*k], '[' | '{') {
        // Too deep to follow: the rest of the line is one leaf.
        deep.get_or_insert(pos);
        *k = c.len();
        return Node::Leaf(pos);
    }
    match c[*k] {
        '[' => {
            *k += 1;
            let mut items = Vec::new();
            loop {
                skip_ws(c, k);
                if *k >= c.len() {
                    break;
                }
                if c[*k] == ']' {
                    *k += 1;
                    break;
                }
                let p = Pos { line, col: col0 + *k + 1 };
                let node = flow(c, k, line, col0, depth + 1, deep);
                items.push((p, node));
                skip_ws(c, k);
                if *k < c.len() && c[*k] == ',' {
                    *k += 1;
                } else {
                    if *k < c.len() && c[*k] == ']' {
                        *k += 1;
                    }
                    break;
                }
            }
            Node::Seq(items)
        }
        '{' => {
            *k += 1;
            let mut entries = Vec::new();
            loop {
                skip_ws(c, k);
                if *k >= c.len() {
                    break;
                }
                if c[*k] == '}' {
                    *k += 1;
                    break;
                }
                let kp = Pos { line, col: col0 + *k + 1 };
                let key_start = *k;
                let key: String = if c[*k] == '"' || c[*k] == '\'' {
                    let q = c[*k];
                    *k += 1;
                    let s = *k;
                    while *k < c.len() && c[*k] != q {
                        *k += 1;
                    }
                    let key = c[s..*k].iter().collect();
                    *k = (*k + 1).min(c.len());
                    key
                } else {
                    while *k < c.len() && c[*k] != ':' && c[*k] != ',' && c[*k] != '}' {
                        *k += 1;
                    }
                    c[key_start..*k].iter().collect::<String>().trim().to_string()
                };
                skip_ws(c, k);
                let value = if *k < c.len() && c[*k] == ':' {
                    *k += 1;
                    flow(c, k, line, col0, depth + 1, deep)
                } else {
                    Node::Leaf(kp)
                };
                entries.push((key, kp, value));
                skip_ws(c, k);
                if *k < c.len() && c[*k] == ',' {
                    *k += 1;
                } else {
                    if *k < c.len() && c[*k] == '}' {
                        *k += 1;
                    }
                    break;
                }
            }
            Node::Map(entries)
        }
        q @ ('"' | '\'') => {
            *k += 1;
            while *k < c.len() && c[*k] != q {
                *k += 1;
            }
            *k = (*k + 1).min(c.len());
            Node::Leaf(pos)
        }
        _ => {
            while *k < c.len() && !matches!(c[*k], ',' | ']' | '}') {
                *k += 1;
            }
            Node::Leaf(pos)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str = "\
# comment
name: tetra   # trailing comment
sizes: [100, 400,  1600]
shapes:
  - kind: tetrahedron
  - kind: octahedral
    s: [0, 0.5]
ladder:
  p_jam: 1.0e-4
  steps:
  - 5.0e-5
  - 2.0e-5
protocol: {minimizer: lbfgs, tolerances: {gradient: 1e-9}}
\"quoted key\": 3
";

    fn at(path: &str) -> (usize, usize) {
        let p = Outline::parse(DOC).locate(&YamlPath::parse_serde(path));
        (p.line, p.col)
    }

    #[test]
    fn scalars_keys_and_items_are_located() {
        assert_eq!(at("name"), (2, 7));
        assert_eq!(at("sizes"), (3, 1));
        assert_eq!(at("sizes[0]"), (3, 9));
        assert_eq!(at("sizes[2]"), (3, 20));
        assert_eq!(at("shapes[1]"), (6, 3));
        assert_eq!(at("shapes[1].kind"), (6, 11));
        assert_eq!(at("shapes[1].s[1]"), (7, 12));
        assert_eq!(at("ladder.p_jam"), (9, 10));
        assert_eq!(at("ladder.steps[1]"), (12, 5));
        assert_eq!(at("protocol.tolerances.gradient"), (13, 53));
        assert_eq!(at("quoted key"), (14, 15));
    }

    #[test]
    fn unknown_steps_fall_back_to_the_deepest_known_key() {
        assert_eq!(at("ladder.nothing"), (8, 1));
        assert_eq!(at("shapes[7]"), (4, 1));
        assert_eq!(at("."), (2, 1));
        let key = Outline::parse(DOC).locate_key(&YamlPath::parse_serde("ladder.p_jam"));
        assert_eq!((key.line, key.col), (9, 3));
    }

    #[test]
    fn the_outline_stops_at_max_depth() {
        let deep = format!("a: {}1\nb: 2\n", "[".repeat(MAX_DEPTH + 10));
        let o = Outline::parse(&deep);
        // The mapping is level 1, `a`'s list level 2: the first list too deep is at level 129.
        assert_eq!(o.too_deep(), Some(Pos { line: 1, col: 3 + MAX_DEPTH }));
        let p = o.locate(&YamlPath::parse_serde("b"));
        assert_eq!((p.line, p.col), (2, 4));
        let dashes = format!("a:\n  {}1\n", "- ".repeat(MAX_DEPTH + 10));
        assert_eq!(Outline::parse(&dashes).too_deep().map(|p| p.line), Some(2));
        assert_eq!(Outline::parse(DOC).too_deep(), None);
        // Exactly MAX_DEPTH levels (a mapping and 127 lists) are followed.
        let limit = format!("a: {}1{}\n", "[".repeat(MAX_DEPTH - 1), "]".repeat(MAX_DEPTH - 1));
        assert_eq!(Outline::parse(&limit).too_deep(), None);
    }

    #[test]
    fn serde_paths_round_trip() {
        let p = YamlPath::parse_serde("shapes[1].s[0]");
        assert_eq!(
            p.0,
            vec![Seg::Key("shapes".into()), Seg::Index(1), Seg::Key("s".into()), Seg::Index(0)]
        );
        assert_eq!(p.to_string(), "shapes[1].s[0]");
        assert_eq!(YamlPath::parse_serde("a.?.b").0, vec![Seg::Key("a".into())]);
    }
}
