//! The plan: the task DAG (petgraph) expanded from resolved studies, with its targets.
//!
//! Expansion, per study, per protocol variant, shape, size, seed and cell mode (one
//! *realization*):
//! ```text
//! jam(p_jam) -> relax(step1) -> relax(step2) -> ...        (the ladder, chained)
//!   the last fit_points packings -> phi_j                   (extrapolation of phi_J)
//!   each analyzed packing -> analyze                        (jammed only, or every step)
//! jam -> shear(segment 1) -> shear(segment 2) -> ...        (per schedule, chained)
//!   jam + segments -> analyze_shear
//! every task of the study -> aggregate(study)
//! aggregates of its studies -> figure(id);  every aggregate -> tables, report (REPORT.md)
//! ```
//! A task's identity is its kind and canonical parameters; two studies asking for the same
//! computation (say the shear study's N = 100 jams and the tetrahedra study's) share one
//! node. Names are readable and stable under parameter changes; they name the slot a task
//! occupies, which is what `plan` compares against to explain a rerun.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt::Write as _;
use std::path::PathBuf;

use petgraph::graph::{DiGraph, NodeIndex};

use crate::error::{Error, Result};
use crate::resolve::Resolved;
use crate::study::{AnalyzeAt, StopRule, Study};
use crate::task::*;

/// The validated, expanded pipeline: what the executor runs.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Profile applied.
    pub profile: String,
    /// Every profile defined in `pipeline.yaml`.
    pub profiles: Vec<String>,
    /// Directory of `pipeline.yaml`.
    pub root: PathBuf,
    /// Cache directory.
    pub cache_dir: PathBuf,
    /// Report directory (figures and tables are published below it).
    pub reports_dir: PathBuf,
    /// Figure id -> caption.
    pub figures: BTreeMap<String, String>,
    /// The resolved studies.
    pub studies: Vec<Study>,
    tasks: Vec<TaskSpec>,
    deps: Vec<Vec<usize>>,
    dependents: Vec<Vec<usize>>,
    graph: DiGraph<usize, ()>,
    order: Vec<usize>,
    targets: BTreeMap<String, usize>,
}

impl Plan {
    /// Expand resolved studies into the task graph.
    pub fn expand(res: Resolved) -> Plan {
        let mut b = Builder::default();
        let mut aggregates: Vec<(String, usize)> = Vec::new();
        for study in &res.studies {
            let members = expand_study(&mut b, study);
            let mut t = TaskSpec::new(
                format!("aggregate/{}", study.name),
                TaskKind::Aggregate,
                &AggregateParams { study: study.name.clone() },
            );
            t.threads = 1;
            let agg = b.add(t, members, &study.name);
            aggregates.push((study.name.clone(), agg));
        }
        let mut targets = BTreeMap::new();
        for (id, caption) in &res.figures {
            let feeding: Vec<&(String, usize)> = aggregates
                .iter()
                .filter(|(s, _)| {
                    res.studies.iter().any(|study| &study.name == s && study.figures.contains(id))
                })
                .collect();
            let params = FigureParams {
                id: id.clone(),
                caption: caption.clone(),
                studies: feeding.iter().map(|(s, _)| s.clone()).collect(),
            };
            let mut t = TaskSpec::new(format!("figure/{id}"), TaskKind::Figure, &params);
            t.publish = Some("figures".into());
            let i = b.add(t, feeding.iter().map(|(_, i)| *i).collect(), "");
            targets.insert(id.clone(), i);
        }
        let mut t = TaskSpec::new(
            "tables",
            TaskKind::Tables,
            &TablesParams { studies: aggregates.iter().map(|(s, _)| s.clone()).collect() },
        );
        t.publish = Some("data".into());
        let tables = b.add(t, aggregates.iter().map(|(_, i)| *i).collect(), "");
        targets.insert("tables".into(), tables);
        let params = ReportParams {
            figures: res.figures.keys().cloned().collect(),
            studies: aggregates.iter().map(|(s, _)| s.clone()).collect(),
        };
        let mut t = TaskSpec::new("report", TaskKind::Report, &params);
        t.publish = Some(String::new());
        let report = b.add(t, aggregates.iter().map(|(_, i)| *i).collect(), "");
        targets.insert("report".into(), report);
        for (s, i) in &aggregates {
            targets.entry(s.clone()).or_insert(*i);
        }
        b.disambiguate();
        let mut plan = Plan::from_parts(b.tasks, b.deps, targets)
            .expect("expansion builds an acyclic graph in order");
        plan.profile = res.profile;
        plan.profiles = res.profiles;
        plan.root = res.root;
        plan.cache_dir = res.cache_dir;
        plan.reports_dir = res.reports_dir;
        plan.figures = res.figures;
        plan.studies = res.studies;
        plan
    }

