//! Reading extended XYZ text (see the parent module for the format).

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

use crate::xyz::is_reserved;
use crate::{CellMode, Meta, Packing, PackingError, MAX_GRAINS};

/// The largest number of columns `Properties` may declare for a grain line (all properties
/// together). Why a bound: the widths come from the file and size the reader's buffers; ASE
/// and OVITO files have a few dozen columns at most, ours have 11.
pub const MAX_COLUMNS: usize = 1000;

/// Tolerances of the reader. Each compares numbers read from a file that may have been
/// written by another program with fewer digits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReadTolerances {
    /// Largest accepted | |q| - 1 | for an orientation (dimensionless, absolute); within it q is
    /// normalised, beyond it the file is rejected. Default 1e-5: a quaternion printed with six
    /// significant digits is off by up to ~1e-6.
    pub quaternion_norm: f64,
    /// Up to this | |q|² - 1 | (dimensionless, absolute) q is taken as written, bit for bit, so
    /// that our own files round-trip exactly. Default 1e-14: a normalised quaternion's |q|²
    /// computed in f64 is within a few ulp (~1e-16) of 1.
    pub quaternion_exact: f64,
    /// Largest accepted |h~ s - r| (length unit V_p^(1/3), absolute) between the `frac` and
    /// `pos` columns when both are present. Default 1e-6: ASE prints positions with 8
    /// decimals (error 5e-9).
    pub pos_frac: f64,
    /// Largest accepted max_ij |Lattice_ij - h~_ij| / max_ij |h~_ij| (dimensionless) between
    /// `Lattice` and the h~ built from `metric` when both are present. Default 1e-7 (the
    /// same 8-decimal writers on cells of size ~10).
    pub lattice_metric: f64,
    /// Largest accepted |V_p - 1| (dimensionless, absolute). Every shape has unit volume and
    /// lengths are in V_p^(1/3), so `V_p` records the unit and is not a free parameter: within
    /// this tolerance it is read as 1 exactly, beyond it the file is rejected (a V_p = 2 would
    /// double φ = N V_p / V). Default 1e-6: a 1 printed with six significant digits.
    pub grain_volume: f64,
}

impl Default for ReadTolerances {
    fn default() -> Self {
        ReadTolerances { quaternion_norm: 1e-5, quaternion_exact: 1e-14, pos_frac: 1e-6, lattice_metric: 1e-7, grain_volume: 1e-6 }
    }
}

/// A malformed packing file: the 1-based line and what was wrong there.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}: {kind}")]
pub struct XyzError {
    /// 1-based line number (line 1 holds N, line 2 the comment line, grains from line 3).
    pub line: usize,
    /// What was expected and what was found.
    pub kind: XyzErrorKind,
}

