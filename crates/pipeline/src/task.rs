//! Tasks: their kinds, their identity, the typed parameters of each kind, and the trait
//! through which the binary supplies what a kind does.
//!
//! The pipeline knows what a task *is* (kind, parameters, inputs, thread demand) but not what
//! it *does*: a [`TaskRunner`] runs it. Parameters are stored as JSON ([`TaskSpec::params`]),
//! made from the typed structs of this module; a runner reads them back with
//! [`TaskSpec::params_as`].

use std::fmt;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::study::{Analysis, CellMode, Protocol, Shape, ShearSchedule};

/// The kinds of task the expansion creates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// Random dilute state, minimize H at p_jam. Params [`JamParams`]; no inputs.
    Jam,
    /// Continue the previous packing at a lower pressure. Params [`RelaxParams`]; input: the
    /// previous packing (jam or relax).
    Relax,
    /// Extrapolate phi_J from the ladder's lowest-pressure packings. Params [`PhiJParams`];
    /// inputs: those packings, highest pressure first.
    PhiJ,
    /// Structure and mechanics of one packing. Params [`AnalyzeParams`]; input: the packing.
    Analyze,
    /// One segment of a shear schedule. Params [`ShearParams`]; inputs: the jammed packing,
    /// then the previous segment (if any).
    Shear,
    /// Observables along a shear history. Params [`AnalyzeShearParams`]; inputs: the jammed
    /// packing, then every segment in order.
    AnalyzeShear,
    /// One study's results gathered into tables. Params [`AggregateParams`]; inputs: every
    /// other task of the study, in plan order.
    Aggregate,
    /// One figure. Params [`FigureParams`]; inputs: the aggregates of its studies.
    Figure,
    /// The data release tables. Params [`TablesParams`]; inputs: every aggregate.
    Tables,
    /// `REPORT.md`, the paper's numbers beside ours. Params [`ReportParams`]; inputs: every
    /// aggregate.
    Report,
}

impl TaskKind {
    /// Every kind, in pipeline order.
    pub const ALL: [TaskKind; 10] = [
        TaskKind::Jam,
        TaskKind::Relax,
        TaskKind::PhiJ,
        TaskKind::Analyze,
        TaskKind::Shear,
        TaskKind::AnalyzeShear,
        TaskKind::Aggregate,
        TaskKind::Figure,
        TaskKind::Tables,
        TaskKind::Report,
    ];

    /// The snake_case name used in task names, key.json and the plan listing.
    pub fn as_str(self) -> &'static str {
        match self {
            TaskKind::Jam => "jam",
            TaskKind::Relax => "relax",
            TaskKind::PhiJ => "phi_j",
            TaskKind::Analyze => "analyze",
            TaskKind::Shear => "shear",
            TaskKind::AnalyzeShear => "analyze_shear",
            TaskKind::Aggregate => "aggregate",
            TaskKind::Figure => "figure",
            TaskKind::Tables => "tables",
            TaskKind::Report => "report",
        }
    }
}

impl fmt::Display for TaskKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One realization: what makes a packing's history unique before any pressure is applied.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Realization {
    /// Grain shape.
    pub shape: Shape,
    /// Number of grains N.
    pub n: u64,
    /// Seed of the random initial state (ChaCha, seeded explicitly).
    pub seed: u64,
    /// Cell mode.
    pub cell: CellMode,
    /// Minimization protocol used throughout.
    pub protocol: Protocol,
}

/// Parameters of [`TaskKind::Jam`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JamParams {
    /// The realization.
    pub realization: Realization,
    /// External pressure p_ext, Y (the ladder's p_jam).
    pub p_ext: f64,
}

/// Parameters of [`TaskKind::Relax`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RelaxParams {
    /// The realization.
    pub realization: Realization,
    /// Pressures the input packing went through, Y, p_jam first (so the identity names the
    /// whole history).
    pub history: Vec<f64>,
    /// New external pressure p_ext, Y.
    pub p_ext: f64,
}

/// Parameters of [`TaskKind::PhiJ`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhiJParams {
    /// The realization.
    pub realization: Realization,
    /// Every ladder pressure, Y, p_jam first.
    pub pressures: Vec<f64>,
    /// Number of lowest-pressure packings fitted (the inputs).
    pub fit_points: usize,
}

/// Parameters of [`TaskKind::Analyze`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnalyzeParams {
    /// The realization.
    pub realization: Realization,
    /// Pressures the packing went through, Y; the last is its p_ext.
    pub history: Vec<f64>,
    /// Analysis settings.
    pub analysis: Analysis,
}

/// Parameters of [`TaskKind::Shear`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShearParams {
    /// The realization.
    pub realization: Realization,
    /// p_ext of the jammed packing sheared, Y.
    pub p_ext: f64,
    /// The whole schedule.
    pub schedule: ShearSchedule,
    /// Index of this segment (0-based) in [`ShearSchedule::segments`].
    pub segment: usize,
}

/// Parameters of [`TaskKind::AnalyzeShear`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnalyzeShearParams {
    /// The realization.
    pub realization: Realization,
    /// p_ext of the jammed packing sheared, Y.
    pub p_ext: f64,
    /// The schedule.
    pub schedule: ShearSchedule,
    /// Analysis settings applied along the history.
    pub analysis: Analysis,
}

