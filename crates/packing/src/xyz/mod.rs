//! The packing file: extended XYZ text, as ASE and OVITO read it (strings in and out; the
//! binary does the file I/O). The full specification, with an example, is
//! `docs/packing-format.md`; in short:
//!
//! ```text
//! 2
//! Lattice="h11 h21 h31 h12 h22 h32 h13 h23 h33" Properties=species:S:1:pos:R:3:orientation:R:4:frac:R:3 pbc="T T T" metric="g11 g12 g13 g22 g23 g33" shape=octahedral s=0.5 Y=1 V_p=1 p_ext=0.0001 cell_mode=variable seed=7 code_version=0.1.0
//! X x y z qx qy qz qw s1 s2 s3
//! X x y z qx qy qz qw s1 s2 s3
//! ```
//!
//! - Line 1: the number of grains N (at most [`crate::MAX_GRAINS`]).
//! - Line 2: `key=value` pairs (values with blanks in double quotes). `Lattice` lists the three
//!   lattice vectors of the symmetric cell matrix h~ = g^(1/2) (columns of h~), each vector's
//!   components consecutively. `metric` holds the six independent entries of g (upper
//!   triangle, row by row); it is the exact state and, when present, the cell is rebuilt from
//!   it (and `Lattice` must agree with it). Reserved keys: see [`RESERVED_KEYS`]. Every other
//!   key is a free extra ([`crate::Meta::extras`]).
//! - N grain lines: species (always `X` on writing, ASE's dummy element; ignored on reading),
//!   the lab-frame centroid r = h~ s (length unit V_p^(1/3)), the orientation quaternion
//!   body -> lab in OVITO's order (x y z w), and the fractional coordinates s.
//!
//! **Why `frac` and `metric`.** Floats are printed in Rust's shortest round-trip form, so every
//! printed number reads back to the same bits. But s recomputed as h~^-1 (h~ s) is not in
//! general bit-identical to s, nor is sqrt(h~^T h~) to h~; so the exact state (s and g) is
//! stored as well, and the reader prefers it. Writing, reading and writing again gives the same
//! bytes, and the packing read back equals the one written, bit for bit. `pos` and `Lattice`
//! are there for ASE, OVITO and people; the reader checks that they agree with `frac` and
//! `metric` within [`ReadTolerances`].
//!
//! **Files from elsewhere.** A file without `frac` takes s = h^-1 r; one without `metric`
//! takes g = h^T h from `Lattice`. If that lattice h is not symmetric, the lab frame of the
//! file is rotated with respect to ours (h = R h~, R a rotation), and positions and
//! orientations are rotated by R^T into the frame of h~. Columns may come in any order
//! `Properties` lists (at most [`MAX_COLUMNS`] in all); unknown columns are skipped.
//! Missing `Y` and `V_p` default to 1, `p_ext` to 0, `cell_mode` to `variable`, `seed` to 0,
//! `code_version` to `unknown`; `shape` is required. `V_p` must be 1 (every shape has unit
//! volume; [`ReadTolerances::grain_volume`]).

mod read;
mod write;

pub use read::{from_xyz, from_xyz_with, ReadTolerances, XyzError, XyzErrorKind, MAX_COLUMNS};
pub use write::{format_f64, to_xyz, XyzWriteError};

/// Keys of the comment line with a meaning in this format; they cannot be extras.
pub const RESERVED_KEYS: [&str; 12] = [
    "Lattice",
    "Properties",
    "pbc",
    "metric",
    "shape",
    "s",
    "Y",
    "V_p",
    "p_ext",
    "cell_mode",
    "seed",
    "code_version",
];

/// Whether `key` is reserved (`Lattice` and `Properties` case-insensitively, as in ASE).
pub fn is_reserved(key: &str) -> bool {
    key.eq_ignore_ascii_case("lattice")
        || key.eq_ignore_ascii_case("properties")
        || RESERVED_KEYS.contains(&key)
}

