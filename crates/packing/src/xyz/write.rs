//! Writing the extended XYZ text (see the parent module for the format).

use std::fmt::Write as _;

use crate::xyz::{is_valid_extra_key, shape_name};
use crate::{Packing, PackingError};

/// Why a packing cannot be written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum XyzWriteError {
    /// The packing breaks an invariant of [`Packing::validate`].
    #[error(transparent)]
    Packing(#[from] PackingError),
    /// An extra's key is reserved or has characters outside `[A-Za-z0-9_.-]`.
    #[error("extra key {0:?} is reserved or not of the form [A-Za-z0-9_.-]+")]
    ExtraKey(String),
    /// An extra's value contains `"`, `\` or a line break.
    #[error("extra {key:?} has a value with a quote, backslash or line break: {value:?}")]
    ExtraValue {
        /// The key.
        key: String,
        /// The value.
        value: String,
    },
    /// A number to be written is NaN or infinite (the reader would reject it).
    #[error("{what} is not finite: {value}")]
    NonFinite {
        /// Which number.
        what: &'static str,
        /// The value.
        value: f64,
    },
}

/// A float in a form that parses back to the same bits: Rust's shortest round-trip `{}`
/// for magnitudes in [1e-4, 1e15) and zero, the shortest round-trip `{:e}` otherwise (so tiny
/// numbers do not print hundreds of zeros). `-0` keeps its sign.
pub fn format_f64(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A comment-line value: bare when it is non-empty and has no blank, `=` or quote, else in
/// double quotes.
fn value_token(v: &str) -> String {
    if v.is_empty() || v.chars().any(|c| c.is_whitespace() || c == '=' || c == '"' || c == '{' || c == '}') {
        format!("\"{v}\"")
    } else {
        v.to_string()
    }
}

/// The packing as extended XYZ text (see [`crate::xyz`]); deterministic, one trailing newline.
pub fn to_xyz(p: &Packing) -> Result<String, XyzWriteError> {
    p.validate()?;
    for (what, v) in [("Y", p.y), ("V_p", p.vp), ("p_ext", p.meta.p_ext)] {
        if !v.is_finite() {
            return Err(XyzWriteError::NonFinite { what, value: v });
        }
    }
    if let geom::ShapeKind::Octahedral { s } = p.shape.kind {
        if !s.is_finite() {
            return Err(XyzWriteError::NonFinite { what: "shape parameter s", value: s });
        }
    }
    for (k, v) in &p.meta.extras {
        if !is_valid_extra_key(k) {
            return Err(XyzWriteError::ExtraKey(k.clone()));
        }
        if v.chars().any(|c| c == '"' || c == '\\' || c == '\n' || c == '\r') {
            return Err(XyzWriteError::ExtraValue { key: k.clone(), value: v.clone() });
        }
    }

    let h = p.cell.h();
    let g = p.cell.metric();
    let mut out = String::with_capacity(128 * (p.n() + 2));
    let _ = writeln!(out, "{}", p.n());

    let lattice: Vec<String> = (0..3)
        .flat_map(|col| (0..3).map(move |row| (row, col)))
        .map(|(row, col)| format_f64(h[(row, col)]))
        .collect();
    let metric: Vec<String> =
        [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)].iter().map(|&ij| format_f64(g[ij])).collect();
    let _ = write!(
        out,
        "Lattice=\"{}\" Properties=species:S:1:pos:R:3:orientation:R:4:frac:R:3 pbc=\"T T T\" metric=\"{}\" shape={}",
        lattice.join(" "),
        metric.join(" "),
        shape_name(&p.shape.kind)
    );
    if let geom::ShapeKind::Octahedral { s } = p.shape.kind {
        let _ = write!(out, " s={}", format_f64(s));
    }
    let _ = write!(
        out,
        " Y={} V_p={} p_ext={} cell_mode={} seed={} code_version={}",
        format_f64(p.y),
        format_f64(p.vp),
        format_f64(p.meta.p_ext),
        p.meta.cell_mode.name(),
        p.meta.seed,
        value_token(&p.meta.code_version)
    );
    for (k, v) in &p.meta.extras {
        let _ = write!(out, " {k}={}", value_token(v));
    }
    out.push('\n');

    for (s, q) in p.s.iter().zip(&p.q) {
        let r = h * s;
        let c = &q.coords; // nalgebra stores (i, j, k, w) = OVITO's (x, y, z, w)
        let _ = writeln!(
            out,
            "X {} {} {} {} {} {} {} {} {} {}",
            format_f64(r.x),
            format_f64(r.y),
            format_f64(r.z),
            format_f64(c[0]),
            format_f64(c[1]),
            format_f64(c[2]),
            format_f64(c[3]),
            format_f64(s.x),
            format_f64(s.y),
            format_f64(s.z)
        );
    }
    Ok(out)
}
