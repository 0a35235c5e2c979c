//! What a run would do and why: each task is cached, will run (with the reasons, old and new
//! values side by side, found by comparing its key's ingredients with the last completion
//! recorded in its slot), or waits on upstream tasks that will run (its key is unknown until
//! their outputs exist; early cutoff may still make it a hit).

use std::collections::{BTreeMap, HashSet};
use std::fmt::Write as _;

use serde_json::Value;

use crate::cache::{Cache, InputRef, KeyIngredients, KEY_SCHEMA};
use crate::error::Result;
use crate::plan::Plan;
use crate::task::{TaskKind, TaskRunner};

/// A task's state in an explanation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum State {
    /// Its entry exists: it will not run.
    Cached,
    /// It will run: its key is known and not cached, or its own parameters, code or schema
    /// changed (or it is new).
    Run,
    /// Nothing of its own changed but its key depends on upstream outputs not yet computed:
    /// it runs only if they change.
    Waits,
    /// Not needed by the targets asked for.
    NotNeeded,
}

impl State {
    /// Short name for listings.
    pub fn as_str(self) -> &'static str {
        match self {
            State::Cached => "cached",
            State::Run => "run",
            State::Waits => "waits",
            State::NotNeeded => "skip",
        }
    }
}

/// One changed value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Change {
    /// Where (a parameter path, or an input's name).
    pub what: String,
    /// The value in the last completion of the slot.
    pub old: String,
    /// The value now.
    pub new: String,
}

/// Why a task runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reason {
    /// Nothing ever completed in this slot.
    New,
    /// Parameters differ from the slot's last completion.
    ParamsChanged(Vec<Change>),
    /// Upstream outputs differ (or inputs were added or removed).
    InputsChanged(Vec<Change>),
    /// The kind's code fingerprint differs.
    CodeChanged(Change),
    /// The cache key schema differs.
    SchemaChanged(Change),
    /// The same ingredients completed before but the entry is gone (gc, a damaged entry
    /// removed by verify, another cache directory).
    EntryMissing,
    /// Nothing of its own changed, but upstream tasks (listed) will run first: it runs only if
    /// their outputs change (early cutoff).
    UpstreamRuns(Vec<String>),
}

impl Reason {
    /// One line of text.
    pub fn render(&self) -> String {
        fn changes(c: &[Change]) -> String {
            let v: Vec<String> =
                c.iter().take(4).map(|c| format!("{}: {} -> {}", c.what, c.old, c.new)).collect();
            let more =
                if c.len() > 4 { format!("; and {} more", c.len() - 4) } else { String::new() };
            format!("{}{more}", v.join("; "))
        }
        match self {
            Reason::New => "new (never run in this slot)".into(),
            Reason::ParamsChanged(c) => format!("parameters changed: {}", changes(c)),
            Reason::InputsChanged(c) => format!("upstream output changed: {}", changes(c)),
            Reason::CodeChanged(c) => format!("code changed: {} {} -> {}", c.what, c.old, c.new),
            Reason::SchemaChanged(c) => format!("cache schema changed: {} -> {}", c.old, c.new),
            Reason::EntryMissing => {
                "cache entry missing (same inputs ran before; removed by gc or verify?)".into()
            }
            Reason::UpstreamRuns(names) => {
                let shown: Vec<&str> = names.iter().take(2).map(String::as_str).collect();
                let more = if names.len() > 2 {
                    format!(" and {} more", names.len() - 2)
                } else {
                    String::new()
                };
                format!(
                    "upstream reruns: {}{more}; runs only if that output changes",
                    shown.join(", ")
                )
            }
        }
    }
}

/// One task's line.
#[derive(Debug, Clone)]
pub struct TaskStatus {
    /// Task index in the plan.
    pub task: usize,
    /// Task name.
    pub name: String,
    /// Kind.
    pub kind: TaskKind,
    /// State.
    pub state: State,
    /// Its key when known.
    pub key: Option<String>,
    /// For a task that waits: the key of its slot's last completion, which a run reuses when
    /// the upstream outputs come out unchanged (so `gc` must keep that entry).
    pub last_key: Option<String>,
    /// Why it runs (empty when cached or not needed).
    pub reasons: Vec<Reason>,
}

