//! Integration tests of the overlap kernel (`geom::overlap`): finite differences, closed forms,
//! Monte Carlo, symmetries and invariances, robustness, and a cross-check against parry.

mod common;
mod closed_forms;
mod fd;
mod parry_check;
mod properties;
mod robustness;
mod timing;