/// What went wrong in a packing file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum XyzErrorKind {
    /// The file ended before a required line.
    #[error("unexpected end of file: expected {expected}")]
    UnexpectedEof {
        /// What the line should have held.
        expected: &'static str,
    },
    /// Line 1 is not a positive integer.
    #[error("expected the number of grains N (a positive integer), found {found:?}")]
    BadCount {
        /// The line's text.
        found: String,
    },
    /// Line 1 declares more grains than [`MAX_GRAINS`](crate::MAX_GRAINS).
    #[error("N = {declared} grains exceeds the largest supported N = {max}")]
    TooManyGrains {
        /// N from line 1.
        declared: usize,
        /// The largest accepted N.
        max: usize,
    },
    /// The comment line cannot be split into key=value pairs.
    #[error("malformed comment line: {0}")]
    Syntax(String),
    /// A key appears twice on the comment line.
    #[error("key {0:?} appears twice")]
    DuplicateKey(String),
    /// A required key is absent.
    #[error("missing key {0}=...")]
    MissingKey(&'static str),
    /// A key's value is not of the expected form.
    #[error("key {key}: expected {expected}, found {found:?}")]
    BadValue {
        /// The key.
        key: String,
        /// The expected form.
        expected: &'static str,
        /// The value found.
        found: String,
    },
    /// The `Properties` key does not describe the needed columns.
    #[error("Properties: {0}")]
    Properties(String),
    /// The shape is none of the known names.
    #[error("unknown shape {0:?}: expected tetrahedron, cube, octahedral or sphere")]
    UnknownShape(String),
    /// The shape cannot be built (e.g. s outside [0, 1]).
    #[error("shape: {0}")]
    Shape(geom::GeomError),
    /// The lattice or metric is not a valid cell (singular, left-handed, not SPD).
    #[error("bad cell: {0}")]
    Cell(String),
    /// `Lattice` disagrees with the h~ built from `metric`.
    #[error("Lattice disagrees with metric: relative difference {difference:e} exceeds {tolerance:e}")]
    LatticeMetricMismatch {
        /// max |Lattice_ij - h~_ij| / max |h~_ij|.
        difference: f64,
        /// The tolerance.
        tolerance: f64,
    },
    /// A grain line has the wrong number of columns.
    #[error("expected {expected} columns ({layout}), found {found}")]
    ColumnCount {
        /// Columns declared by `Properties`.
        expected: usize,
        /// Columns found.
        found: usize,
        /// The `Properties` value.
        layout: String,
    },
    /// A numeric column is not a finite float.
    #[error("column {column} ({property}): expected a finite float, found {found:?}")]
    BadFloat {
        /// 1-based column.
        column: usize,
        /// The property the column belongs to.
        property: String,
        /// The text found.
        found: String,
    },
    /// The number of grain lines differs from N.
    #[error("line 1 declares N = {declared} grains but the file has {found}")]
    CountMismatch {
        /// N from line 1.
        declared: usize,
        /// Grain lines found (counted up to the first unexpected line).
        found: usize,
    },
    /// An orientation is too far from a unit quaternion.
    #[error("orientation has norm {norm}, not a unit quaternion within {tolerance:e}")]
    NonUnitQuaternion {
        /// |q| as read.
        norm: f64,
        /// The tolerance on | |q| - 1 |.
        tolerance: f64,
    },
    /// A fractional coordinate is beyond what the pair search handles exactly
    /// ([`cell::PairSearchConfig::max_abs_fractional`]).
    #[error("fractional coordinate s{axis} = {value:e} is out of range: expected |s{axis}| <= {limit:e} (lattice units)")]
    CoordinateRange {
        /// 1, 2 or 3: which fractional coordinate.
        axis: usize,
        /// Its value.
        value: f64,
        /// The largest accepted |s_k|.
        limit: f64,
    },
    /// `pos` and `frac` disagree.
    #[error("pos and frac disagree: |h~ s - r| = {distance:e} exceeds {tolerance:e}")]
    PosFracMismatch {
        /// |h~ s - r| (V_p^(1/3)).
        distance: f64,
        /// The tolerance.
        tolerance: f64,
    },
    /// The packing read breaks an invariant.
    #[error("{0}")]
    Packing(PackingError),
}

fn err(line: usize, kind: XyzErrorKind) -> XyzError {
    XyzError { line, kind }
}

/// Read a packing with the default [`ReadTolerances`].
pub fn from_xyz(text: &str) -> Result<Packing, XyzError> {
    from_xyz_with(text, &ReadTolerances::default())
}

