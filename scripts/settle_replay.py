#!/usr/bin/env python3
"""Replay ladder stop rules on traces of `crates/sim/examples/protocol_trace.rs`.

    protocol_trace tetrahedron 400 1 variable > t400.txt      # one row every 10 iterations
    scripts/settle_replay.py t400.txt [more traces]

For each rule (window W, |dphi| per window, |d<delta>|/<delta> per window, guard on the force
and torque residuals, balance on the pressure and stress residuals) it prints, per rung of each
trace, the iteration where the rule would stop the same trajectory against the residual rule's
last iteration, and the error of phi and <delta> left there; then the fraction of rung
iterations kept. BENCHMARKS.md, "settled rungs", quotes its output.
"""
import sys

RULES = [  # (W, dphi, ddelta_rel, guard, balance)
    (100, 1e-5, 1e-3, 1.0, 1e-3),
    (200, 1e-5, 1e-3, 1.0, 1e-3),
    (500, 1e-5, 1e-3, 1.0, 1e-3),
    (200, 1e-5, 1e-3, 0.1, 1e-3),
    (200, 1e-5, 1e-3, 1e-2, 1e-3),
]


def load(path):
    """Rows per stage: stage 0 fixed-shape, 1 the jam, k + 1 rung k."""
    stages = {}
    for line in open(path):
        f = line.split()
        if len(f) < 13:
            continue
        row = dict(it=int(f[1]), phi=float(f[2]), z=float(f[6]), delta=float(f[8]),
                   force=float(f[9]), torque=float(f[10]), pressure=float(f[11]), stress=float(f[12]))
        stages.setdefault(int(f[0]), []).append(row)
    return stages


def stop(rows, w, dphi, ddelta, guard, balance):
    """The first traced row where the rule holds, else the last row."""
    by_it = {r["it"]: r for r in rows}
    for r in rows:
        t = r["it"]
        a = by_it.get(t - w)
        if t < 2 * w or t % w or a is None:
            continue
        still = abs(r["phi"] - a["phi"]) <= dphi and abs(r["delta"] - a["delta"]) <= ddelta * r["delta"]
        if still and max(r["force"], r["torque"]) <= guard and max(r["pressure"], r["stress"]) <= balance:
            return r
    return rows[-1]


def main(paths):
    for rule in RULES:
        kept = total = 0
        lines = []
        for path in paths:
            for stage, rows in sorted(load(path).items()):
                if stage < 2:
                    continue
                last, r = rows[-1], stop(rows, *rule)
                kept += r["it"]
                total += last["it"]
                lines.append(f"  {path} rung {stage - 1}: {r['it']}/{last['it']} "
                             f"dphi={r['phi'] - last['phi']:.1e} ddelta={r['delta'] - last['delta']:.1e}")
        print(f"W={rule[0]} dphi={rule[1]:g} ddelta={rule[2]:g} guard={rule[3]:g} balance={rule[4]:g}: "
              f"{kept}/{total} = {kept / max(total, 1):.2f}")
        print("\n".join(lines))


if __name__ == "__main__":
    main(sys.argv[1:])
