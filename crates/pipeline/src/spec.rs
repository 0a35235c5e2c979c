//! Stage one of loading: types that mirror the YAML files, checked for syntax and types only.
//!
//! Every field of the top-level types is optional so that a file can be checked one top-level
//! section at a time (see [`parse_file`]); which fields are required, which values are allowed,
//! and how defaults merge is the job of [`crate::resolve`], which reports with the positions
//! kept by [`Source`].
//!
//! Units: pressures and stresses in Y (the grains' elastic modulus), compression positive;
//! `*_over_p` quantities are ratios to the external pressure p_ext; angles in degrees where a
//! field name ends in `_deg`; lengths in V_p^(1/3) unless stated.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::Diagnostic;
use crate::yaml_loc::{Outline, YamlPath, MAX_DEPTH};

/// `pipeline.yaml`: which studies exist, the figures they feed, shared defaults, profiles.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineSpec {
    /// Schema version of the file; must be 1.
    pub version: Option<u32>,
    /// Cache directory, relative to `pipeline.yaml` (default `cache`).
    pub cache_dir: Option<String>,
    /// Report directory, relative to `pipeline.yaml` (default `reports`).
    pub reports_dir: Option<String>,
    /// The profile used when none is named.
    pub default_profile: Option<String>,
    /// Study files, relative to `pipeline.yaml`.
    pub studies: Option<Vec<String>>,
    /// Figure id -> caption. Studies may only feed figures declared here, and every figure
    /// must be fed by at least one study in every profile.
    pub figures: Option<BTreeMap<String, String>>,
    /// Defaults inherited by every study (a study's own value wins).
    pub defaults: Option<DefaultsSpec>,
    /// Named profiles.
    pub profiles: Option<BTreeMap<String, ProfileSpec>>,
}

/// Defaults for the sections a study may leave out or fill in partially.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DefaultsSpec {
    /// Pressure ladder defaults.
    pub ladder: Option<LadderSpec>,
    /// Minimization protocol defaults.
    pub protocol: Option<ProtocolSpec>,
    /// Analysis defaults.
    pub analysis: Option<AnalysisSpec>,
}

/// A profile: a scale at which to run the studies.
///
/// Precedence of a value, highest first: the profile's per-study override, the study file,
/// the profile's `defaults`, the pipeline's `defaults`.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileSpec {
    /// What the profile is for and how long it takes.
    pub description: Option<String>,
    /// Defaults for this profile (below a study's own values).
    pub defaults: Option<DefaultsSpec>,
    /// Study name -> override (above the study's own values).
    pub studies: Option<BTreeMap<String, OverrideSpec>>,
    /// Where this profile publishes its figures and tables, relative to the pipeline file
    /// (default: the pipeline's `reports_dir`): a release kept apart from the quick profile's
    /// scratch output.
    pub reports_dir: Option<String>,
}

/// What a profile may change in a study.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OverrideSpec {
    /// Replaces the study's sizes (numbers of grains N).
    pub sizes: Option<Vec<u64>>,
    /// Replaces the study's seeds.
    pub seeds: Option<Vec<u64>>,
    /// Replaces the study's per-size seeds.
    pub seeds_by_size: Option<BTreeMap<u64, Vec<u64>>>,
    /// Replaces the s values of every octahedral shape of the study.
    pub s: Option<Vec<f64>>,
    /// Field-wise override of the ladder.
    pub ladder: Option<LadderSpec>,
    /// Field-wise override of the protocol.
    pub protocol: Option<ProtocolSpec>,
    /// Field-wise override of the analysis.
    pub analysis: Option<AnalysisSpec>,
    /// Overrides applied to every shear schedule of the study that has the field.
    pub shear: Option<ShearOverrideSpec>,
    /// Replaces the study's sweep.
    pub sweep: Option<SweepSpec>,
}

