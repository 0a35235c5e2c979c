//! The JSON records the engine's task kinds share (`state.json`, `shear.json`): the minimizer's
//! report without its times, residuals, the relaxed state's summary and the trace. Part of the
//! fingerprint of every engine kind (build.rs).
//!
//! Units: Y = 1, V_p = 1, lengths V_p^(1/3), stresses in Y, compression positive.

use nalgebra::Matrix3;
use serde_json::{json, Value};

use sim::minimize::{Report, Residuals};
use sim::protocol::Summary;

pub fn mat(m: &Matrix3<f64>) -> Value {
    json!((0..3).map(|r| (0..3).map(|c| m[(r, c)]).collect::<Vec<f64>>()).collect::<Vec<_>>())
}

pub fn residuals(r: &Residuals) -> Value {
    json!({ "gradient": r.gradient, "force": r.force, "torque": r.torque, "pressure": r.pressure, "stress": r.stress })
}

/// The minimizer's report without its times (they are not reproducible).
pub fn report(r: &Report) -> Value {
    json!({
        "method": r.method,
        "status": r.status.as_str(),
        "iterations": r.iterations,
        "evaluations": r.evaluations,
        "restarts": r.restarts,
        "rebases": r.rebases,
        "value": r.value,
        "residuals": residuals(&r.residuals),
    })
}

pub fn worst(r: &Residuals) -> f64 {
    [r.gradient, r.force, r.torque, r.pressure, r.stress].iter().flatten().fold(0.0f64, |m, v| m.max(*v))
}

pub fn summary(s: &Summary) -> Value {
    json!({
        "phi": s.phi, "volume": s.volume, "p_ext": s.p_ext, "p_int": s.p_int,
        "p_int_over_p_ext": s.p_int / s.p_ext, "stress_sym": mat(&s.stress_sym),
        "stress_antisym_norm": s.stress_antisym_norm, "tau_max": s.tau_max, "energy": s.energy,
        "enthalpy": s.enthalpy, "n_contacts": s.n_contacts, "z": s.z, "mean_depth": s.mean_depth,
    })
}