    /// A plan from hand-made tasks (for tests and other front ends): `deps[i]` lists the
    /// inputs of task i in order; `targets` maps target names to tasks. Names must be unique
    /// and the graph acyclic.
    pub fn from_tasks(
        tasks: Vec<TaskSpec>,
        deps: Vec<Vec<usize>>,
        targets: BTreeMap<String, usize>,
    ) -> Result<Plan> {
        Plan::from_parts(tasks, deps, targets)
    }

    fn from_parts(
        tasks: Vec<TaskSpec>,
        deps: Vec<Vec<usize>>,
        targets: BTreeMap<String, usize>,
    ) -> Result<Plan> {
        let n = tasks.len();
        if deps.len() != n {
            return Err(Error::Graph(format!("{} tasks but {} dependency lists", n, deps.len())));
        }
        let mut seen = BTreeSet::new();
        for t in &tasks {
            if !seen.insert(t.name.as_str()) {
                return Err(Error::Graph(format!("task name `{}` is used twice", t.name)));
            }
        }
        let mut graph = DiGraph::with_capacity(n, 0);
        for i in 0..n {
            graph.add_node(i);
        }
        let mut dependents = vec![Vec::new(); n];
        for (i, ds) in deps.iter().enumerate() {
            for &d in ds {
                if d >= n {
                    return Err(Error::Graph(format!(
                        "task `{}` depends on task #{d}, which does not exist",
                        tasks[i].name
                    )));
                }
                graph.add_edge(NodeIndex::new(d), NodeIndex::new(i), ());
                if !dependents[d].contains(&i) {
                    dependents[d].push(i);
                }
            }
        }
        // A topological order that keeps the given order where it already is one (as for an
        // expanded plan): repeatedly take the lowest-index task whose inputs are all placed.
        let mut indeg: Vec<usize> = deps.iter().map(|d| d.len()).collect();
        let mut ready: BTreeSet<usize> = (0..n).filter(|&i| indeg[i] == 0).collect();
        let mut order = Vec::with_capacity(n);
        while let Some(i) = ready.pop_first() {
            order.push(i);
            for &j in &dependents[i] {
                indeg[j] -= deps[j].iter().filter(|&&d| d == i).count();
                if indeg[j] == 0 {
                    ready.insert(j);
                }
            }
        }
        if let Err(c) = petgraph::algo::toposort(&graph, None) {
            return Err(Error::Graph(format!(
                "cycle through task `{}`",
                tasks[c.node_id().index()].name
            )));
        }
        for (name, &i) in &targets {
            if i >= n {
                return Err(Error::Graph(format!(
                    "target `{name}` points at task #{i}, which does not exist"
                )));
            }
        }
        Ok(Plan {
            profile: String::new(),
            profiles: Vec::new(),
            root: PathBuf::new(),
            cache_dir: PathBuf::from("cache"),
            reports_dir: PathBuf::from("reports"),
            figures: BTreeMap::new(),
            studies: Vec::new(),
            tasks,
            deps,
            dependents,
            graph,
            order,
            targets,
        })
    }

    /// Every task, in a topological order (inputs before the tasks that read them) for plans
    /// made by [`Plan::expand`].
    pub fn tasks(&self) -> &[TaskSpec] {
        &self.tasks
    }

    /// Task indices in a deterministic topological order.
    pub fn order(&self) -> &[usize] {
        &self.order
    }

    /// Inputs of task `i`, in the order the runner receives them.
    pub fn deps(&self, i: usize) -> &[usize] {
        &self.deps[i]
    }

    /// Tasks that read task `i`'s output.
    pub fn dependents(&self, i: usize) -> &[usize] {
        &self.dependents[i]
    }

    /// The petgraph DAG; node weights are task indices, edges run from input to reader.
    pub fn graph(&self) -> &DiGraph<usize, ()> {
        &self.graph
    }