/// Scale overrides of shear schedules.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ShearOverrideSpec {
    /// Oscillatory: minimizations per period.
    pub steps_per_period: Option<u64>,
    /// Oscillatory: number of periods.
    pub cycles: Option<u64>,
    /// Ramp: minimizations on the way up (the same number on the way down).
    pub steps: Option<u64>,
}

/// A study file in `studies/`.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    /// Unique name (used by profiles, targets and table rows).
    pub name: Option<String>,
    /// One line on what the study shows.
    pub description: Option<String>,
    /// Grain shapes.
    pub shapes: Option<Vec<ShapeSpec>>,
    /// Numbers of grains N.
    pub sizes: Option<Vec<u64>>,
    /// Seeds of the random initial states (one realization per seed and size).
    pub seeds: Option<Vec<u64>>,
    /// Per-size seeds replacing `seeds` for the sizes named.
    pub seeds_by_size: Option<BTreeMap<u64, Vec<u64>>>,
    /// Cell modes.
    pub cells: Option<Vec<CellMode>>,
    /// Pressure ladder (field-wise over the defaults).
    pub ladder: Option<LadderSpec>,
    /// Minimization protocol (field-wise over the defaults).
    pub protocol: Option<ProtocolSpec>,
    /// Analysis settings (field-wise over the defaults).
    pub analysis: Option<AnalysisSpec>,
    /// Shear schedules applied to every jammed packing of the study.
    pub shear: Option<Vec<ShearSpec>>,
    /// Protocol variants: the product of the listed values, each run as its own realization.
    pub sweep: Option<SweepSpec>,
    /// Figure ids this study feeds (declared in `pipeline.yaml`).
    pub figures: Option<Vec<String>>,
}

/// A grain shape; octahedral shapes list their s values.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeSpec {
    /// The family.
    pub kind: ShapeKind,
    /// Octahedral family only: shape parameters s in [0, 1] (0 octahedron, 0.5
    /// cuboctahedron, 1 cube).
    pub s: Option<Vec<f64>>,
}

/// Shape families (docs/design.md §4); every grain is scaled to unit volume V_p = 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapeKind {
    /// Regular tetrahedron.
    Tetrahedron,
    /// Cube.
    Cube,
    /// Cube |x_i| <= a cut by |x|+|y|+|z| <= (2s+1) a.
    Octahedral,
    /// Sphere (the validation scene with an analytic lens volume).
    Sphere,
}

/// How the periodic cell may deform.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CellMode {
    /// All six entries of the metric tensor g vary.
    Variable,
    /// g = L^2 I: only the volume varies (the paper's fixed cubic cell). Also spelled
    /// `fixed-shape` (docs/design.md §3.6).
    #[serde(alias = "fixed-shape")]
    Fixed,
}

impl CellMode {
    /// The YAML spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            CellMode::Variable => "variable",
            CellMode::Fixed => "fixed",
        }
    }
}

/// Minimizers (docs/design.md §3.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Minimizer {
    /// L-BFGS with diagonal preconditioning (the paper's method).
    Lbfgs,
    /// FIRE.
    Fire,
    /// Nonlinear conjugate gradients.
    Cg,
}

/// When a minimization stops (the engine's `sim::protocol::Settle` documents the rule).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum StopRule {
    /// When the residuals meet the tolerances.
    Residuals,
    /// As `residuals`, or earlier once φ and the mean contact depth have settled with the cell
    /// in balance and every grain's net force below a tenth of p_ext d².
    Settled,
}

impl StopRule {
    /// The YAML spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            StopRule::Residuals => "residuals",
            StopRule::Settled => "settled",
        }
    }
}

impl Minimizer {
    /// The YAML spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Minimizer::Lbfgs => "lbfgs",
            Minimizer::Fire => "fire",
            Minimizer::Cg => "cg",
        }
    }
}