/// Split the comment line into `(key, value)` pairs: `key=value`, `key="value with blanks"`
/// (with `\"` and `\\` escapes), `key={value}`, or a bare `key` (value `T`, as in ASE).
fn parse_comment(line: &str) -> Result<Vec<(String, String)>, String> {
    let chars: Vec<char> = line.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        if chars[i].is_whitespace() {
            i += 1;
            continue;
        }
        let start = i;
        while i < chars.len() && chars[i] != '=' && !chars[i].is_whitespace() {
            if chars[i] == '"' {
                return Err(format!("unexpected quote at character {}", i + 1));
            }
            i += 1;
        }
        let key: String = chars[start..i].iter().collect();
        if key.is_empty() {
            return Err(format!("empty key at character {}", i + 1));
        }
        if i >= chars.len() || chars[i] != '=' {
            out.push((key, "T".to_string()));
            continue;
        }
        i += 1; // '='
        let mut value = String::new();
        if i < chars.len() && chars[i] == '"' {
            i += 1;
            loop {
                match chars.get(i) {
                    None => return Err(format!("unterminated quoted value of key {key}")),
                    Some('"') => {
                        i += 1;
                        break;
                    }
                    Some('\\') if i + 1 < chars.len() => {
                        value.push(chars[i + 1]);
                        i += 2;
                    }
                    Some(&c) => {
                        value.push(c);
                        i += 1;
                    }
                }
            }
        } else if i < chars.len() && chars[i] == '{' {
            i += 1;
            loop {
                match chars.get(i) {
                    None => return Err(format!("unterminated {{...}} value of key {key}")),
                    Some('}') => {
                        i += 1;
                        break;
                    }
                    Some(&c) => {
                        value.push(c);
                        i += 1;
                    }
                }
            }
        } else {
            while i < chars.len() && !chars[i].is_whitespace() {
                value.push(chars[i]);
                i += 1;
            }
        }
        if i < chars.len() && !chars[i].is_whitespace() {
            return Err(format!("expected a blank after the value of key {key} at character {}", i + 1));
        }
        out.push((key, value));
    }
    Ok(out)
}

/// A finite float, or `None`.
fn parse_float(t: &str) -> Option<f64> {
    t.parse::<f64>().ok().filter(|x| x.is_finite())
}

/// `n` blank-separated finite floats.
fn parse_floats(key: &str, v: &str, n: usize, expected: &'static str) -> Result<Vec<f64>, XyzErrorKind> {
    let bad = || XyzErrorKind::BadValue { key: key.to_string(), expected, found: v.to_string() };
    let xs: Vec<f64> = v.split_whitespace().map(parse_float).collect::<Option<_>>().ok_or_else(bad)?;
    if xs.len() != n {
        return Err(bad());
    }
    Ok(xs)
}

/// Column layout from `Properties`: the first column of each needed property.
struct Layout {
    ncols: usize,
    /// `(name, first column, width)` of every property, for error messages.
    props: Vec<(String, usize, usize)>,
    pos: usize,
    orientation: usize,
    frac: Option<usize>,
}

fn parse_properties(v: &str) -> Result<Layout, String> {
    let parts: Vec<&str> = v.split(':').collect();
    if !parts.len().is_multiple_of(3) || parts.is_empty() {
        return Err(format!("expected name:type:count triples, found {v:?}"));
    }
    let mut props = Vec::new();
    let (mut pos, mut orientation, mut frac) = (None, None, None);
    let mut col: usize = 0;
    for t in parts.chunks(3) {
        let (name, ty) = (t[0], t[1]);
        let width: usize = t[2]
            .parse()
            .ok()
            .filter(|&w| w > 0)
            .ok_or_else(|| format!("property {name}: expected a positive column count, found {:?}", t[2]))?;
        let end = col.checked_add(width).filter(|&e| e <= MAX_COLUMNS).ok_or_else(|| {
            format!("property {name}: {width} columns after {col} exceed the largest supported total of {MAX_COLUMNS} columns")
        })?;
        if !matches!(ty, "S" | "R" | "I" | "L") {
            return Err(format!("property {name}: expected type S, R, I or L, found {ty:?}"));
        }
        let slot = if name.eq_ignore_ascii_case("pos") || name.eq_ignore_ascii_case("positions") {
            Some((&mut pos, 3))
        } else if name.eq_ignore_ascii_case("orientation") {
            Some((&mut orientation, 4))
        } else if name.eq_ignore_ascii_case("frac") {
            Some((&mut frac, 3))
        } else {
            None
        };
        if let Some((slot, need)) = slot {
            if ty != "R" || width != need {
                return Err(format!("property {name} must be of type R with {need} columns, found {ty}:{width}"));
            }
            if slot.is_some() {
                return Err(format!("property {name} is listed twice"));
            }
            *slot = Some(col);
        }
        props.push((name.to_string(), col, width));
        col = end;
    }
    Ok(Layout {
        ncols: col,
        props,
        pos: pos.ok_or("no pos:R:3 column")?,
        orientation: orientation.ok_or("no orientation:R:4 column (quaternion x y z w)")?,
        frac,
    })
}

