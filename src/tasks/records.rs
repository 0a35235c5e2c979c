//! The result files one task reads from another, as serde types: `state.json` (jam and relax),
//! `phi_j.json`, `shear_analysis.json`, and `analysis.json` (the analysis crate's own
//! [`analysis::Analysis`]). A reader deserializes the whole file with [`read`]: a renamed or
//! missing field, or a file of another schema, is an error naming the file and the field,
//! never a NaN, 0 or "" in a table.
//!
//! Conventions of the files (written by `engine`, `phi_j` and `analyze`): units Y = 1, V_p = 1,
//! lengths in V_p^(1/3), stresses in Y, compression positive; serde_json writes a non-finite
//! float as `null`, so a float that may be NaN reads `null` back as NaN ([`nan_null`]).
//! Only the fields the readers use are declared; the files carry more (see their writers).

use std::path::Path;

use anyhow::{bail, Context, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize};
use serde_json::Value;

/// A result file with a schema tag; [`read`] checks it.
pub trait Record: DeserializeOwned {
    /// The `schema` value this type reads.
    const SCHEMA: &'static str;
    /// The file's `schema` value.
    fn schema(&self) -> &str;
}

/// Read and check the record at `path`.
pub fn read<T: Record>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let r: T = serde_json::from_slice(&bytes)
        .with_context(|| format!("{}: not a {} file", path.display(), T::SCHEMA))?;
    if r.schema() != T::SCHEMA {
        bail!("{}: schema {:?}, expected {:?}", path.display(), r.schema(), T::SCHEMA);
    }
    Ok(r)
}

/// Read `analysis.json` (the analysis crate's serde form, schema [`analysis::SCHEMA_VERSION`]).
pub fn read_analysis(path: &Path) -> Result<analysis::Analysis> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let a: analysis::Analysis = serde_json::from_slice(&bytes)
        .with_context(|| format!("{}: not an analysis file", path.display()))?;
    if a.schema_version != analysis::SCHEMA_VERSION {
        bail!(
            "{}: analysis schema {}, expected {}",
            path.display(),
            a.schema_version,
            analysis::SCHEMA_VERSION
        );
    }
    Ok(a)
}

/// A float that is present but may be `null` (a NaN or infinity when written): NaN.
pub fn nan_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn nan_null_vec<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    let v = Vec::<Option<f64>>::deserialize(d)?;
    Ok(v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
}

fn nan_null_rows<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<f64>>, D::Error> {
    let v = Vec::<Vec<Option<f64>>>::deserialize(d)?;
    Ok(v.into_iter().map(|r| r.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect()).collect())
}

/// A field that must be present and may be `null`.
fn nullable<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Option<T>, D::Error> {
    Option::<T>::deserialize(d)
}

/// `state.json` of a jam or a ladder rung.
#[derive(Debug, Clone, Deserialize)]
pub struct StateFile {
    pub schema: String,
    pub summary: StateSummary,
    /// The minimization that produced the state (for a jam: after the fixed-shape stage).
    pub report: RunReport,
    /// A jam's fixed-shape stage; null for a relax or a fixed cell's jam.
    #[serde(deserialize_with = "nullable")]
    pub precompression: Option<RunReport>,
    /// Where a variable-cell jam freed the cell's shape; null otherwise.
    #[serde(deserialize_with = "nullable")]
    pub cell_freed: Option<CellFreedRecord>,
    /// A jam's minimization trace (both stages); null when not traced and for a relax.
    #[serde(deserialize_with = "nullable")]
    pub trace: Option<TraceRecord>,
}

impl Record for StateFile {
    const SCHEMA: &'static str = "jamflow.state/2";
    fn schema(&self) -> &str {
        &self.schema
    }
}

impl StateFile {
    /// Iterations of the whole minimization (fixed-shape stage included).
    pub fn iterations(&self) -> u64 {
        self.report.iterations + self.precompression.as_ref().map_or(0, |r| r.iterations)
    }
    /// Energy evaluations of the whole minimization (fixed-shape stage included).
    pub fn evaluations(&self) -> u64 {
        self.report.evaluations + self.precompression.as_ref().map_or(0, |r| r.evaluations)
    }
    /// Whether the state is an accepted end state (converged, or settled by the settle rule).
    pub fn accepted(&self) -> bool {
        matches!(self.report.status.as_str(), "converged" | "settled")
    }
}