/// The explanation of a plan against a cache, one entry per task in plan order.
#[derive(Debug, Clone)]
pub struct Explanation {
    /// Per task, in the plan's topological order.
    pub items: Vec<TaskStatus>,
    /// Expected run time per task, by plan task index ([`crate::estimate`]).
    pub expected: Vec<crate::estimate::Expected>,
}

impl Explanation {
    /// Count of tasks per state.
    pub fn counts(&self) -> BTreeMap<State, usize> {
        let mut m = BTreeMap::new();
        for t in &self.items {
            *m.entry(t.state).or_insert(0) += 1;
        }
        m
    }

    /// Keys of the cached tasks.
    pub fn cached_keys(&self) -> HashSet<String> {
        self.items
            .iter()
            .filter(|t| t.state == State::Cached)
            .filter_map(|t| t.key.clone())
            .collect()
    }

    /// What `gc` keeps: the cached tasks' keys and, for the tasks that wait on upstream tasks,
    /// the last key of their slots (a hit if the upstream outputs do not change).
    pub fn reusable_keys(&self) -> HashSet<String> {
        let mut keys = self.cached_keys();
        keys.extend(
            self.items
                .iter()
                .filter(|t| t.state == State::Waits)
                .filter_map(|t| t.last_key.clone()),
        );
        keys
    }

    /// The state of task `name`.
    pub fn state_of(&self, name: &str) -> Option<State> {
        self.items.iter().find(|t| t.name == name).map(|t| t.state)
    }

    /// The listing printed by `jamflow plan`: state, kind, name, reasons; then totals.
    pub fn render(&self, include_cached: bool) -> String {
        let mut s = String::new();
        let w = self.items.iter().map(|t| t.name.len()).max().unwrap_or(0).min(72);
        for t in &self.items {
            if t.state == State::NotNeeded || (!include_cached && t.state == State::Cached) {
                continue;
            }
            let why: Vec<String> = t.reasons.iter().map(Reason::render).collect();
            let _ = writeln!(
                s,
                "{:<6} {:<13} {:<w$}  {}",
                t.state.as_str(),
                t.kind.as_str(),
                t.name,
                why.join(" | ")
            );
        }
        let c = self.counts();
        let g = |state| c.get(&state).copied().unwrap_or(0);
        let _ = write!(
            s,
            "{} tasks: {} cached, {} to run, {} waiting on upstream",
            g(State::Cached) + g(State::Run) + g(State::Waits),
            g(State::Cached),
            g(State::Run),
            g(State::Waits)
        );
        if g(State::NotNeeded) > 0 {
            let _ = write!(s, " ({} not needed by the targets)", g(State::NotNeeded));
        }
        s.push('\n');
        let todo: Vec<usize> = self
            .items
            .iter()
            .filter(|t| matches!(t.state, State::Run | State::Waits))
            .map(|t| t.task)
            .collect();
        if !todo.is_empty() && !self.expected.is_empty() {
            let _ = writeln!(s, "{}", crate::estimate::summary_line(&self.expected, &todo));
        }
        s
    }
}

/// The key ingredients of task `i` given its inputs' output hashes.
pub(crate) fn ingredients(
    plan: &Plan,
    i: usize,
    fingerprint: &str,
    inputs: &[String],
) -> KeyIngredients {
    let t = &plan.tasks()[i];
    KeyIngredients {
        schema: KEY_SCHEMA,
        kind: t.kind.as_str().to_string(),
        params: t.params.clone(),
        inputs: plan
            .deps(i)
            .iter()
            .zip(inputs)
            .map(|(&d, h)| InputRef { name: plan.tasks()[d].name.clone(), output: h.clone() })
            .collect(),
        fingerprint: fingerprint.to_string(),
        name: t.name.clone(),
        identity: t.identity.clone(),
    }
}

/// The fingerprint of every kind, asked once.
pub(crate) fn fingerprints(runner: &dyn TaskRunner) -> BTreeMap<TaskKind, String> {
    TaskKind::ALL.iter().map(|&k| (k, runner.code_fingerprint(k))).collect()
}

fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 60 {
        format!("{}...", &s[..57])
    } else {
        s
    }
}

fn diff_values(path: &str, old: &Value, new: &Value, out: &mut Vec<Change>) {
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                match (a.get(k), b.get(k)) {
                    (Some(x), Some(y)) => diff_values(&p, x, y, out),
                    (None, Some(y)) => {
                        out.push(Change { what: p, old: "(absent)".into(), new: short(y) })
                    }
                    (Some(x), None) => {
                        out.push(Change { what: p, old: short(x), new: "(absent)".into() })
                    }
                    (None, None) => {}
                }
            }
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                diff_values(&format!("{path}[{i}]"), x, y, out);
            }
        }
        _ if old != new => out.push(Change {
            what: if path.is_empty() { "(all)".into() } else { path.into() },
            old: short(old),
            new: short(new),
        }),
        _ => {}
    }
}

fn hash8(h: &str) -> String {
    h.chars().take(8).collect()
}

/// Reasons a task with ingredients `new` misses, against the slot's last completion `old`.
/// With `inputs_known` false only parameters, code and schema are compared.
pub(crate) fn reasons(
    old: Option<&KeyIngredients>,
    new: &KeyIngredients,
    inputs_known: bool,
) -> Vec<Reason> {
    let Some(old) = old else { return vec![Reason::New] };
    let mut r = Vec::new();
    if old.schema != new.schema {
        r.push(Reason::SchemaChanged(Change {
            what: "schema".into(),
            old: old.schema.to_string(),
            new: new.schema.to_string(),
        }));
    }
    let mut pc = Vec::new();
    diff_values("", &old.params, &new.params, &mut pc);
    if !pc.is_empty() {
        r.push(Reason::ParamsChanged(pc));
    }
    if old.fingerprint != new.fingerprint {
        r.push(Reason::CodeChanged(Change {
            what: format!("{} fingerprint", new.kind),
            old: hash8(&old.fingerprint),
            new: hash8(&new.fingerprint),
        }));
    }
    if inputs_known {
        let mut ic = Vec::new();
        let n = old.inputs.len().max(new.inputs.len());
        for k in 0..n {
            match (old.inputs.get(k), new.inputs.get(k)) {
                (Some(a), Some(b)) if a.output != b.output || a.name != b.name => ic.push(Change {
                    what: b.name.clone(),
                    old: if a.name == b.name {
                        hash8(&a.output)
                    } else {
                        format!("{} {}", a.name, hash8(&a.output))
                    },
                    new: hash8(&b.output),
                }),
                (Some(a), None) => ic.push(Change {
                    what: a.name.clone(),
                    old: hash8(&a.output),
                    new: "(input removed)".into(),
                }),
                (None, Some(b)) => ic.push(Change {
                    what: b.name.clone(),
                    old: "(input added)".into(),
                    new: hash8(&b.output),
                }),
                _ => {}
            }
        }
        if !ic.is_empty() {
            r.push(Reason::InputsChanged(ic));
        }
        if r.is_empty() {
            r.push(Reason::EntryMissing);
        }
    }
    r
}