/// The pressure ladder: jam at `p_jam`, then relax at each lower pressure in turn.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LadderSpec {
    /// Jamming pressure p_ext of the first minimization, in Y (paper: 1e-4).
    pub p_jam: Option<f64>,
    /// Lower pressures in Y, strictly decreasing, each below `p_jam`; empty: jam only.
    pub steps: Option<Vec<f64>>,
    /// How many of the lowest-pressure packings enter the phi_J fit (>= 2, <= steps + 1).
    pub fit_points: Option<u64>,
}

/// Minimization protocol.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolSpec {
    /// Packing fraction of the random initial state (paper: 0.001).
    pub phi_init: Option<f64>,
    /// Minimizer.
    pub minimizer: Option<Minimizer>,
    /// L-BFGS history length (pairs kept).
    pub lbfgs_memory: Option<u64>,
    /// Diagonal preconditioning on or off.
    pub preconditioning: Option<bool>,
    /// Convergence tolerances.
    pub tolerances: Option<TolerancesSpec>,
    /// Iteration cap per minimization; reaching it is reported, not an error.
    pub max_iterations: Option<u64>,
    /// Threads one minimization may use (the executor's thread demand of the task).
    pub threads: Option<u64>,
    /// Record phi, p_int/p_ext and H every this many iterations (0: no trace).
    pub trace_every: Option<u64>,
    /// When a minimization stops: `residuals` or `settled`.
    pub stop: Option<StopRule>,
}

/// Convergence tolerances of a minimization (all relative, dimensionless).
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TolerancesSpec {
    /// Largest grain-gradient component of H over p_ext V_p^(2/3).
    pub gradient: Option<f64>,
    /// Largest component of sigma_int - sigma_ext over p_ext.
    pub stress: Option<f64>,
    /// Relative change of H over one iteration.
    pub energy: Option<f64>,
}

/// Which packings of a realization are analyzed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AnalyzeAt {
    /// The jammed packing at p_jam only.
    Jammed,
    /// Every packing of the ladder.
    All,
}

/// Analysis settings.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSpec {
    /// Which packings are analyzed.
    pub at: Option<AnalyzeAt>,
    /// Face-face contact threshold on theta_ff, degrees (paper: 1).
    pub theta_ff_deg: Option<f64>,
    /// RDF histogram bins.
    pub rdf_bins: Option<u64>,
    /// RDF range and the upper limit of T's integral, in units of R_min (paper: 4).
    pub rdf_r_max: Option<f64>,
    /// Kernel bandwidth of the theta_ff PDF, degrees.
    pub kde_bandwidth_deg: Option<f64>,
    /// Also compute S2 for uniformly random orientations at the same N.
    pub random_baseline: Option<bool>,
}

/// Shear schedule kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ShearKind {
    /// Delta tau_xy(t) = A p_ext sin(2 pi t / period).
    Oscillatory,
    /// tau_xy rises linearly to max, then back to zero.
    Ramp,
}

/// A shear schedule (Sec. III.A.2, III.B): sigma_ext,xy(t) = sigma0_xy + Delta tau_xy(t), the
/// other components held at their jammed values.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ShearSpec {
    /// Name, unique within the study.
    pub name: String,
    /// Schedule kind.
    pub kind: ShearKind,
    /// Oscillatory: amplitude of Delta tau_xy over p_ext.
    pub amplitude_over_p: Option<f64>,
    /// Oscillatory: period in pseudo-time units.
    pub period: Option<f64>,
    /// Oscillatory: minimizations per period.
    pub steps_per_period: Option<u64>,
    /// Oscillatory: number of periods.
    pub cycles: Option<u64>,
    /// Ramp: largest tau_xy over p_ext (paper's yield: about 0.035).
    pub max_over_p: Option<f64>,
    /// Ramp: minimizations on the way up (the same number down).
    pub steps: Option<u64>,
}