/// Parameters of [`TaskKind::Aggregate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AggregateParams {
    /// Study name.
    pub study: String,
}

/// Parameters of [`TaskKind::Figure`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FigureParams {
    /// Figure id (`fig2b`).
    pub id: String,
    /// Caption from `pipeline.yaml`.
    pub caption: String,
    /// Studies feeding it, in input order.
    pub studies: Vec<String>,
}

/// Parameters of [`TaskKind::Tables`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TablesParams {
    /// Studies, in input order.
    pub studies: Vec<String>,
}

/// Parameters of [`TaskKind::Report`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportParams {
    /// Figure ids of the plan, sorted.
    pub figures: Vec<String>,
    /// Studies, in input order.
    pub studies: Vec<String>,
}

/// A node of the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSpec {
    /// Readable, unique, stable under parameter changes (it names the *slot*, e.g.
    /// `relax/tetrahedron/N100/seed1/variable/step2`, so a miss can be explained against
    /// what last ran in that slot).
    pub name: String,
    /// Kind.
    pub kind: TaskKind,
    /// Canonical parameters (JSON of the kind's params struct).
    pub params: serde_json::Value,
    /// Identity: blake3 of kind and canonical params (hex, 32 chars). Two studies asking for
    /// the same computation share one node.
    pub identity: String,
    /// Cores the task uses when it runs (its own parallelism); the executor never runs more
    /// than `-j` cores' worth of tasks at once.
    pub threads: usize,
    /// Subdirectory of the report directory its outputs are copied to after it completes
    /// (`figures`, `data`; empty: the report directory itself), if any.
    pub publish: Option<String>,
    /// Studies that asked for it, sorted.
    pub studies: Vec<String>,
}

impl TaskSpec {
    /// Make a task from typed parameters.
    pub fn new<P: Serialize>(name: impl Into<String>, kind: TaskKind, params: &P) -> TaskSpec {
        let params = serde_json::to_value(params).expect("task parameters are plain data");
        let identity = crate::canonical::identity(kind.as_str(), &params);
        TaskSpec {
            name: name.into(),
            kind,
            params,
            identity,
            threads: 1,
            publish: None,
            studies: Vec::new(),
        }
    }

    /// Read the parameters back as the kind's struct.
    pub fn params_as<P: DeserializeOwned>(&self) -> Result<P, serde_json::Error> {
        serde_json::from_value(self.params.clone())
    }
}

/// An upstream output handed to a running task.
#[derive(Debug, Clone)]
pub struct InputArtifact {
    /// Upstream task name.
    pub name: String,
    /// Upstream kind.
    pub kind: TaskKind,
    /// Upstream parameters.
    pub params: serde_json::Value,
    /// Directory holding its output files (read only: it is a cache entry).
    pub dir: PathBuf,
    /// Output hash (blake3 over the output files).
    pub output_hash: String,
    /// Output file names relative to `dir`, sorted.
    pub files: Vec<String>,
}

impl InputArtifact {
    /// Path of one of its files.
    pub fn file(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }
}

/// What the executor grants a running task.
#[derive(Debug, Clone, Copy)]
pub struct RunContext {
    /// Cores reserved for the task (its demand, capped at `-j`). The task runs on the
    /// executor's rayon pool, so rayon parallelism inside it shares those `-j` threads.
    pub threads: usize,
}

/// A task's failure, as any error (anyhow errors convert into it).
pub type TaskError = Box<dyn std::error::Error + Send + Sync>;

/// What the binary supplies: the code fingerprint of each kind and how to run a task.
pub trait TaskRunner: Sync {
    /// A fingerprint of the code a kind runs (e.g. blake3 of the sources of the crates it
    /// uses, computed at build time). Part of the cache key: change it and that kind reruns,
    /// with its dependents unless its outputs come out byte-identical.
    fn code_fingerprint(&self, kind: TaskKind) -> String;

    /// Run `task`, writing its outputs into `out_dir` (empty, exists). Outputs must depend
    /// only on the parameters and inputs (never on time, thread count or paths) so that reruns
    /// are byte-identical and early cutoff works.
    fn run(
        &self,
        task: &TaskSpec,
        inputs: &[InputArtifact],
        out_dir: &Path,
        ctx: &RunContext,
    ) -> Result<(), TaskError>;

    /// Cores the task will use; defaults to the plan's [`TaskSpec::threads`].
    fn thread_demand(&self, task: &TaskSpec) -> usize {
        task.threads
    }

    /// Called once at the end of a run that publishes (`ExecOptions::publish`), with every
    /// task's result and the report directory: what no task may write, because it is not a
    /// function of the inputs (the machine times of the tasks), is published here. An error
    /// fails the run (exit code 1) after everything else is done. Default: nothing.
    fn after_run(
        &self,
        _plan: &crate::plan::Plan,
        _summary: &crate::exec::Summary,
        _reports_dir: &Path,
    ) -> Result<(), TaskError> {
        Ok(())
    }
}