/// The observables of a state (`state.json`'s `summary`).
#[derive(Debug, Clone, Deserialize)]
pub struct StateSummary {
    /// Packing fraction φ.
    #[serde(deserialize_with = "nan_null")]
    pub phi: f64,
    /// Contacts per grain Z (rattlers included).
    #[serde(deserialize_with = "nan_null")]
    pub z: f64,
    /// Largest shear stress of σ_int (Y).
    #[serde(deserialize_with = "nan_null")]
    pub tau_max: f64,
    /// p_int / p_ext.
    #[serde(deserialize_with = "nan_null")]
    pub p_int_over_p_ext: f64,
    /// Generalized enthalpy H (Y V_p).
    #[serde(deserialize_with = "nan_null")]
    pub enthalpy: f64,
    /// Mean contact depth ⟨δ⟩ (V_p^(1/3)).
    #[serde(deserialize_with = "nan_null")]
    pub mean_depth: f64,
}

/// A minimizer's report (`state.json`'s `report` and `precompression`).
#[derive(Debug, Clone, Deserialize)]
pub struct RunReport {
    /// `converged`, `settled`, `iteration_cap`, ..., or `skipped` (a rung not run).
    pub status: String,
    pub iterations: u64,
    pub evaluations: u64,
}

/// The state when a variable-cell jam freed its cell's shape.
#[derive(Debug, Clone, Deserialize)]
pub struct CellFreedRecord {
    pub iteration: u64,
    #[serde(deserialize_with = "nan_null")]
    pub phi: f64,
    #[serde(deserialize_with = "nan_null")]
    pub z: f64,
    #[serde(deserialize_with = "nan_null")]
    pub p_int_over_p_ext: f64,
    /// Which bound ended the fixed-shape stage.
    pub reason: String,
}

/// A minimization trace: parallel arrays, one entry per traced iteration.
#[derive(Debug, Clone, Deserialize)]
pub struct TraceRecord {
    /// Names of the `observables` columns ("phi", "p_int/p_ext", "H", ..., "delta").
    pub names: Vec<String>,
    /// 0 = fixed-shape stage, 1 = the minimization after it.
    pub stage: Vec<u8>,
    /// Iteration counted from the start of the jam.
    pub iteration: Vec<u64>,
    /// Largest scaled residual.
    #[serde(deserialize_with = "nan_null_vec")]
    pub residual: Vec<f64>,
    #[serde(deserialize_with = "nan_null_rows")]
    pub observables: Vec<Vec<f64>>,
}

/// `phi_j.json`: the contact-depth extrapolation of one ladder.
#[derive(Debug, Clone, Deserialize)]
pub struct PhiJFile {
    pub schema: String,
    /// Rungs the fit may take (the lowest pressures).
    pub fit_points: u64,
    /// Every rung offered to the fit, in ladder order.
    pub rungs: Vec<FitRung>,
    /// False when fewer converged rungs entered the fit than a reliable one needs.
    pub reliable: bool,
    /// φ_J, and its standard error; null when no fit was possible.
    #[serde(deserialize_with = "nullable")]
    pub phi_j: Option<f64>,
    #[serde(deserialize_with = "nullable")]
    pub phi_j_stderr: Option<f64>,
}

impl Record for PhiJFile {
    const SCHEMA: &'static str = "jamflow.phi_j/2";
    fn schema(&self) -> &str {
        &self.schema
    }
}

/// One rung as the fit saw it.
#[derive(Debug, Clone, Deserialize)]
pub struct FitRung {
    #[serde(deserialize_with = "nan_null")]
    pub p_ext: f64,
    /// Whether it entered the fit (accepted end state with contacts).
    pub used: bool,
}

/// `shear_analysis.json`: the observables along one shear history.
#[derive(Debug, Clone, Deserialize)]
pub struct ShearAnalysisFile {
    pub schema: String,
    pub steps: Vec<ShearStepRecord>,
    /// G over the start of the loading branch; null when it could not be fitted.
    #[serde(deserialize_with = "nullable")]
    pub modulus: Option<ModulusRecord>,
    /// The yield bracket; null when the history did not yield.
    #[serde(rename = "yield", deserialize_with = "nullable")]
    pub yielded: Option<YieldRecord>,
}