    /// Index of the task named `name`.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.tasks.iter().position(|t| t.name == name)
    }

    /// Target names (figure ids, study names, `tables`) and the task each means.
    pub fn targets(&self) -> &BTreeMap<String, usize> {
        &self.targets
    }

    /// Which tasks a run of `targets` needs: the targets and everything upstream. Empty
    /// `targets` means every task. A target is a figure id, a study name, `tables`, or a task
    /// name.
    pub fn needed(&self, targets: &[String]) -> Result<Vec<bool>> {
        let n = self.tasks.len();
        if targets.is_empty() {
            return Ok(vec![true; n]);
        }
        let mut need = vec![false; n];
        let mut stack = Vec::new();
        for t in targets {
            let i = match self.targets.get(t).copied().or_else(|| self.find(t)) {
                Some(i) => i,
                None => {
                    return Err(Error::UnknownTarget {
                        name: t.clone(),
                        known: self.targets.keys().cloned().collect::<Vec<_>>().join(", "),
                    })
                }
            };
            stack.push(i);
        }
        while let Some(i) = stack.pop() {
            if !need[i] {
                need[i] = true;
                stack.extend(self.deps[i].iter().copied());
            }
        }
        Ok(need)
    }

    /// The task list, one line per task in plan order: name, kind, thread demand, inputs.
    /// This is the golden format of the tests.
    pub fn listing(&self) -> String {
        let mut s = String::new();
        for (i, t) in self.tasks.iter().enumerate() {
            let _ = write!(s, "{} [{} threads={}]", t.name, t.kind, t.threads);
            if !self.deps[i].is_empty() {
                let names: Vec<&str> =
                    self.deps[i].iter().map(|&d| self.tasks[d].name.as_str()).collect();
                let _ = write!(s, " <- {}", names.join(", "));
            }
            s.push('\n');
        }
        s
    }

    /// Number of tasks of each kind.
    pub fn counts(&self) -> BTreeMap<TaskKind, usize> {
        let mut m = BTreeMap::new();
        for t in &self.tasks {
            *m.entry(t.kind).or_insert(0) += 1;
        }
        m
    }
}

#[derive(Default)]
struct Builder {
    tasks: Vec<TaskSpec>,
    deps: Vec<Vec<usize>>,
    by_identity: HashMap<String, usize>,
}

impl Builder {
    fn add(&mut self, mut t: TaskSpec, deps: Vec<usize>, study: &str) -> usize {
        if let Some(&i) = self.by_identity.get(&t.identity) {
            let s = &mut self.tasks[i].studies;
            if !study.is_empty() && !s.iter().any(|x| x == study) {
                s.push(study.to_string());
                s.sort();
            }
            // Identical parameters imply identical inputs: every input's parameters are a
            // function of this task's (the history is part of them).
            debug_assert_eq!(self.deps[i], deps, "task `{}` reached with different inputs", t.name);
            return i;
        }
        if !study.is_empty() {
            t.studies = vec![study.to_string()];
        }
        self.by_identity.insert(t.identity.clone(), self.tasks.len());
        self.tasks.push(t);
        self.deps.push(deps);
        self.tasks.len() - 1
    }

    /// Two different computations in one slot name (two studies with different protocols for
    /// the same realization): qualify each by its first study, then by identity if needed.
    fn disambiguate(&mut self) {
        for round in 0..2 {
            let mut groups: HashMap<String, Vec<usize>> = HashMap::new();
            for (i, t) in self.tasks.iter().enumerate() {
                groups.entry(t.name.clone()).or_default().push(i);
            }
            let mut clashes: Vec<Vec<usize>> =
                groups.into_values().filter(|g| g.len() > 1).collect();
            if clashes.is_empty() {
                return;
            }
            clashes.sort();
            for g in clashes {
                for i in g {
                    let t = &mut self.tasks[i];
                    t.name = if round == 0 {
                        format!("{}@{}", t.name, t.studies.first().cloned().unwrap_or_default())
                    } else {
                        format!("{}#{}", t.name, &t.identity[..8])
                    };
                }
            }
        }
    }
}