impl Plan {
    /// Explain what a run of `targets` (all tasks when empty) would do with `cache`.
    pub fn explain(
        &self,
        cache: &Cache,
        runner: &dyn TaskRunner,
        targets: &[String],
    ) -> Result<Explanation> {
        let need = self.needed(targets)?;
        let fps = fingerprints(runner);
        let n = self.tasks().len();
        let mut outputs: Vec<Option<String>> = vec![None; n];
        let mut state = vec![State::NotNeeded; n];
        let mut items = Vec::with_capacity(n);
        for &i in self.order() {
            let t = &self.tasks()[i];
            if !need[i] {
                items.push(TaskStatus {
                    task: i,
                    name: t.name.clone(),
                    kind: t.kind,
                    state: State::NotNeeded,
                    key: None,
                    last_key: None,
                    reasons: vec![],
                });
                continue;
            }
            let fp = &fps[&t.kind];
            let known: Option<Vec<String>> =
                self.deps(i).iter().map(|&d| outputs[d].clone()).collect();
            let slot = cache.slot(&t.name);
            let (task_state, key, why) = match known {
                Some(hashes) => {
                    let ing = ingredients(self, i, fp, &hashes);
                    let key = ing.key();
                    match cache.lookup(&key) {
                        Some(m) => {
                            outputs[i] = Some(m.output_hash);
                            (State::Cached, Some(key), vec![])
                        }
                        None => (
                            State::Run,
                            Some(key),
                            reasons(slot.as_ref().map(|s| &s.ingredients), &ing, true),
                        ),
                    }
                }
                None => {
                    let ing = ingredients(self, i, fp, &[]);
                    let mut why: Vec<Reason> =
                        reasons(slot.as_ref().map(|s| &s.ingredients), &ing, false);
                    // With a change of its own it runs (its key cannot be the last one); without,
                    // it waits to see whether its inputs' outputs change.
                    let task_state = if why.is_empty() { State::Waits } else { State::Run };
                    if why.is_empty() {
                        // Nothing of its own changed: it reruns only if an upstream output does.
                        let up: Vec<String> = self
                            .deps(i)
                            .iter()
                            .filter(|&&d| outputs[d].is_none())
                            .map(|&d| self.tasks()[d].name.clone())
                            .collect();
                        why.push(Reason::UpstreamRuns(up));
                    }
                    (task_state, None, why)
                }
            };
            state[i] = task_state;
            let last_key = if task_state == State::Waits { slot.map(|s| s.key) } else { None };
            items.push(TaskStatus {
                task: i,
                name: t.name.clone(),
                kind: t.kind,
                state: task_state,
                key,
                last_key,
                reasons: why,
            });
        }
        Ok(Explanation { items, expected: crate::estimate::expected_times(self, cache) })
    }

    /// Graphviz of the plan (restricted to `targets` when non-empty), coloured by kind, or by
    /// state when an explanation is given.
    pub fn dot(&self, explanation: Option<&Explanation>, targets: &[String]) -> Result<String> {
        let need = self.needed(targets)?;
        let mut s = String::from("digraph jamflow {\n  rankdir=LR;\n  node [shape=box, style=filled, fontname=\"monospace\", fontsize=10];\n");
        let states: BTreeMap<usize, State> = explanation
            .map(|e| e.items.iter().map(|t| (t.task, t.state)).collect())
            .unwrap_or_default();
        for (i, t) in self.tasks().iter().enumerate() {
            if !need[i] {
                continue;
            }
            let color = match states.get(&i) {
                Some(State::Cached) => "#d9d9d9",
                Some(State::Run) => "#fdae61",
                Some(State::Waits) => "#fee08b",
                _ => match t.kind {
                    TaskKind::Jam | TaskKind::Relax => "#abd9e9",
                    TaskKind::PhiJ => "#74add1",
                    TaskKind::Analyze | TaskKind::AnalyzeShear => "#a6d96a",
                    TaskKind::Shear => "#f4a582",
                    TaskKind::Aggregate => "#e0e0e0",
                    TaskKind::Figure | TaskKind::Tables | TaskKind::Report => "#ffffbf",
                },
            };
            let label = t.name.replace('\\', "\\\\").replace('"', "\\\"");
            let _ = writeln!(s, "  n{i} [label=\"{label}\", fillcolor=\"{color}\"];");
        }
        for (i, _) in need.iter().enumerate().filter(|(_, &n)| n) {
            for &d in self.deps(i) {
                let _ = writeln!(s, "  n{d} -> n{i};");
            }
        }
        s.push_str("}\n");
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn parameter_diffs_name_the_path_and_both_values() {
        let mut out = Vec::new();
        diff_values(
            "",
            &json!({"a": {"b": 1.5, "c": [1, 2]}, "d": 1}),
            &json!({"a": {"b": 2.5, "c": [1, 3]}, "e": true}),
            &mut out,
        );
        let got: Vec<String> =
            out.iter().map(|c| format!("{} {} {}", c.what, c.old, c.new)).collect();
        assert_eq!(got, vec!["a.b 1.5 2.5", "a.c[1] 2 3", "d 1 (absent)", "e (absent) true"]);
    }
}