impl Layout {
    fn property_of(&self, col: usize) -> String {
        self.props
            .iter()
            .find(|(_, c, w)| (*c..*c + *w).contains(&col))
            .map(|(n, _, _)| n.clone())
            .unwrap_or_default()
    }
}

/// Read a packing (see [`crate::xyz`] for the format and what is required).
pub fn from_xyz_with(text: &str, tol: &ReadTolerances) -> Result<Packing, XyzError> {
    let mut lines = text.lines().enumerate().map(|(k, l)| (k + 1, l));
    let (ln, first) = lines.next().ok_or(err(1, XyzErrorKind::UnexpectedEof { expected: "the number of grains N" }))?;
    let n: usize = first
        .trim()
        .parse()
        .ok()
        .filter(|&n| n > 0)
        .ok_or_else(|| err(ln, XyzErrorKind::BadCount { found: first.to_string() }))?;
    if n > MAX_GRAINS {
        return Err(err(ln, XyzErrorKind::TooManyGrains { declared: n, max: MAX_GRAINS }));
    }
    let (cl, comment) =
        lines.next().ok_or(err(2, XyzErrorKind::UnexpectedEof { expected: "the comment line with Lattice and Properties" }))?;
    let e2 = |kind| err(cl, kind);

    // Comment line.
    let pairs = parse_comment(comment).map_err(|m| e2(XyzErrorKind::Syntax(m)))?;
    let mut kv: BTreeMap<String, String> = BTreeMap::new();
    let mut lattice_text = None;
    let mut props_text = None;
    for (k, v) in pairs {
        let slot = if k.eq_ignore_ascii_case("lattice") {
            Some(&mut lattice_text)
        } else if k.eq_ignore_ascii_case("properties") {
            Some(&mut props_text)
        } else {
            None
        };
        let dup = match slot {
            Some(s) => s.replace(v).is_some(),
            None => kv.insert(k.clone(), v).is_some(),
        };
        if dup {
            return Err(e2(XyzErrorKind::DuplicateKey(k)));
        }
    }
    let lattice_text = lattice_text.ok_or(e2(XyzErrorKind::MissingKey("Lattice")))?;
    let props_text = props_text.ok_or(e2(XyzErrorKind::MissingKey("Properties")))?;
    let layout = parse_properties(&props_text).map_err(|m| e2(XyzErrorKind::Properties(m)))?;

    if let Some(pbc) = kv.get("pbc") {
        let periodic = pbc.split_whitespace().count() == 3
            && pbc.split_whitespace().all(|t| matches!(t, "T" | "t" | "True" | "true" | "1"));
        if !periodic {
            return Err(e2(XyzErrorKind::BadValue {
                key: "pbc".into(),
                expected: "\"T T T\" (the cell is periodic in all three directions)",
                found: pbc.clone(),
            }));
        }
    }

    // Cell. `rot` maps the file's lab frame to ours (None: the same frame, exactly).
    let hv = parse_floats("Lattice", &lattice_text, 9, "nine finite floats (three lattice vectors)").map_err(e2)?;
    let h_file = Matrix3::from_fn(|row, col| hv[3 * col + row]);
    let (cell, rot) = match kv.get("metric") {
        Some(mt) => {
            let m = parse_floats("metric", mt, 6, "six finite floats g11 g12 g13 g22 g23 g33").map_err(e2)?;
            let g = Matrix3::new(m[0], m[1], m[2], m[1], m[3], m[4], m[2], m[4], m[5]);
            let cell = cell::Cell::from_metric(g).map_err(|e| e2(XyzErrorKind::Cell(e.to_string())))?;
            let h = cell.h();
            let scale = h.abs().max();
            let difference = (h_file - h).abs().max() / scale;
            if difference.is_nan() || difference > tol.lattice_metric {
                return Err(e2(XyzErrorKind::LatticeMetricMismatch { difference, tolerance: tol.lattice_metric }));
            }
            (cell, None)
        }
        None => {
            // h~ = R h_file with R a rotation: the file's Cartesian data map to ours by R.
            let (cell, r) = cell::Cell::from_lattice_vectors_with_rotation(h_file)
                .map_err(|e| e2(XyzErrorKind::Cell(e.to_string())))?;
            let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
            (cell, Some(rot))
        }
    };

    // Shape and scalars.
    let shape_text = kv.get("shape").ok_or(e2(XyzErrorKind::MissingKey("shape")))?;
    let float_key = |key: &str, default: f64| -> Result<f64, XyzError> {
        match kv.get(key) {
            None => Ok(default),
            Some(v) => parse_float(v).ok_or_else(|| {
                e2(XyzErrorKind::BadValue { key: key.to_string(), expected: "a finite float", found: v.clone() })
            }),
        }
    };
    let kind = match shape_text.as_str() {
        "tetrahedron" => geom::ShapeKind::Tetrahedron,
        "cube" => geom::ShapeKind::Cube,
        "sphere" => geom::ShapeKind::Sphere,
        "octahedral" => {
            if !kv.contains_key("s") {
                return Err(e2(XyzErrorKind::MissingKey("s")));
            }
            geom::ShapeKind::Octahedral { s: float_key("s", f64::NAN)? }
        }
        other => return Err(e2(XyzErrorKind::UnknownShape(other.to_string()))),
    };
    let shape = geom::Shape::new(kind).map_err(|e| e2(XyzErrorKind::Shape(e)))?;
    // A cell the pair search refuses for this shape (far too small for its cutoff).
    let search = cell::PairSearchConfig::default();
    cell::check_images(&cell, crate::evaluate::pair_cutoff(&shape), &search).map_err(|e| {
        e2(XyzErrorKind::Cell(format!("{e} (the pair cutoff is twice the shape's circumradius)")))
    })?;
    let y = float_key("Y", 1.0)?;
    let vp = float_key("V_p", 1.0)?;
    if !((vp - 1.0).abs() <= tol.grain_volume) {
        return Err(e2(XyzErrorKind::BadValue {
            key: "V_p".into(),
            expected: "1 (every shape has unit volume; lengths are in units of V_p^(1/3))",
            found: kv.get("V_p").cloned().unwrap_or_default(),
        }));
    }
    let vp = 1.0;
    let p_ext = float_key("p_ext", 0.0)?;
    let cell_mode = match kv.get("cell_mode") {
        None => CellMode::Variable,
        Some(v) => CellMode::from_name(v).ok_or_else(|| {
            e2(XyzErrorKind::BadValue { key: "cell_mode".into(), expected: "variable or fixed-shape", found: v.clone() })
        })?,
    };
    let seed = match kv.get("seed") {
        None => 0,
        Some(v) => v.parse::<u64>().map_err(|_| {
            e2(XyzErrorKind::BadValue { key: "seed".into(), expected: "a non-negative integer", found: v.clone() })
        })?,
    };
    let code_version = kv.get("code_version").cloned().unwrap_or_else(|| "unknown".to_string());
    let extras: BTreeMap<String, String> = kv.iter().filter(|(k, _)| !is_reserved(k)).map(|(k, v)| (k.clone(), v.clone())).collect();

    // Grain lines. Room for no more grains than there are lines left: a file that declares
    // more than it holds is then the count mismatch below, whatever N says.
    let room = n.min(lines.clone().count());
    let mut s = Vec::with_capacity(room);
    let mut q = Vec::with_capacity(room);
    let mut last = cl;
    let mut vals = vec![0.0; layout.ncols];
    let mut is_num = vec![false; layout.ncols];
    for (i, col) in [(layout.pos, 3), (layout.orientation, 4)].into_iter().chain(layout.frac.map(|f| (f, 3))) {
        is_num[i..i + col].iter_mut().for_each(|b| *b = true);
    }
    for k in 0..n {
        let Some((ln, line)) = lines.next() else {
            return Err(err(last + 1, XyzErrorKind::CountMismatch { declared: n, found: k }));
        };
        last = ln;
        let toks: Vec<&str> = line.split_whitespace().collect();
        if toks.len() != layout.ncols {
            if toks.is_empty() && lines.clone().all(|(_, l)| l.trim().is_empty()) {
                // Only blank lines remain: the file simply has fewer grains than declared.
                return Err(err(ln, XyzErrorKind::CountMismatch { declared: n, found: k }));
            }
            return Err(err(
                ln,
                XyzErrorKind::ColumnCount { expected: layout.ncols, found: toks.len(), layout: props_text.clone() },
            ));
        }
        for (c, t) in toks.iter().enumerate() {
            if is_num[c] {
                vals[c] = parse_float(t).ok_or_else(|| {
                    err(ln, XyzErrorKind::BadFloat { column: c + 1, property: layout.property_of(c), found: t.to_string() })
                })?;
            }
        }
        let v3 = |c: usize| Vector3::new(vals[c], vals[c + 1], vals[c + 2]);
        let o = layout.orientation;
        let raw = Quaternion::new(vals[o + 3], vals[o], vals[o + 1], vals[o + 2]);
        let norm2 = raw.norm_squared();
        let qi = if (norm2 - 1.0).abs() <= tol.quaternion_exact {
            UnitQuaternion::new_unchecked(raw)
        } else if (norm2.sqrt() - 1.0).abs() <= tol.quaternion_norm {
            UnitQuaternion::new_normalize(raw)
        } else {
            return Err(err(ln, XyzErrorKind::NonUnitQuaternion { norm: norm2.sqrt(), tolerance: tol.quaternion_norm }));
        };
        let mut r = v3(layout.pos);
        let qi = match &rot {
            None => qi,
            Some(rt) => {
                r = rt * r;
                rt * qi
            }
        };
        let si = match layout.frac {
            Some(f) => {
                let si = v3(f);
                let distance = (cell.to_cartesian(&si) - r).norm();
                if distance.is_nan() || distance > tol.pos_frac {
                    return Err(err(ln, XyzErrorKind::PosFracMismatch { distance, tolerance: tol.pos_frac }));
                }
                si
            }
            None => cell.to_fractional(&r),
        };
        let limit = search.max_abs_fractional;
        if let Some((k, &value)) = si.iter().enumerate().find(|(_, v)| !(v.abs() <= limit)) {
            return Err(err(ln, XyzErrorKind::CoordinateRange { axis: k + 1, value, limit }));
        }
        s.push(si);
        q.push(qi);
    }
    let extra: Vec<usize> = lines.filter(|(_, l)| !l.trim().is_empty()).map(|(ln, _)| ln).collect();
    if let Some(&first_extra) = extra.first() {
        return Err(err(first_extra, XyzErrorKind::CountMismatch { declared: n, found: n + extra.len() }));
    }

    let meta = Meta { p_ext, cell_mode, seed, code_version, extras };
    let p = Packing { shape, y, vp, cell, s, q, meta };
    p.validate().map_err(|e| err(cl, XyzErrorKind::Packing(e)))?;
    Ok(p)
}