/// Protocol variants for a speed-against-accuracy study.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Minimizers to compare.
    pub minimizer: Option<Vec<Minimizer>>,
    /// Gradient tolerances to compare (see [`TolerancesSpec::gradient`]).
    pub gradient_tolerance: Option<Vec<f64>>,
    /// Ladder lengths: use the first k steps of the ladder.
    pub ladder_length: Option<Vec<u64>>,
    /// L-BFGS memories (stored pairs) to compare; they multiply the L-BFGS variants only
    /// (FIRE and CG have no memory).
    pub lbfgs_memory: Option<Vec<u64>>,
    /// Stop rules of the ladder's rungs to compare (see [`ProtocolSpec::stop`]; jams always
    /// stop on their residuals, so the variants share their jam).
    pub stop: Option<Vec<StopRule>>,
}

/// Largest pipeline or study file read (bytes): the largest real one is a few kB.
pub const MAX_YAML_BYTES: u64 = 64 << 20;

/// The text of the regular file `path`, of at most `max_bytes`. Anything else is an error
/// saying what was expected: a FIFO would make the read wait forever for a writer, a device
/// such as /dev/zero would never end, and a directory is no file.
pub fn read_regular_text(path: &Path, max_bytes: u64) -> std::io::Result<String> {
    let meta = std::fs::metadata(path)?;
    let other = |what: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, what);
    if meta.is_dir() {
        return Err(other("is a directory: expected a regular file".into()));
    }
    if !meta.is_file() {
        return Err(other(
            "is not a regular file (a FIFO, socket or device): expected a regular file".into(),
        ));
    }
    if meta.len() > max_bytes {
        return Err(other(format!(
            "has {} bytes: expected a file of at most {} MiB",
            meta.len(),
            max_bytes >> 20
        )));
    }
    std::fs::read_to_string(path)
}

/// A loaded file: its name, its text and the outline that locates paths in it.
#[derive(Debug)]
pub struct Source {
    /// The path as named.
    pub path: PathBuf,
    /// The text.
    pub text: String,
    outline: Outline,
}

impl Source {
    /// Wrap a file's text.
    pub fn new(path: impl Into<PathBuf>, text: String) -> Source {
        let outline = Outline::parse(&text);
        Source { path: path.into(), text, outline }
    }

    /// Read a file (a regular one of at most [`MAX_YAML_BYTES`]: see [`read_regular_text`]).
    pub fn read(path: &Path) -> std::io::Result<Source> {
        Ok(Source::new(path, read_regular_text(path, MAX_YAML_BYTES)?))
    }

    /// A diagnostic at the value (or key) `path`.
    pub fn at(&self, path: &YamlPath, message: impl Into<String>) -> Diagnostic {
        let p = self.outline.locate(path);
        Diagnostic { file: self.path.clone(), line: p.line, column: p.col, message: message.into() }
    }

    /// A diagnostic at the key `path` itself.
    pub fn at_key(&self, path: &YamlPath, message: impl Into<String>) -> Diagnostic {
        let p = self.outline.locate_key(path);
        Diagnostic { file: self.path.clone(), line: p.line, column: p.col, message: message.into() }
    }
}

/// serde_yaml's message without its trailing " at line L column C", split into the path
/// prefix it carries (when it does) and the message proper.
fn split_serde_message(e: &serde_yaml::Error) -> (Option<YamlPath>, String) {
    // The position is reported separately; drop every " at line L column C" from the text.
    let mut s = e.to_string();
    while let Some(i) = s.find(" at line ") {
        let rest = &s[i + 9..];
        let digits = |t: &str| t.chars().take_while(|c| c.is_ascii_digit()).count();
        let l = digits(rest);
        let Some(after) = rest[l..].strip_prefix(" column ") else { break };
        let c = digits(after);
        if l == 0 || c == 0 {
            break;
        }
        let end = i + 9 + l + 8 + c;
        s.replace_range(i..end, "");
    }
    if let Some(i) = s.find(": ") {
        let head = &s[..i];
        if !head.is_empty() && !head.contains(' ') && !head.contains('`') {
            return (Some(YamlPath::parse_serde(head)), s[i + 2..].to_string());
        }
    }
    (None, s)
}

