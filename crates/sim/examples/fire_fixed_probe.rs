//! Reproduce the FIRE fixed-shape jam from φ_0 = 0.001 through `sim::compare` (as in
//! docs/methods.md): `cargo run --release -p sim --example fire_fixed_probe -- N SEED CAP`.

use geom::ShapeKind;
use packing::CellMode;
use sim::compare::{compare, Caps, CompareSpec, MethodId};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    let seed: u64 = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let cap: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(5000);
    let spec = CompareSpec {
        shape: ShapeKind::Tetrahedron,
        n,
        seed,
        mode: CellMode::FixedShape,
        pressures: vec![1e-3],
        methods: vec![MethodId::Fire],
        jam: true,
        chain: false,
        common: false,
        caps: Caps { jam_iterations: cap, jam_evaluations: 2 * cap, relax_iterations: cap, relax_evaluations: 2 * cap },
        ..CompareSpec::default()
    };
    for r in compare(&spec, |_| {}).unwrap() {
        println!("{} {:?} status {:?} it {} ev {} phi {:.4} error {:?}", r.method, r.scenario, r.status, r.iterations, r.evaluations, r.phi, r.error);
    }
}