fn expand_study(b: &mut Builder, study: &Study) -> Vec<usize> {
    let mut members = Vec::new();
    let push = |members: &mut Vec<usize>, i: usize| {
        if !members.contains(&i) {
            members.push(i);
        }
    };
    let threads = study.threads as usize;
    for v in &study.variants {
        for shape in &study.shapes {
            for (n, seeds) in &study.realizations {
                for &seed in seeds {
                    for &cell in &study.cells {
                        let real = Realization {
                            shape: *shape,
                            n: *n,
                            seed,
                            cell,
                            protocol: v.protocol.clone(),
                        };
                        let mut pk = format!("{}/N{n}/seed{seed}/{}", shape.label(), cell.as_str());
                        if !v.label.is_empty() {
                            pk = format!("{pk}/{}", v.label);
                        }
                        let p_jam = v.ladder.p_jam;
                        // A jam stops on its residuals whatever the protocol's stop rule (the
                        // rule is the ladder's), so its key leaves the rule out: protocols that
                        // differ only there share their jams.
                        let mut jam_real = real.clone();
                        jam_real.protocol.stop = StopRule::Residuals;
                        let mut t = TaskSpec::new(
                            format!("jam/{pk}"),
                            TaskKind::Jam,
                            &JamParams { realization: jam_real, p_ext: p_jam },
                        );
                        t.threads = threads;
                        let jam = b.add(t, vec![], &study.name);
                        push(&mut members, jam);
                        let mut chain = vec![jam];
                        let mut history = vec![p_jam];
                        let analyze = |b: &mut Builder,
                                       members: &mut Vec<usize>,
                                       step: usize,
                                       history: &[f64],
                                       input: usize| {
                            let params = AnalyzeParams {
                                realization: real.clone(),
                                history: history.to_vec(),
                                analysis: study.analysis.clone(),
                            };
                            let t = TaskSpec::new(
                                format!("analyze/{pk}/step{step}"),
                                TaskKind::Analyze,
                                &params,
                            );
                            let i = b.add(t, vec![input], &study.name);
                            if !members.contains(&i) {
                                members.push(i);
                            }
                        };
                        analyze(b, &mut members, 0, &history, jam);
                        for (k, &p) in v.ladder.steps.iter().enumerate() {
                            let params = RelaxParams {
                                realization: real.clone(),
                                history: history.clone(),
                                p_ext: p,
                            };
                            let mut t = TaskSpec::new(
                                format!("relax/{pk}/step{}", k + 1),
                                TaskKind::Relax,
                                &params,
                            );
                            t.threads = threads;
                            let prev = *chain.last().expect("chain starts with the jam");
                            let i = b.add(t, vec![prev], &study.name);
                            push(&mut members, i);
                            chain.push(i);
                            history.push(p);
                            if study.analyze_at == AnalyzeAt::All {
                                analyze(b, &mut members, k + 1, &history, i);
                            }
                        }
                        if !v.ladder.steps.is_empty() {
                            let fit = v.ladder.fit_points;
                            let params = PhiJParams {
                                realization: real.clone(),
                                pressures: v.ladder.pressures(),
                                fit_points: fit,
                            };
                            let t = TaskSpec::new(format!("phi_j/{pk}"), TaskKind::PhiJ, &params);
                            let inputs = chain[chain.len() - fit..].to_vec();
                            let i = b.add(t, inputs, &study.name);
                            push(&mut members, i);
                        }
                        for sched in &study.shear {
                            let mut segs = Vec::new();
                            for (j, seg) in sched.segments().iter().enumerate() {
                                let params = ShearParams {
                                    realization: real.clone(),
                                    p_ext: p_jam,
                                    schedule: sched.clone(),
                                    segment: j,
                                };
                                let mut t = TaskSpec::new(
                                    format!("shear/{pk}/{}/{seg}", sched.name()),
                                    TaskKind::Shear,
                                    &params,
                                );
                                t.threads = threads;
                                let mut inputs = vec![jam];
                                inputs.extend(segs.last().copied());
                                let i = b.add(t, inputs, &study.name);
                                push(&mut members, i);
                                segs.push(i);
                            }
                            let params = AnalyzeShearParams {
                                realization: real.clone(),
                                p_ext: p_jam,
                                schedule: sched.clone(),
                                analysis: study.analysis.clone(),
                            };
                            let t = TaskSpec::new(
                                format!("analyze_shear/{pk}/{}", sched.name()),
                                TaskKind::AnalyzeShear,
                                &params,
                            );
                            let mut inputs = vec![jam];
                            inputs.extend(segs);
                            let i = b.add(t, inputs, &study.name);
                            push(&mut members, i);
                        }
                    }
                }
            }
        }
    }
    members
}