/// Parse a whole file into `T` (stage one), reporting every top-level section's first type
/// error, each with a position.
///
/// serde_yaml stops at a file's first error. To report the others too, when the whole-file
/// parse fails the document is parsed as an untyped value and each top-level key is checked
/// on its own (it is re-serialized as a one-key document and parsed into `T`, whose
/// top-level fields are all optional): the error path serde_yaml reports then locates the
/// problem in the original text through the outline. The first error keeps serde_yaml's own
/// position.
///
/// A key given twice in one mapping is reported at the repeat (serde_yaml reports a repeated
/// field at the enclosing mapping and lets a repeated map key, e.g. a profile name, silently
/// replace the first). A file nested deeper than [`MAX_DEPTH`] lists and mappings is rejected
/// at the first collection too deep, before serde_yaml reads it.
///
/// No number of any file may be NaN or infinite (YAML's `.nan`, `.inf`, `-.inf`): every one
/// is reported here, at its position and with its field, whatever the field (see
/// [`non_finite`]), so no later stage ever computes with one.
pub fn parse_file<T: DeserializeOwned + Serialize>(src: &Source) -> Result<T, Vec<Diagnostic>> {
    if let Some(p) = src.outline.too_deep() {
        return Err(vec![Diagnostic {
            file: src.path.clone(),
            line: p.line,
            column: p.col,
            message: too_deep_message(),
        }]);
    }
    let dups: Vec<Diagnostic> = src
        .outline
        .duplicate_keys()
        .into_iter()
        .map(|(path, key, at, first)| {
            let within = if path.0.is_empty() { String::new() } else { format!("{path}: ") };
            Diagnostic {
                file: src.path.clone(),
                line: at.line,
                column: at.col,
                message: format!("{within}duplicate key `{key}` (first given at line {}, column {}): expected each key once", first.line, first.col),
            }
        })
        .collect();
    let first = match serde_yaml::from_str::<T>(&src.text) {
        Ok(t) => {
            let mut bad = dups;
            bad.extend(non_finite(src, &t));
            bad.sort();
            return if bad.is_empty() { Ok(t) } else { Err(bad) };
        }
        Err(e) => e,
    };
    let mut out = serde_diagnostics::<T>(src, &first);
    if !dups.is_empty() {
        // serde_yaml's own report of a repeated field is unlocated; the outline's replaces it.
        out.retain(|d| {
            !d.message.contains("duplicate field `") && !d.message.contains("duplicate entry")
        });
        out.extend(dups);
    }
    Err(out)
}

/// Every NaN or infinite number of a parsed file, located at its value. The typed value is
/// walked (serialized back to YAML values, so strings that merely read like numbers are not
/// numbers here, and every float field of every file is covered without naming it).
fn non_finite<T: Serialize>(src: &Source, t: &T) -> Vec<Diagnostic> {
    let Ok(v) = serde_yaml::to_value(t) else { return Vec::new() };
    let mut out = Vec::new();
    // An explicit stack: the value is as deep as the file, which is at most MAX_DEPTH.
    let mut stack = vec![(YamlPath::root(), &v)];
    while let Some((path, v)) = stack.pop() {
        match v {
            serde_yaml::Value::Number(n) => {
                if let Some(x) = n.as_f64().filter(|x| !x.is_finite()) {
                    let found = if x.is_nan() {
                        ".nan"
                    } else if x > 0.0 {
                        ".inf"
                    } else {
                        "-.inf"
                    };
                    out.push(src.at(&path, format!("{path}: expected a finite number, found {found} (NaN and infinities are accepted nowhere)")));
                }
            }
            serde_yaml::Value::Sequence(items) => {
                stack.extend(items.iter().enumerate().map(|(i, x)| (path.index(i), x)))
            }
            serde_yaml::Value::Mapping(m) => {
                for (k, x) in m {
                    let key = match k {
                        serde_yaml::Value::String(s) => s.clone(),
                        serde_yaml::Value::Number(n) => n.to_string(),
                        serde_yaml::Value::Bool(b) => b.to_string(),
                        _ => continue,
                    };
                    stack.push((path.key(&key), x));
                }
            }
            serde_yaml::Value::Tagged(t) => stack.push((path.clone(), &t.value)),
            serde_yaml::Value::Null | serde_yaml::Value::Bool(_) | serde_yaml::Value::String(_) => {
            }
        }
    }
    out
}