impl Record for ShearAnalysisFile {
    const SCHEMA: &'static str = "jamflow.shear_analysis/2";
    fn schema(&self) -> &str {
        &self.schema
    }
}

/// One step of a shear history. Strains are extension positive, stresses compression positive.
#[derive(Debug, Clone, Deserialize)]
pub struct ShearStepRecord {
    #[serde(deserialize_with = "nan_null")]
    pub pseudo_time: f64,
    /// Applied Δτ_xy (Y).
    #[serde(deserialize_with = "nan_null")]
    pub dtau_xy: f64,
    #[serde(deserialize_with = "nan_null")]
    pub tau_xy: f64,
    #[serde(deserialize_with = "nan_null")]
    pub eps_xy: f64,
    #[serde(deserialize_with = "nan_null")]
    pub eps_v: f64,
    #[serde(deserialize_with = "nan_null")]
    pub sigma_int_xy: f64,
    #[serde(deserialize_with = "nan_null")]
    pub phi: f64,
    #[serde(deserialize_with = "nan_null")]
    pub z_ff: f64,
    /// λ_max(Q); null for shapes without cubic symmetry.
    #[serde(deserialize_with = "nullable")]
    pub s2: Option<f64>,
    pub iterations: u64,
    pub status: String,
    /// The shear task's verdict: converged without a strain jump.
    pub stable: bool,
    #[serde(deserialize_with = "nullable")]
    pub strain_jump: Option<f64>,
}

/// The fitted shear modulus.
#[derive(Debug, Clone, Deserialize)]
pub struct ModulusRecord {
    /// G = dΔτ_xy / d(−ε_xy) (Y).
    #[serde(deserialize_with = "nan_null")]
    pub slope: f64,
}

/// Where a shear history yielded: the first unstable step and the bracket of τ_y/p.
#[derive(Debug, Clone, Deserialize)]
pub struct YieldRecord {
    /// Index of the first unstable step in `steps`.
    pub index: u64,
    /// `not_converged` or `strain_jump`.
    pub reason: String,
    #[serde(deserialize_with = "nullable")]
    pub strain_jump: Option<f64>,
    #[serde(deserialize_with = "nan_null")]
    pub last_stable_over_p: f64,
    #[serde(deserialize_with = "nan_null")]
    pub first_unstable_over_p: f64,
    pub bracketed: bool,
}

/// `shear.json` of one shear segment (the shear task): the reference cell and each step.
#[derive(Debug, Clone, Deserialize)]
pub struct ShearFile {
    pub schema: String,
    /// The jammed cell's lattice vectors h̃₀ (rows of the matrix as written), the strain
    /// reference.
    pub h0: [[f64; 3]; 3],
    pub steps: Vec<ShearTaskStep>,
}

impl Record for ShearFile {
    const SCHEMA: &'static str = "jamflow.shear/2";
    fn schema(&self) -> &str {
        &self.schema
    }
}

/// One step of a shear segment: the applied stress, the strain it produced and the verdict.
#[derive(Debug, Clone, Deserialize)]
pub struct ShearTaskStep {
    /// Step index of the schedule (the packing is `step_<t>.xyz`).
    pub t: u64,
    #[serde(deserialize_with = "nan_null")]
    pub pseudo_time: f64,
    /// Applied Δτ_xy (Y).
    #[serde(deserialize_with = "nan_null")]
    pub dtau_xy: f64,
    #[serde(deserialize_with = "nan_null")]
    pub tau_xy: f64,
    /// Strain tensor against h̃₀ (extension positive).
    pub strain: [[f64; 3]; 3],
    #[serde(deserialize_with = "nan_null")]
    pub eps_v: f64,
    pub stable: bool,
    #[serde(deserialize_with = "nullable")]
    pub strain_jump: Option<f64>,
    pub report: RunReport,
}

/// One entry of the aggregate's `thumbnails.json`: the jammed packing of the smallest seed
/// per (shape, s, N, cell), lab frame, with each grain's face-face cluster size.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ThumbnailRecord {
    pub shape: pipeline::study::Shape,
    pub s: Option<f64>,
    pub n: u64,
    pub seed: u64,
    /// `variable` or `fixed-shape`.
    pub cell: String,
    pub phi_j: Option<f64>,
    /// The cell's lattice vectors (columns of h̃, each as [x, y, z]).
    pub lattice: Vec<[f64; 3]>,
    /// Centroids wrapped into the cell.
    pub positions: Vec<[f64; 3]>,
    /// Orientations as quaternions [w, i, j, k].
    pub orientations: Vec<[f64; 4]>,
    pub cluster_size: Vec<usize>,
}