/// Whether `key` is a valid extra key: non-empty, `[A-Za-z0-9_.-]` only, not reserved.
pub fn is_valid_extra_key(key: &str) -> bool {
    !key.is_empty()
        && key.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-'))
        && !is_reserved(key)
}

/// The file name of a shape kind: `tetrahedron`, `cube`, `octahedral`, `sphere`.
pub fn shape_name(kind: &geom::ShapeKind) -> &'static str {
    match kind {
        geom::ShapeKind::Tetrahedron => "tetrahedron",
        geom::ShapeKind::Cube => "cube",
        geom::ShapeKind::Octahedral { .. } => "octahedral",
        geom::ShapeKind::Sphere => "sphere",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{random_packing, random_rotation, sheared};
    use crate::{CellMode, Packing};
    use geom::ShapeKind;
    use nalgebra::{UnitQuaternion, Vector3};
    use rand::SeedableRng;

    fn sample() -> Packing {
        let mut p = random_packing(ShapeKind::Octahedral { s: 0.5 }, 7, sheared(3.3, 0.8), 3);
        p.meta.p_ext = 1e-4;
        p.meta.cell_mode = CellMode::FixedShape;
        p.meta.seed = 1234567890123;
        p.meta.code_version = "0.1.0".into();
        p.meta.extras.insert("protocol".into(), "jam then relax".into());
        p.meta.extras.insert("note".into(), "x".into());
        // Awkward numbers: tiny, negative zero, large.
        p.s[0] = Vector3::new(1e-300, -0.0, 12345.678901234567);
        p.s[1] = Vector3::new(-3.5e-7, 0.1 + 0.2, 1.0 / 3.0);
        p
    }

    fn bits_equal(a: &Packing, b: &Packing) {
        assert_eq!(a.shape.kind, b.shape.kind);
        assert_eq!((a.y.to_bits(), a.vp.to_bits()), (b.y.to_bits(), b.vp.to_bits()));
        assert!(a.cell.metric().iter().zip(b.cell.metric().iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert!(a.cell.h().iter().zip(b.cell.h().iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
        for (x, y) in a.s.iter().zip(&b.s) {
            assert!(x.iter().zip(y.iter()).all(|(u, v)| u.to_bits() == v.to_bits()), "{x} vs {y}");
        }
        for (x, y) in a.q.iter().zip(&b.q) {
            assert!(x.coords.iter().zip(y.coords.iter()).all(|(u, v)| u.to_bits() == v.to_bits()));
        }
        assert_eq!(a.meta, b.meta);
    }

    #[test]
    fn write_read_write_is_byte_identical_and_the_packing_bit_exact() {
        for p in [sample(), random_packing(ShapeKind::Sphere, 5, sheared(2.0, 1.5), 9), random_packing(ShapeKind::Tetrahedron, 3, sheared(1.7, -0.3), 10)] {
            let text = to_xyz(&p).unwrap();
            let back = from_xyz(&text).unwrap();
            bits_equal(&p, &back);
            assert_eq!(to_xyz(&back).unwrap(), text);
        }
    }

    #[test]
    fn floats_print_to_round_trip() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mut xs = vec![0.0, -0.0, 1e-4, 9.999999999999999e-5, 1e15, f64::MIN_POSITIVE, 5e-324, f64::MAX, -1.0 / 3.0];
        xs.extend((0..2000).map(|_| f64::from_bits(rand::RngExt::random::<u64>(&mut rng))).filter(|x| x.is_finite()));
        for x in xs {
            let t = format_f64(x);
            assert_eq!(t.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{x:e} printed as {t}");
            assert!(t.len() <= 24, "{t}");
        }
    }

    #[test]
    fn layout_of_the_written_file() {
        let p = sample();
        let text = to_xyz(&p).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2 + p.n());
        assert_eq!(lines[0], "7");
        let h = p.cell.h();
        let lattice = format!(
            "Lattice=\"{} {} {} ",
            format_f64(h[(0, 0)]),
            format_f64(h[(1, 0)]),
            format_f64(h[(2, 0)])
        );
        assert!(lines[1].starts_with(&lattice), "{}", lines[1]);
        for key in ["Properties=species:S:1:pos:R:3:orientation:R:4:frac:R:3", "shape=octahedral", " s=0.5 ", "Y=1", "V_p=1", "p_ext=0.0001", "cell_mode=fixed-shape", "seed=1234567890123", "code_version=0.1.0", "protocol=\"jam then relax\"", "pbc=\"T T T\""] {
            assert!(lines[1].contains(key), "missing {key} in {}", lines[1]);
        }
        // Grain line: species, r = h~ s, quaternion x y z w, s.
        let t: Vec<&str> = lines[3].split_whitespace().collect();
        assert_eq!(t.len(), 11);
        assert_eq!(t[0], "X");
        let r = p.cell.to_cartesian(&p.s[1]);
        assert_eq!(t[1].parse::<f64>().unwrap(), r.x);
        let q = p.q[1];
        assert_eq!(t[4].parse::<f64>().unwrap(), q.i);
        assert_eq!(t[7].parse::<f64>().unwrap(), q.w);
        assert_eq!(t[10].parse::<f64>().unwrap(), p.s[1].z);
    }

    /// Replace line `k` (1-based) of `text` by `f(line)`.
    fn edit(text: &str, k: usize, f: impl Fn(&str) -> String) -> String {
        text.lines().enumerate().map(|(i, l)| if i + 1 == k { f(l) } else { l.to_string() } + "\n").collect()
    }

    fn kind_at(text: &str) -> (usize, XyzErrorKind) {
        let e = from_xyz(text).unwrap_err();
        (e.line, e.kind)
    }

    #[test]
    fn malformed_files_name_the_line_and_what_was_expected() {
        let good = to_xyz(&sample()).unwrap();
        type Case = (String, usize, fn(&XyzErrorKind) -> bool);
        let cases: Vec<Case> = vec![
            (String::new(), 1, |k| matches!(k, XyzErrorKind::UnexpectedEof { .. })),
            (edit(&good, 1, |_| "seven".into()), 1, |k| matches!(k, XyzErrorKind::BadCount { .. })),
            (edit(&good, 1, |_| "8".into()), 10, |k| matches!(k, XyzErrorKind::CountMismatch { declared: 8, found: 7 })),
            (edit(&good, 1, |_| "6".into()), 9, |k| matches!(k, XyzErrorKind::CountMismatch { declared: 6, found: 7 })),
            (edit(&good, 2, |l| l.replace("Lattice=", "Lattic=")), 2, |k| matches!(k, XyzErrorKind::MissingKey("Lattice"))),
            (edit(&good, 2, |l| l.replace("shape=octahedral", "shape=dodecahedron")), 2, |k| matches!(k, XyzErrorKind::UnknownShape(_))),
            (edit(&good, 2, |l| l.replace(" s=0.5 ", " s=1.5 ")), 2, |k| matches!(k, XyzErrorKind::Shape(_))),
            (edit(&good, 2, |l| l.replace(" s=0.5 ", " ")), 2, |k| matches!(k, XyzErrorKind::MissingKey("s"))),
            (edit(&good, 2, |l| l.replace("Y=1", "Y=one")), 2, |k| matches!(k, XyzErrorKind::BadValue { .. })),
            // Shapes have unit volume: V_p = 2 would double φ.
            (edit(&good, 2, |l| l.replace("V_p=1", "V_p=2")), 2, |k| matches!(k, XyzErrorKind::BadValue { key, .. } if key == "V_p")),
            (edit(&good, 2, |l| l.replace("V_p=1", "V_p=0.999")), 2, |k| matches!(k, XyzErrorKind::BadValue { key, .. } if key == "V_p")),
            (edit(&good, 2, |l| l.replace("cell_mode=fixed-shape", "cell_mode=wobbly")), 2, |k| matches!(k, XyzErrorKind::BadValue { .. })),
            (edit(&good, 2, |l| l.replace("pbc=\"T T T\"", "pbc=\"T T F\"")), 2, |k| matches!(k, XyzErrorKind::BadValue { .. })),
            (edit(&good, 2, |l| l.replace("orientation:R:4", "orientation:R:3")), 2, |k| matches!(k, XyzErrorKind::Properties(_))),
            // Column counts that overflow or would size huge buffers (MAX_COLUMNS).
            (edit(&good, 2, |l| l.replace("species:S:1", "species:S:18446744073709551615")), 2, |k| matches!(k, XyzErrorKind::Properties(_))),
            (edit(&good, 2, |l| l.replace(":frac:R:3", ":frac:R:3:junk:R:18446744073709551615")), 2, |k| matches!(k, XyzErrorKind::Properties(_))),
            (edit(&good, 2, |l| l.replace(":frac:R:3", ":frac:R:3:junk:R:100000000000")), 2, |k| matches!(k, XyzErrorKind::Properties(_))),
            (edit(&good, 2, |l| l.replace(":frac:R:3", ":frac:R:3:a:R:600:b:R:600")), 2, |k| matches!(k, XyzErrorKind::Properties(_))),
            // N beyond MAX_GRAINS, or beyond usize; N = MAX_GRAINS is only a count mismatch.
            (edit(&good, 1, |_| "18446744073709551615".into()), 1, |k| matches!(k, XyzErrorKind::TooManyGrains { declared: usize::MAX, .. })),
            (edit(&good, 1, |_| "100000000000".into()), 1, |k| matches!(k, XyzErrorKind::TooManyGrains { declared: 100000000000, max: crate::MAX_GRAINS })),
            (edit(&good, 1, |_| (crate::MAX_GRAINS + 1).to_string()), 1, |k| matches!(k, XyzErrorKind::TooManyGrains { .. })),
            (edit(&good, 1, |_| "184467440737095516150".into()), 1, |k| matches!(k, XyzErrorKind::BadCount { .. })),
            (edit(&good, 1, |_| crate::MAX_GRAINS.to_string()), 10, |k| matches!(k, XyzErrorKind::CountMismatch { declared: crate::MAX_GRAINS, found: 7 })),
            (edit(&good, 2, |l| l.replace("Lattice=\"", "Lattice=\"1 ")), 2, |k| matches!(k, XyzErrorKind::BadValue { .. })),
            (edit(&good, 2, |l| format!("{l} seed=3")), 2, |k| matches!(k, XyzErrorKind::DuplicateKey(_))),
            (edit(&good, 2, |l| format!("{l} note=\"open")), 2, |k| matches!(k, XyzErrorKind::Syntax(_))),
            (edit(&good, 5, |l| l.rsplit_once(' ').unwrap().0.to_string()), 5, |k| matches!(k, XyzErrorKind::ColumnCount { expected: 11, found: 10, .. })),
            (edit(&good, 6, |l| l.replacen(' ', " 1.2.3 ", 1).rsplit_once(' ').unwrap().0.to_string()), 6, |k| matches!(k, XyzErrorKind::BadFloat { column: 2, .. })),
            (edit(&good, 4, |l| l.replacen("X ", "X NaN ", 1).rsplit_once(' ').unwrap().0.to_string()), 4, |k| matches!(k, XyzErrorKind::BadFloat { .. })),
            (edit(&good, 7, |l| {
                let mut t: Vec<String> = l.split_whitespace().map(String::from).collect();
                t[7] = "0.5".into(); t[4] = "0.9".into(); t[5] = "0.9".into(); t[6] = "0.9".into();
                t.join(" ")
            }), 7, |k| matches!(k, XyzErrorKind::NonUnitQuaternion { .. })),
            (edit(&good, 8, |l| {
                let mut t: Vec<String> = l.split_whitespace().map(String::from).collect();
                t[1] = format!("{}", t[1].parse::<f64>().unwrap() + 0.01);
                t.join(" ")
            }), 8, |k| matches!(k, XyzErrorKind::PosFracMismatch { .. })),
        ];
        for (i, (text, line, ok)) in cases.iter().enumerate() {
            let (l, k) = kind_at(text);
            assert!(ok(&k) && l == *line, "case {i}: got line {l}: {k}");
            let msg = from_xyz(text).unwrap_err().to_string();
            assert!(msg.starts_with(&format!("line {line}: ")), "{msg}");
        }
    }

    #[test]
    fn coordinates_beyond_the_pair_search_are_located_errors() {
        let limit = cell::PairSearchConfig::default().max_abs_fractional;
        // Positions without `frac` (s = h~^-1 r): x = 1e10 in a cell of edge ~2.8.
        let p = random_packing(ShapeKind::Tetrahedron, 6, sheared(2.8, 0.5), 17);
        let text = foreign_file(&p, &UnitQuaternion::identity());
        let far = edit(&text, 5, |l| {
            let mut t: Vec<String> = l.split_whitespace().map(String::from).collect();
            t[6] = "1e10".into();
            t.join(" ")
        });
        let (line, k) = kind_at(&far);
        assert!(line == 5 && matches!(k, XyzErrorKind::CoordinateRange { axis: 1, value, limit: l } if value > 1e9 && l == limit), "{line}: {k}");
        // `frac` and `pos` that agree but lie 2e6 cell lengths out, along s3.
        let good = to_xyz(&sample()).unwrap();
        let mut q = sample();
        q.s[4].z = -2e6;
        let out = edit(&good, 7, |_| to_xyz(&q).unwrap().lines().nth(6).unwrap().to_string());
        let (line, k) = kind_at(&out);
        assert!(line == 7 && matches!(k, XyzErrorKind::CoordinateRange { axis: 3, value: -2e6, .. }), "{line}: {k}");
        assert!(from_xyz(&out).unwrap_err().to_string().starts_with("line 7: fractional coordinate s3 = -2e6 is out of range: expected |s3| <= 1e6"));
        // Exactly at the limit is still read.
        q.s[4].z = limit;
        assert_eq!(from_xyz(&to_xyz(&q).unwrap()).unwrap().s[4].z, limit);
    }

    #[test]
    fn cells_too_small_for_the_pair_search_are_located_errors() {
        // Cuboctahedra (2 R_c = 1.50) in a cubic cell of edge 0.02: (2 * 76 + 1)^3 = 3.6e6 images
        // per grain, beyond the pair search's limit of 1e6. Edge 0.05 (63^3) is still searchable.
        let good = to_xyz(&sample()).unwrap();
        let cubic = |a: f64| {
            edit(&good, 2, move |l| {
                let set = |l: &str, key: &str, v: String| {
                    let i = l.find(key).unwrap() + key.len();
                    let j = i + l[i..].find('"').unwrap();
                    format!("{}{v}{}", &l[..i], &l[j..])
                };
                let l = set(l, "Lattice=\"", format!("{a} 0 0 0 {a} 0 0 0 {a}"));
                set(&l, "metric=\"", format!("{0} 0 0 {0} 0 {0}", a * a))
            })
        };
        let (line, k) = kind_at(&cubic(0.02));
        assert!(line == 2 && matches!(&k, XyzErrorKind::Cell(m) if m.contains("periodic images") && m.contains("circumradius")), "{line}: {k}");
        // Edge 0.05 passes the cell check (and then fails on the first grain: pos and frac).
        assert!(matches!(kind_at(&cubic(0.05)), (3, XyzErrorKind::PosFracMismatch { .. })));
    }

    #[test]
    fn the_example_packings_still_read() {
        for text in [
            include_str!("../../../../examples/packings/cubes-8-sheared.xyz"),
            include_str!("../../../../examples/packings/cubes-8-thin.xyz"),
            include_str!("../../../../examples/packings/cuboctahedra-27.xyz"),
            include_str!("../../../../examples/packings/spheres-64.xyz"),
            include_str!("../../../../examples/packings/tetrahedra-27-triclinic.xyz"),
        ] {
            let p = from_xyz(text).unwrap();
            assert_eq!(to_xyz(&p).unwrap(), text);
        }
    }

    #[test]
    fn v_p_within_the_tolerance_is_read_as_one() {
        let good = to_xyz(&sample()).unwrap();
        for v in ["1.0000004", "0.9999996", "1.0", "1e0"] {
            let p = from_xyz(&edit(&good, 2, |l| l.replace("V_p=1", &format!("V_p={v}")))).unwrap();
            assert_eq!(p.vp.to_bits(), 1f64.to_bits(), "{v}");
        }
        let msg = from_xyz(&edit(&good, 2, |l| l.replace("V_p=1", "V_p=2"))).unwrap_err().to_string();
        assert!(msg.starts_with("line 2: key V_p: expected 1 (every shape has unit volume") && msg.ends_with("found \"2\""), "{msg}");
    }

    #[test]
    fn column_counts_up_to_the_cap_are_read() {
        // 11 columns of ours plus unknown ones up to MAX_COLUMNS in all: skipped, as before.
        let good = to_xyz(&sample()).unwrap();
        let extra = MAX_COLUMNS - 11;
        let text: String = good
            .lines()
            .enumerate()
            .map(|(i, l)| match i {
                0 => l.to_string(),
                1 => l.replace(":frac:R:3", &format!(":frac:R:3:junk:R:{extra}")),
                _ => format!("{l}{}", " 0".repeat(extra)),
            } + "\n")
            .collect();
        bits_equal(&sample(), &from_xyz(&text).unwrap());
        let over = edit(&text, 2, |l| l.replace(&format!("junk:R:{extra}"), &format!("junk:R:{}", extra + 1)));
        let (line, k) = kind_at(&over);
        assert!(line == 2 && matches!(&k, XyzErrorKind::Properties(m) if m.contains("1000")), "{line}: {k}");
    }

    #[test]
    fn singular_or_non_spd_cells_are_rejected() {
        let good = to_xyz(&sample()).unwrap();
        // A metric with a negative eigenvalue, and a lattice with two equal vectors.
        let bad_metric = edit(&good, 2, |l| {
            let a = l.find("metric=\"").unwrap() + 8;
            let b = a + l[a..].find('"').unwrap();
            format!("{}1 2 0 1 0 1{}", &l[..a], &l[b..])
        });
        assert!(matches!(kind_at(&bad_metric), (2, XyzErrorKind::Cell(_))), "{:?}", kind_at(&bad_metric));
        let no_metric = |l: &str| {
            let a = l.find(" metric=\"").unwrap();
            let b = a + 9 + l[a + 9..].find('"').unwrap() + 1;
            format!("{}{}", &l[..a], &l[b..])
        };
        let singular = edit(&good, 2, |l| {
            let l = no_metric(l);
            let a = l.find("Lattice=\"").unwrap() + 9;
            let b = a + l[a..].find('"').unwrap();
            format!("{}1 0 0 1 0 0 0 0 1{}", &l[..a], &l[b..])
        });
        assert!(matches!(kind_at(&singular), (2, XyzErrorKind::Cell(_))), "{:?}", kind_at(&singular));
        // Lattice edited without the metric: they disagree.
        let edited = edit(&good, 2, |l| {
            let a = l.find("Lattice=\"").unwrap() + 9;
            let b = a + l[a..].find(' ').unwrap();
            let x: f64 = l[a..b].parse().unwrap();
            format!("{}{}{}", &l[..a], x * 1.1, &l[b..])
        });
        assert!(matches!(kind_at(&edited), (2, XyzErrorKind::LatticeMetricMismatch { .. })), "{:?}", kind_at(&edited));
    }

    #[test]
    fn slightly_non_unit_quaternions_are_normalised() {
        let p = sample();
        let text = edit(&to_xyz(&p).unwrap(), 3, |l| {
            let mut t: Vec<String> = l.split_whitespace().map(String::from).collect();
            for c in &mut t[4..8] {
                *c = format!("{:.7}", c.parse::<f64>().unwrap() * (1.0 + 2e-6));
            }
            t.join(" ")
        });
        let back = from_xyz(&text).unwrap();
        assert!((back.q[0].coords.norm() - 1.0).abs() < 1e-15);
        assert!(back.q[0].angle_to(&p.q[0]) < 1e-6);
    }

    /// A file as another program would write it: lattice in a rotated lab frame (not
    /// symmetric), no `metric`, no `frac`, columns in another order with an extra column,
    /// 8-decimal numbers, no metadata but the shape.
    fn foreign_file(p: &Packing, rot: &UnitQuaternion<f64>) -> String {
        let rm = rot.to_rotation_matrix();
        let hf = rm.matrix() * p.cell.h();
        let mut out = format!("{}\n", p.n());
        let lat: Vec<String> = (0..3).flat_map(|c| (0..3).map(move |r| (r, c))).map(|ij| format!("{:.8}", hf[ij])).collect();
        out += &format!("Lattice=\"{}\" Properties=orientation:R:4:id:I:1:species:S:1:pos:R:3 shape=tetrahedron energy=1.5 pbc=\"T T T\"\n", lat.join(" "));
        for (k, (s, q)) in p.s.iter().zip(&p.q).enumerate() {
            let r = rm * p.cell.to_cartesian(s);
            let qf = rot * q;
            out += &format!(
                "{:.8} {:.8} {:.8} {:.8} {} Tet {:.8} {:.8} {:.8}\n",
                qf.i, qf.j, qf.k, qf.w, k, r.x, r.y, r.z
            );
        }
        out
    }

    #[test]
    fn reads_files_from_ase_and_ovito_in_a_rotated_frame() {
        let p = random_packing(ShapeKind::Tetrahedron, 6, sheared(2.8, 0.5), 17);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let rot = random_rotation(&mut rng);
        let back = from_xyz(&foreign_file(&p, &rot)).unwrap();
        assert_eq!(back.n(), 6);
        assert!((back.cell.metric() - p.cell.metric()).norm() < 1e-6);
        for (a, b) in back.s.iter().zip(&p.s) {
            assert!((a - b).norm() < 1e-6, "{a} vs {b}");
        }
        for (a, b) in back.q.iter().zip(&p.q) {
            assert!(a.angle_to(b) < 1e-6);
        }
        assert_eq!(back.meta.extras.get("energy").map(String::as_str), Some("1.5"));
        assert_eq!(back.meta.cell_mode, CellMode::Variable);
        assert_eq!((back.y, back.vp, back.meta.p_ext), (1.0, 1.0, 0.0));
        // Re-written by us, it is then stable.
        let t = to_xyz(&back).unwrap();
        assert_eq!(to_xyz(&from_xyz(&t).unwrap()).unwrap(), t);
    }

    #[test]
    fn bad_extras_are_write_errors() {
        let mut p = sample();
        p.meta.extras.insert("Y".into(), "2".into());
        assert!(matches!(to_xyz(&p), Err(XyzWriteError::ExtraKey(_))));
        let mut p = sample();
        p.meta.extras.insert("ok".into(), "say \"hi\"".into());
        assert!(matches!(to_xyz(&p), Err(XyzWriteError::ExtraValue { .. })));
        let mut p = sample();
        p.s[2].x = f64::NAN;
        assert!(matches!(to_xyz(&p), Err(XyzWriteError::Packing(_))));
    }
}
