//! Expected run times of a plan's tasks, from the times recorded in the cache's slots: for
//! the progress bar's ETA and for `jamflow plan`'s estimate of the work left, which matters
//! for a study that runs for days in pieces (`--stop-after`).
//!
//! A task's expected time (task-seconds, the wall time of its last run, which is its CPU time
//! for a one-thread task on an idle core) is, in order of preference:
//! 1. [`Basis::Slot`]: its own slot's last run (the same name, possibly other parameters or
//!    code);
//! 2. [`Basis::Like`]: the mean over recorded tasks of the same *class*, the name with its
//!    `seed<digits>` component replaced (the other seeds of the same kind, shape, size, cell
//!    and step);
//! 3. [`Basis::Size`]: the mean over recorded tasks of the same kind and size (the name's
//!    `N<digits>` component: other shapes, cells or steps of the same N; the cost per
//!    iteration differs between shapes by a factor of 2-4, see BENCHMARKS.md);
//! 4. [`Basis::Kind`]: the mean over recorded tasks of the same kind (which mixes sizes, so it
//!    can be far off);
//! 5. [`Basis::Unknown`]: nothing recorded.

use std::collections::BTreeMap;

use crate::cache::Cache;
use crate::plan::Plan;
use crate::task::TaskKind;

/// Where an expected time comes from (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Basis {
    /// The task's own slot.
    Slot,
    /// Recorded tasks of the same class (other seeds).
    Like,
    /// Recorded tasks of the same kind and size.
    Size,
    /// Recorded tasks of the same kind.
    Kind,
    /// Nothing recorded.
    Unknown,
}

/// A task's expected run time, seconds, and its basis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expected {
    /// Task-seconds (`None` for [`Basis::Unknown`]).
    pub seconds: Option<f64>,
    /// Where it comes from.
    pub basis: Basis,
}

/// The class of a task name: path components `seed<digits>` become `seed*`.
pub fn class_of(name: &str) -> String {
    name.split('/')
        .map(|c| match c.strip_prefix("seed") {
            Some(d) if !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()) => "seed*",
            _ => c,
        })
        .collect::<Vec<_>>()
        .join("/")
}

/// The size component of a task name (`N1600`), if any.
pub fn size_of(name: &str) -> Option<&str> {
    name.split('/').find(|c| c.strip_prefix('N').is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit())))
}

/// Expected times of every task of `plan` (plan task order) from `cache`'s slot records.
pub fn expected_times(plan: &Plan, cache: &Cache) -> Vec<Expected> {
    let own: Vec<Option<f64>> = plan.tasks().iter().map(|t| cache.slot(&t.name).map(|r| r.seconds)).collect();
    let mut by_class: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    let mut by_kind: BTreeMap<TaskKind, (f64, usize)> = BTreeMap::new();
    let mut by_size: BTreeMap<(TaskKind, String), (f64, usize)> = BTreeMap::new();
    for (t, s) in plan.tasks().iter().zip(&own) {
        if let Some(s) = s {
            if let Some(n) = size_of(&t.name) {
                let z = by_size.entry((t.kind, n.to_string())).or_insert((0.0, 0));
                z.0 += s;
                z.1 += 1;
            }
            let c = by_class.entry(class_of(&t.name)).or_insert((0.0, 0));
            c.0 += s;
            c.1 += 1;
            let k = by_kind.entry(t.kind).or_insert((0.0, 0));
            k.0 += s;
            k.1 += 1;
        }
    }
    let mean = |x: &(f64, usize)| x.0 / x.1 as f64;
    plan.tasks()
        .iter()
        .zip(&own)
        .map(|(t, s)| match s {
            Some(s) => Expected { seconds: Some(*s), basis: Basis::Slot },
            None => {
                if let Some(c) = by_class.get(&class_of(&t.name)) {
                    Expected { seconds: Some(mean(c)), basis: Basis::Like }
                } else if let Some(z) = size_of(&t.name).and_then(|n| by_size.get(&(t.kind, n.to_string()))) {
                    Expected { seconds: Some(mean(z)), basis: Basis::Size }
                } else if let Some(k) = by_kind.get(&t.kind) {
                    Expected { seconds: Some(mean(k)), basis: Basis::Kind }
                } else {
                    Expected { seconds: None, basis: Basis::Unknown }
                }
            }
        })
        .collect()
}

/// The line `jamflow plan` prints for the tasks to run (indices `todo`): their expected total
/// and how it was estimated.
pub fn summary_line(expected: &[Expected], todo: &[usize]) -> String {
    let mut total = 0.0;
    let mut count: BTreeMap<Basis, usize> = BTreeMap::new();
    for &i in todo {
        let e = expected[i];
        total += e.seconds.unwrap_or(0.0);
        *count.entry(e.basis).or_insert(0) += 1;
    }
    let g = |b| count.get(&b).copied().unwrap_or(0);
    format!(
        "expected work to run: {} task-seconds ({:.1} task-hours), from recorded times: {} by their own slot, {} by like tasks of other seeds, {} by tasks of the same kind and N, {} by their kind's mean (mixes sizes), {} unknown",
        total.round(),
        total / 3600.0,
        g(Basis::Slot),
        g(Basis::Like),
        g(Basis::Size),
        g(Basis::Kind),
        g(Basis::Unknown)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_drop_only_the_seed() {
        assert_eq!(class_of("relax/tetrahedron/N1600/seed12/fixed/step3"), "relax/tetrahedron/N1600/seed*/fixed/step3");
        assert_eq!(class_of("figure/fig2b"), "figure/fig2b");
        assert_eq!(class_of("jam/x/seedling/seed"), "jam/x/seedling/seed");
        assert_eq!(size_of("relax/cube/N1600/seed1/fixed/step3"), Some("N1600"));
        assert_eq!(size_of("figure/fig2b"), None);
        assert_eq!(size_of("jam/Nx/N/seed1"), None);
    }

    #[test]
    fn summary_counts_each_basis() {
        let e = [
            Expected { seconds: Some(10.0), basis: Basis::Slot },
            Expected { seconds: Some(20.0), basis: Basis::Like },
            Expected { seconds: Some(0.0), basis: Basis::Size },
            Expected { seconds: Some(3600.0), basis: Basis::Kind },
            Expected { seconds: None, basis: Basis::Unknown },
        ];
        let s = summary_line(&e, &[0, 1, 2, 3, 4]);
        assert!(s.starts_with("expected work to run: 3630 task-seconds (1.0 task-hours)"), "{s}");
        assert!(s.contains("1 by their own slot, 1 by like tasks of other seeds, 1 by tasks of the same kind and N, 1 by their kind's mean (mixes sizes), 1 unknown"), "{s}");
    }
}