/// One entry of the aggregate's `shear.json`: a shear history's labels, its yield step and
/// stress, and its analysis' modulus, yield and loops as that file has them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ShearHistoryRecord {
    pub shape: String,
    pub s: Option<f64>,
    pub n: u64,
    pub seed: u64,
    pub cell: String,
    /// `oscillatory` or `ramp`.
    pub protocol: String,
    pub schedule: String,
    pub p_ext: f64,
    pub modulus: Value,
    #[serde(rename = "yield")]
    pub yielded: Value,
    pub loops: Value,
    /// The first unstable step, and its Δτ_xy / p_ext (the upper end of the yield bracket).
    pub yield_index: Option<u64>,
    pub yield_dtau_over_p: Option<f64>,
}

/// Write `items` as a JSON array the way `util::write_json` writes any value (keys sorted).
pub fn write_list<T: Serialize>(path: &Path, items: &[T]) -> Result<()> {
    let v = serde_json::to_value(items).context("encoding a record list")?;
    super::util::write_json(path, &v)
}

/// Read a JSON array of records.
pub fn read_list<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_slice(&bytes)
        .with_context(|| format!("{}: not the expected list", path.display()))
}

/// The raw JSON of a record file, for the parts a task passes on unread (the thumbnails'
/// cluster sizes, the shear loops).
pub fn read_raw(path: &Path) -> Result<Value> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_slice(&bytes).with_context(|| format!("{}: not JSON", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn state() -> Value {
        json!({
            "schema": "jamflow.state/2", "p_ext": 1e-4,
            "summary": {"phi": 0.63, "z": 6.1, "tau_max": 1e-9, "p_int_over_p_ext": 1.0, "enthalpy": 0.2, "mean_depth": null, "n_contacts": 1200},
            "report": {"method": "lbfgs", "status": "converged", "iterations": 900, "evaluations": 950},
            "precompression": {"status": "converged", "iterations": 50, "evaluations": 55},
            "cell_freed": {"iteration": 50, "phi": 0.08, "z": 1.0, "p_int_over_p_ext": 0.1, "reason": "pressure"},
            "trace": null
        })
    }

    fn write(v: &Value) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.json");
        std::fs::write(&path, serde_json::to_vec_pretty(v).unwrap()).unwrap();
        (dir, path)
    }

    #[test]
    fn a_state_reads_with_its_stages_and_nan_for_null() {
        let (_d, path) = write(&state());
        let s: StateFile = read(&path).unwrap();
        assert_eq!((s.iterations(), s.evaluations()), (950, 1005));
        assert!(s.accepted() && s.summary.mean_depth.is_nan() && s.trace.is_none());
        assert_eq!(s.cell_freed.unwrap().iteration, 50);
    }

    #[test]
    fn a_renamed_field_is_an_error_naming_the_file_and_the_field() {
        let mut v = state();
        let phi = v["summary"].as_object_mut().unwrap().remove("phi").unwrap();
        v["summary"]["phi_renamed"] = phi;
        let (_d, path) = write(&v);
        let e = format!("{:#}", read::<StateFile>(&path).unwrap_err());
        assert!(
            e.contains(&path.display().to_string()) && e.contains("missing field `phi`"),
            "{e}"
        );
        // A nullable field must still be there.
        let mut v = state();
        v.as_object_mut().unwrap().remove("cell_freed");
        let (_d, path) = write(&v);
        let e = format!("{:#}", read::<StateFile>(&path).unwrap_err());
        assert!(e.contains("missing field `cell_freed`"), "{e}");
    }

    #[test]
    fn another_schema_is_an_error() {
        let mut v = state();
        v["schema"] = json!("jamflow.state/1");
        let (_d, path) = write(&v);
        let e = format!("{:#}", read::<StateFile>(&path).unwrap_err());
        assert!(e.contains("\"jamflow.state/1\"") && e.contains("\"jamflow.state/2\""), "{e}");
        let (_d, path) = write(&json!({"schema": "jamflow.phi_j/2"}));
        assert!(read::<PhiJFile>(&path).is_err());
    }
}