fn too_deep_message() -> String {
    format!(
        "nested deeper than {MAX_DEPTH} lists and mappings: expected at most {MAX_DEPTH} levels"
    )
}

/// The diagnostics of a file whose whole-file parse failed with `first` (see [`parse_file`]).
fn serde_diagnostics<T: DeserializeOwned>(
    src: &Source,
    first: &serde_yaml::Error,
) -> Vec<Diagnostic> {
    let diag_of = |e: &serde_yaml::Error, prefix: Option<&str>| -> Diagnostic {
        let (path, msg) = split_serde_message(e);
        let msg =
            if msg.starts_with("recursion limit exceeded") { too_deep_message() } else { msg };
        let path = path.unwrap_or_default();
        let msg = match prefix {
            _ if path.0.is_empty() => msg,
            _ => format!("{path}: {msg}"),
        };
        match e.location() {
            Some(l) if prefix.is_none() => Diagnostic {
                file: src.path.clone(),
                line: l.line(),
                column: l.column(),
                message: msg,
            },
            _ => src.at(&path, msg),
        }
    };
    let first_diag = diag_of(first, None);
    let value: serde_yaml::Value = match serde_yaml::from_str(&src.text) {
        Ok(v) => v,
        Err(_) => return vec![first_diag],
    };
    let serde_yaml::Value::Mapping(map) = value else {
        return vec![first_diag];
    };
    let (first_path, _) = split_serde_message(first);
    let first_key = first_path.as_ref().and_then(|p| match p.0.first() {
        Some(crate::yaml_loc::Seg::Key(k)) => Some(k.clone()),
        _ => None,
    });
    let mut out = Vec::new();
    let mut first_used = false;
    for (k, v) in map {
        let key = match &k {
            serde_yaml::Value::String(s) => s.clone(),
            _ => continue,
        };
        let mut one = serde_yaml::Mapping::new();
        one.insert(k, v);
        let Ok(text) = serde_yaml::to_string(&one) else { continue };
        if let Err(e) = serde_yaml::from_str::<T>(&text) {
            if first_key.as_deref() == Some(key.as_str()) {
                out.push(first_diag.clone());
                first_used = true;
            } else {
                let (path, msg) = split_serde_message(&e);
                let mut d = diag_of(&e, Some(""));
                let unknown = msg.strip_prefix("unknown field `").and_then(|r| r.split('`').next());
                if let (Some(p), Some(field)) = (&path, unknown) {
                    if !p.0.is_empty() {
                        // Point at the unknown key itself rather than at its enclosing mapping.
                        d = src.at_key(&p.key(field), d.message);
                    }
                }
                if path.as_ref().is_none_or(|p| p.0.is_empty()) {
                    // An unknown top-level key: serde names no path, point at the key.
                    d = src.at_key(&YamlPath::root().key(&key), d.message);
                }
                out.push(d);
            }
        }
    }
    if !first_used {
        out.insert(0, first_diag);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_broken_section_is_reported_with_its_line() {
        let text = "name: t\nsizes: [1, x]\nseeds: [1]\nladder:\n  p_jam: high\nbogus: 1\n";
        let src = Source::new("s.yaml", text.to_string());
        let errs = parse_file::<StudySpec>(&src).unwrap_err();
        let lines: Vec<_> = errs.iter().map(|d| (d.line, d.column)).collect();
        assert_eq!(lines, vec![(2, 12), (5, 10), (6, 1)], "{errs:#?}");
        assert!(errs[0].message.starts_with("sizes[1]: invalid type"), "{}", errs[0].message);
        assert!(errs[1].message.starts_with("ladder.p_jam: invalid type"), "{}", errs[1].message);
        assert!(errs[2].message.contains("unknown field `bogus`"), "{}", errs[2].message);
    }

    #[test]
    fn deep_nesting_is_a_located_error_not_a_stack_overflow() {
        let flow = format!("name: t\nsizes: {}\n", "[".repeat(200_000));
        let dashes = format!("name: t\nsizes:\n  {}1\n", "- ".repeat(200_000));
        for text in [flow, dashes] {
            let src = Source::new("s.yaml", text);
            let errs = parse_file::<StudySpec>(&src).unwrap_err();
            assert_eq!(errs.len(), 1, "{errs:#?}");
            assert!(
                errs[0].message.contains(&format!("nested deeper than {MAX_DEPTH}")),
                "{}",
                errs[0].message
            );
            assert!(errs[0].line >= 2, "{errs:#?}");
        }
    }

    #[test]
    fn a_repeated_key_is_located_at_the_repeat() {
        let text = "name: t\nsizes: [8]\nprofiles_like: 1\nsizes: [9]\n";
        let src = Source::new("s.yaml", text.to_string());
        let errs = parse_file::<StudySpec>(&src).unwrap_err();
        let dup: Vec<_> = errs.iter().filter(|d| d.message.contains("duplicate")).collect();
        assert_eq!(dup.len(), 1, "{errs:#?}");
        assert_eq!((dup[0].line, dup[0].column), (4, 1));
        assert_eq!(
            dup[0].message,
            "duplicate key `sizes` (first given at line 2, column 1): expected each key once"
        );
        // A repeated map key that serde would let replace the first one is an error too.
        let src = Source::new("p.yaml", "version: 1\nfigures:\n  a: x\n  a: y\n".to_string());
        let errs = parse_file::<PipelineSpec>(&src).unwrap_err();
        assert_eq!(errs.len(), 1, "{errs:#?}");
        assert_eq!((errs[0].line, errs[0].column, errs[0].message.as_str()), (4, 3, "figures: duplicate key `a` (first given at line 3, column 3): expected each key once"));
    }

    #[test]
    fn a_non_finite_number_is_located_in_any_field() {
        let text = "name: t\nshapes:\n  - kind: octahedral\n    s: [0.5, .nan]\nladder: {p_jam: -.inf}\nshear:\n  - {name: a, kind: ramp, max_over_p: .inf, steps: 2}\ndescription: .inf\n";
        let src = Source::new("s.yaml", text.to_string());
        let errs = parse_file::<StudySpec>(&src).unwrap_err();
        let got: Vec<(usize, usize, &str)> =
            errs.iter().map(|d| (d.line, d.column, d.message.as_str())).collect();
        let tail = "(NaN and infinities are accepted nowhere)";
        assert_eq!(
            got,
            vec![
                (4, 14, &*format!("shapes[0].s[1]: expected a finite number, found .nan {tail}")),
                (5, 17, &*format!("ladder.p_jam: expected a finite number, found -.inf {tail}")),
                (
                    7,
                    39,
                    &*format!("shear[0].max_over_p: expected a finite number, found .inf {tail}")
                ),
            ],
            "{errs:#?}"
        );
        // A string field that reads like a number is text, not a number.
        let src = Source::new("s.yaml", "name: t\ndescription: .nan\n".to_string());
        assert!(parse_file::<StudySpec>(&src).is_ok());
    }

    #[test]
    fn syntax_error_has_a_position() {
        let src = Source::new("s.yaml", "name: [a, b\nsizes: 3\n".to_string());
        let errs = parse_file::<StudySpec>(&src).unwrap_err();
        assert_eq!(errs.len(), 1);
        assert!(errs[0].line >= 1 && errs[0].column >= 1);
    }
}
