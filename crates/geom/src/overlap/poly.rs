//! Polyhedron–polyhedron kernel: face clipping in A's body frame (see the module doc of
//! [`super`] for the method, the near-parallel split and the coincident-plane tie rule).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use super::{Overlap, OverlapTol};
use crate::polyhedron::max_cmp;
use crate::{GeomError, PlaneOrbit, Polyhedron, Pose};

/// Largest number of faces (planes) of a polyhedron the kernel accepts (bit masks are u32).
pub const MAX_FACES: usize = 32;
/// Largest number of vertices of a polyhedron the kernel accepts.
pub const MAX_VERTS: usize = 48;
/// Capacity of a clipped polygon: a face of n vertices clipped by k planes has at most n + k
/// vertices, so a face may have at most `MAX_POLY - MAX_FACES` vertices.
pub const MAX_POLY: usize = 48;

type V3 = Vector3<f64>;

mod lanes;
use lanes::{chunk, dist_masks, gt_mask, le_mask};

/// Step limit of the separating-axis search [`gjk_separated`] (it gives up, leaving the pair
/// to the exact tests; typical searches take 1-5 steps).
const GJK_MAX_ITER: usize = 24;

/// The search runs only for pairs whose vertex-mask work (vertices of A × planes of B plus
/// vertices of B × planes of A) is at least this: for the tetrahedron (32), the cube and the
/// octahedron (96) the masks and the edge-interval test reject more cheaply than the search
/// (measured: callgrind and wall time), for the octahedral family with 0 < s < 1 (336-672)
/// the search is 2-3x cheaper.
const GJK_MIN_MASK_WORK: usize = 200;
const _: () = assert!(2 * 8 * 8 < GJK_MIN_MASK_WORK);

/// Whether a pair runs the separating-axis search (and, first, the centre-line axis): only
/// where the vertex masks cost at least `GJK_MIN_MASK_WORK` plane distances. Never for grains
/// of at most 8 faces and vertices (the assertion above), hence never for the exact-count
/// instantiations. One decision for `poly_poly` (which tries the centre line before building
/// the rotation) and `kernel` (which then skips it).
#[inline(always)]
fn runs_search(pa: &Polyhedron, pb: &Polyhedron) -> bool {
    pa.vertices.len() * pb.planes.len() + pb.vertices.len() * pa.planes.len() >= GJK_MIN_MASK_WORK
}

/// Rᵀ v, column by column (each component the dot product of a column of R with v, as
/// nalgebra's `tr_mul` computes it), always inlined: left to the compiler, `tr_mul` was
/// called out of line once `poly_poly` grew (+10 % instructions per cube rejection).
#[inline(always)]
fn tr_mul(r: &Matrix3<f64>, v: &V3) -> V3 {
    V3::new(r.column(0).dot(v), r.column(1).dot(v), r.column(2).dot(v))
}

/// How a face plane i of A and a face plane j of B (in A's frame) relate; see the module doc
/// of [`super`]. Evaluated by the same expressions for A's face i and for B's face j, so both
/// sides take bit-identical decisions and split along the same plane Q.
#[derive(Clone, Copy)]
enum PairKind {
    /// Not nearly parallel, or too far apart for their crossing line to meet either face.
    Far,
    /// Nearly parallel, same outward normal: split by Q(x) = (n_j - n_i)·x - (d_j - d_i);
    /// A's face keeps Q <= 0, B's face Q >= 0.
    NearSame,
    /// Nearly parallel, opposite normals: split by Q(x) = (n_j + n_i)·x - (d_j + d_i); both
    /// faces keep Q <= 0.
    NearOpp,
    /// Coincident, same outward normal: the common piece is A's (B's face is dropped).
    CoplanarSame,
    /// Coincident, opposite normals: the grains touch face to face, V = 0.
    CoplanarOpp,
}

/// Thresholds of [`pair_kind`], from [`OverlapTol`] and the pair's length scale L.
#[derive(Clone, Copy)]
struct PairTol {
    /// |Δd| bound for a crossing line to meet the faces: 3 near_parallel L (+ coplanar L).
    reach: f64,
    /// near_parallel², compared with |n_j ∓ n_i|².
    np2: f64,
    /// coplanar², compared with |n_j ∓ n_i|².
    cn2: f64,
    /// coplanar L, compared with |d_j ∓ d_i|.
    cd: f64,
}

#[inline(always)]
fn pair_kind(ni: &V3, di: f64, nj: &V3, dj: f64, pt: &PairTol) -> PairKind {
    // The split line can meet face i (|x| <= R_A) or face j (|x| <= |t| + R_B <= R_A + 2 R_B)
    // only if |Δd| <= |Δn| (R_A + 2 R_B) < 3 tilt L.
    let dd_same = dj - di;
    if dd_same.abs() <= pt.reach {
        let dn = nj - ni;
        let n2 = dn.norm_squared();
        if n2 < pt.np2 {
            if n2 <= pt.cn2 && dd_same.abs() <= pt.cd {
                return PairKind::CoplanarSame;
            }
            return PairKind::NearSame;
        }
    }
    let dd_opp = dj + di;
    if dd_opp.abs() <= pt.reach {
        let sn = nj + ni;
        let n2 = sn.norm_squared();
        if n2 < pt.np2 {
            if n2 <= pt.cn2 && dd_opp.abs() <= pt.cd {
                return PairKind::CoplanarOpp;
            }
            return PairKind::NearOpp;
        }
    }
    PairKind::Far
}

fn too_big(pa: &Polyhedron, pb: &Polyhedron) -> GeomError {
    let desc = |p: &Polyhedron| {
        let fmax = p.faces.iter().map(Vec::len).max().unwrap_or(0);
        format!("polyhedron ({} faces, {} vertices, up to {fmax} per face)", p.planes.len(), p.vertices.len())
    };
    GeomError::UnsupportedPair(
        desc(pa),
        format!(
            "{} (kernel limits: {MAX_FACES} faces, {MAX_VERTS} vertices, {} per face)",
            desc(pb),
            MAX_POLY - MAX_FACES
        ),
    )
}

/// Outcome of a quick separation test.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Quick {
    /// The tested plane separates the grains.
    Separated,
    /// A point of the other grain (its centroid, or its vertex deepest along the tested
    /// normal) lies inside this grain (closed): the grains overlap or touch, so no
    /// separating-axis search can succeed.
    Meets,
    /// Neither.
    Unknown,
}

/// Quick separation test with the face plane of A most likely to separate: the one with B's
/// centroid farthest outside (only a plane with the other grain's centroid outside can
/// separate, the centroid lying in the grain). `rot` maps B's body frame to A's, `t` is B's
/// centroid in A's frame. Tried before B's planes are transformed at all, so that the pairs it
/// rejects (about 2/3 of all rejections) pay for nothing else. B's lowest point along n_i is
/// -h_B(-Rᵀ n_i) (support function, [`Polyhedron::support_point`]); the plane separates when
/// s_i - h_B(-Rᵀ n_i) > slack_B, which is exact for a vertex-list support (slack 0).
/// With `probe` (the separating-axis search follows) B's deepest point is also tested for
/// lying in A ([`Quick::Meets`], which makes the search pointless); without it the vertex
/// loop with an early exit is used and the answer is never `Meets` unless by the centroid.
#[inline(always)]
fn quick_separated_a(pa: &Polyhedron, pb: &Polyhedron, rot: &Matrix3<f64>, t: &V3, probe: bool) -> Quick {
    // s_i = n_i·t - d_i: B's centroid outside A's plane i when > 0.
    let (mut ia, mut sa) = (usize::MAX, 0.0);
    for (i, p) in pa.planes.iter().enumerate() {
        let s = p.n.dot(t) - p.d;
        if s > sa {
            sa = s;
            ia = i;
        }
    }
    if sa >= pb.circumradius {
        return Quick::Separated;
    }
    if ia == usize::MAX {
        return Quick::Meets;
    }
    let n = &pa.planes[ia].n;
    if !probe {
        // Small shapes: a loop over B's vertices with an early exit (measured faster than the
        // closed form, whose data-dependent ranking costs more than a few dot products).
        let m = tr_mul(rot, n);
        return if all_of(&pb.vertices, |v| sa + m.dot(v) > 0.0) { Quick::Separated } else { Quick::Unknown };
    }
    let m = -tr_mul(rot, n);
    let (h, y) = pb.support_point(&m);
    if sa - h > pb.support_slack() {
        return Quick::Separated;
    }
    // B's deepest point along -n_i inside A: the grains meet.
    let x = rot * y + t;
    if pa.planes.iter().all(|p| p.n.dot(&x) <= p.d) {
        Quick::Meets
    } else {
        Quick::Unknown
    }
}

/// Whether `f(v)` holds for every vertex v, without an early exit (every vertex evaluated,
/// the results combined with `&`): the loop then has no data-dependent branch, cheaper than
/// stopping early for the small vertex counts of the quick tests without `probe`.
#[inline(always)]
fn all_of(verts: &[V3], f: impl Fn(&V3) -> bool) -> bool {
    let mut ok = true;
    for v in verts {
        ok &= f(v);
    }
    ok
}

/// The same test with the plane of B with A's centroid farthest outside; `db` are B's plane
/// offsets in A's frame (A's centroid, the origin, is outside B's plane j when -d'_j > 0).
/// The remaining face planes are tested later from the vertex masks.
#[inline(always)]
fn quick_separated_b(pa: &Polyhedron, pb: &Polyhedron, rot: &Matrix3<f64>, t: &V3, db: &[f64], probe: bool) -> Quick {
    let (mut jb, mut sb) = (usize::MAX, 0.0);
    for (j, &d) in db.iter().enumerate() {
        if -d > sb {
            sb = -d;
            jb = j;
        }
    }
    if sb >= pa.circumradius {
        return Quick::Separated;
    }
    if jb == usize::MAX {
        return Quick::Meets;
    }
    // A's points x have n·x - d'_j >= -h_A(-n) - d'_j, n = R n_j; separated when that is > 0.
    let n = rot * pb.planes[jb].n;
    if !probe {
        return if all_of(&pa.vertices, |v| n.dot(v) > db[jb]) { Quick::Separated } else { Quick::Unknown };
    }
    let (h, x) = pa.support_point(&(-n));
    if -h - db[jb] > pa.support_slack() {
        return Quick::Separated;
    }
    // A's deepest point along n inside B (B's body frame: y = Rᵀ (x - t)): the grains meet.
    let y = tr_mul(rot, &(x - t));
    if pb.planes.iter().all(|p| p.n.dot(&y) <= p.d) {
        Quick::Meets
    } else {
        Quick::Unknown
    }
}

/// The quick tests and the separating-axis search of [`kernel_impl`] for grains whose planes
/// are orbits of the cubic group ([`PlaneOrbit`]), each plane test O(1): true when the pair
/// is certainly separated (`None`), else `Some(R)`. `rotation` builds R (B's body frame to
/// A's), called only after the two bounding-sphere tests (which need none). `u_b` is A's
/// centroid seen from B's, in B's body frame (≈ -Rᵀ t); `margin` that of the centre-line
/// test (support slacks + coplanar · L).
///
/// 1. The plane of A farthest from B's centroid, n_a·t - d = s_a: separated when B's bounding
///    sphere is beyond it (s_a > R_B) or B's lowest point along n_a is (s_a > h_B(-Rᵀ n_a));
///    likewise the plane of B farthest from A's centroid.
/// 2. Otherwise, unless a point of one grain lies in the other (a centroid; the deepest
///    support point of the tests above; a point of the centre segment), GJK.
///
/// The ideal planes bound each grain to within its orbit slack, which is added to every
/// certificate with `margin`; a certificate is therefore a gap along a plane normal larger
/// than every rounding involved, and a wrong hint costs only time.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn orbit_screen(
    pa: &Polyhedron,
    pb: &Polyhedron,
    oa: &PlaneOrbit,
    ob: &PlaneOrbit,
    rotation: impl FnOnce() -> Matrix3<f64>,
    t: &V3,
    u_b: &V3,
    margin: f64,
) -> Option<Matrix3<f64>> {
    let (sa, na) = oa.farthest(t);
    let ma = margin + oa.slack;
    if sa - ma > pb.circumradius {
        return None;
    }
    let (sb, nb) = ob.farthest(u_b);
    let mb = margin + ob.slack;
    if sb - mb > pa.circumradius {
        return None;
    }
    let rot = rotation();
    let sep = orbit_screen_rest(pa, pb, oa, ob, &rot, t, (sa, &na, ma), (sb, &nb, mb), u_b, margin);
    (!sep).then_some(rot)
}

/// [`orbit_screen`] past the bounding-sphere tests: `(s, n, m)` are each plane test's
/// farthest-plane distance, normal and margin.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn orbit_screen_rest(
    pa: &Polyhedron,
    pb: &Polyhedron,
    oa: &PlaneOrbit,
    ob: &PlaneOrbit,
    rot: &Matrix3<f64>,
    t: &V3,
    (sa, na, ma): (f64, &V3, f64),
    (sb, nb, mb): (f64, &V3, f64),
    u_b: &V3,
    margin: f64,
) -> bool {
    // A centroid inside the other grain: they overlap.
    let mut meets = sa <= 0.0 || sb <= 0.0;
    // B's lowest point along n_a (B's frame direction -Rᵀ n_a).
    let (h, y) = pb.support_point(&(-tr_mul(rot, na)));
    if sa - h > ma {
        return true;
    }
    // A's lowest point along B's normal n_b (A's frame R n_b).
    let nb_a = rot * nb;
    let (h, x) = pa.support_point(&(-nb_a));
    if sb - h > mb {
        return true;
    }
    if meets {
        return false;
    }
    // The deepest points inside the other grain, or the centre segment meeting both: the
    // segment λ t is in A for λ <= λ_A and in B for λ >= λ_B = 1 - (B's exit fraction of u_b).
    meets = oa.contains(&(rot * y + t))
        || ob.contains(&tr_mul(rot, &(x - t)))
        || oa.exit_fraction(t).min(1.0) > (1.0 - ob.exit_fraction(u_b)).max(0.0);
    // (Starting the search from n_a or R n_b instead of -t changed its cost by < 2 %.)
    !meets && gjk_separated(pa, pb, rot, t, margin, GJK_MAX_ITER)
}

/// Whether the centre segment x(λ) = λ t, λ in [0, 1], has a point in both grains (then they
/// meet and no separating axis exists). A contains x(λ) for λ <= λ_A = min over A's planes
/// with n_i·t > 0 of d_i / (n_i·t); B (plane j in A's frame: n'_j·x <= d'_j, with
/// c_j = n'_j·t = d'_j - d_j) for λ >= λ_B = max over c_j < 0 of d'_j / c_j. Only a hint to
/// skip the search (a wrong answer costs time, never correctness).
#[inline]
fn centre_segment_meets(pa: &Polyhedron, pb: &Polyhedron, t: &V3, db: &[f64]) -> bool {
    let mut lam_a = 1.0f64;
    for p in &pa.planes {
        let c = p.n.dot(t);
        if c * lam_a > p.d {
            lam_a = p.d / c;
        }
    }
    let mut lam_b = 0.0f64;
    for (p, &d) in pb.planes.iter().zip(db) {
        let c = d - p.d;
        if c * lam_b > d {
            lam_b = d / c;
        }
    }
    lam_a > lam_b
}

/// Support point, in direction `d` (A's frame), of the Minkowski difference
/// D = B' - A = {y - x : y in B', x in A}, B' = R B + t being B in A's frame:
/// s_D(d) = (R s_B(Rᵀ d) + t) - s_A(-d).
#[inline(always)]
fn support_diff(pa: &Polyhedron, pb: &Polyhedron, rot: &Matrix3<f64>, t: &V3, d: &V3) -> V3 {
    let (_, xa) = pa.support_point(&(-d));
    let (_, yb) = pb.support_point(&tr_mul(rot, d));
    rot * yb + t - xa
}

/// Separating-axis search by GJK on D = B' - A (A ∩ B' is empty iff 0 ∉ D): the simplex
/// (up to 4 points of D) is moved towards the origin, and the search direction d is the
/// normal of its feature nearest the origin, starting from d = -t (the centre line).
///
/// Returns true only with a certificate: a direction d whose support point w of D has
/// d·w < -margin |d|, i.e. h_B'(d) + h_A(-d) < -margin |d|, so every point of D lies more than
/// `margin` beyond the plane d·x = 0 through the origin: the grains are separated by a gap
/// of more than `margin` along d. `margin` covers the support functions' slack and rounding,
/// so the test never rejects an overlapping pair; the simplex bookkeeping only steers the
/// search and cannot make it unsound. It gives up (false) when the simplex encloses the origin,
/// on a degenerate simplex, on no progress, or after `max_iter` steps: the exact tests then
/// decide.
fn gjk_separated(pa: &Polyhedron, pb: &Polyhedron, rot: &Matrix3<f64>, t: &V3, margin: f64, max_iter: usize) -> bool {
    let m2 = margin * margin;
    // Certificate: d·w < 0 and (d·w)² > margin² |d|².
    let certified = |d: &V3, w: &V3| {
        let dw = d.dot(w);
        dw < 0.0 && dw * dw > m2 * d.norm_squared()
    };
    let mut d = -t;
    if !(d.norm_squared() > 0.0) {
        return false;
    }
    let w = support_diff(pa, pb, rot, t, &d);
    if certified(&d, &w) {
        return true;
    }
    let mut s = [w, V3::zeros(), V3::zeros(), V3::zeros()];
    let mut n = 1;
    d = -w;
    for _ in 0..max_iter {
        let d2 = d.norm_squared();
        if !(d2 > 1e-300) {
            return false;
        }
        let w = support_diff(pa, pb, rot, t, &d);
        if certified(&d, &w) {
            return true;
        }
        // No progress towards the origin beyond the current simplex: the origin is within
        // `margin` of D (or rounding stalls the search); leave it to the exact tests.
        if d.dot(&w) <= d.dot(&s[n - 1]) + margin * d2.sqrt() {
            return false;
        }
        s[n] = w;
        n += 1;
        match simplex_step(&mut s, &mut n) {
            Some(nd) => d = nd,
            None => return false,
        }
    }
    false
}

/// One GJK simplex update: `s[..n]` with the newest point last. Reduces the simplex to the
/// feature nearest the origin and returns the new search direction (towards the origin), or
/// `None` when the origin lies in the simplex (or the simplex is degenerate).
#[inline(always)]
fn simplex_step(s: &mut [V3; 4], n: &mut usize) -> Option<V3> {
    match *n {
        2 => Some(line_step(s, n, 0, 1)),
        3 => triangle_step(s, n, 0, 1, 2),
        _ => {
            // Tetrahedron [s0, s1, s2, a]: test the three faces through the newest point a,
            // each normal oriented away from the opposite vertex.
            let a = s[3];
            let ao = -a;
            let face = |p: V3, q: V3, r: V3| {
                let nrm = (p - a).cross(&(q - a));
                if nrm.dot(&(r - a)) > 0.0 {
                    -nrm
                } else {
                    nrm
                }
            };
            let (s0, s1, s2) = (s[0], s[1], s[2]);
            let cand = [(s0, s1, face(s0, s1, s2)), (s1, s2, face(s1, s2, s0)), (s2, s0, face(s2, s0, s1))];
            let mut best = None;
            let mut best_v = 0.0;
            for (k, (_, _, nrm)) in cand.iter().enumerate() {
                let v = nrm.dot(&ao);
                if v > best_v {
                    best_v = v;
                    best = Some(k);
                }
            }
            let k = best?;
            let (p, q, _) = cand[k];
            *s = [p, q, a, V3::zeros()];
            *n = 3;
            triangle_step(s, n, 0, 1, 2)
        }
    }
}

/// Segment [s[i], s[j]] (s[j] newest): the direction to the origin from the nearest feature.
#[inline(always)]
fn line_step(s: &mut [V3; 4], n: &mut usize, i: usize, j: usize) -> V3 {
    let (b, a) = (s[i], s[j]);
    let ab = b - a;
    let ao = -a;
    if ab.dot(&ao) > 0.0 {
        *s = [b, a, V3::zeros(), V3::zeros()];
        *n = 2;
        ab.cross(&ao).cross(&ab)
    } else {
        *s = [a, V3::zeros(), V3::zeros(), V3::zeros()];
        *n = 1;
        ao
    }
}

/// Triangle [s[i], s[j], s[k]] (s[k] newest).
#[inline(always)]
fn triangle_step(s: &mut [V3; 4], n: &mut usize, i: usize, j: usize, k: usize) -> Option<V3> {
    let (c, b, a) = (s[i], s[j], s[k]);
    let (ab, ac, ao) = (b - a, c - a, -a);
    let abc = ab.cross(&ac);
    if abc.cross(&ac).dot(&ao) > 0.0 {
        if ac.dot(&ao) > 0.0 {
            *s = [c, a, V3::zeros(), V3::zeros()];
            *n = 2;
            return Some(ac.cross(&ao).cross(&ac));
        }
        *s = [b, a, V3::zeros(), V3::zeros()];
        return Some(line_step(s, n, 0, 1));
    }
    if ab.cross(&abc).dot(&ao) > 0.0 {
        *s = [b, a, V3::zeros(), V3::zeros()];
        return Some(line_step(s, n, 0, 1));
    }
    let v = abc.dot(&ao);
    *n = 3;
    if v > 0.0 {
        *s = [c, b, a, V3::zeros()];
        Some(abc)
    } else if v < 0.0 {
        *s = [b, c, a, V3::zeros()];
        Some(-abc)
    } else {
        // The origin lies in the triangle's plane, inside it: D contains it (or touches).
        None
    }
}

/// Whether some edge of a grain may meet the other grain (closed), given each vertex's mask
/// `out[v]` of the other grain's planes it is strictly outside of (planes that cannot reach
/// the grain left out), its mask `deep[v]` of those it is outside of by more than `cd`, and
/// `dist(plane, x)`, the signed distance from a plane of the other grain (positive outside).
/// An edge misses when both its ends are outside one plane by more than `cd` (the coplanarity
/// margin: an edge lying in a plane of the other grain does not count), i.e. when the `deep`
/// masks of its ends share a bit. Otherwise the segment x(s) = p + s (q - p), s in [0, 1], is
/// cut to [lo, hi] by the planes with exactly one end outside, and it misses only when
/// lo > hi + `margin`. Leaving planes out only widens the interval, so every decision errs
/// towards "meets" (the caller then clips, which is always exact); the interval ends move
/// continuously with the distances.
#[inline]
fn edges_meet(
    edges: &[[usize; 2]],
    verts: &[V3],
    out: &[u32],
    deep: &[u32],
    margin: f64,
    dist: &impl Fn(usize, &V3) -> f64,
) -> bool {
    for &[v1, v2] in edges {
        if deep[v1] & deep[v2] != 0 {
            continue;
        }
        let (m1, m2) = (out[v1], out[v2]);
        let (p, q) = (&verts[v1], &verts[v2]);
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        let mut bits = m1 ^ m2;
        while bits != 0 {
            let k = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let (d1, d2) = (dist(k, p), dist(k, q));
            // Inside where d1 + s (d2 - d1) <= 0; exactly one of d1, d2 is > 0.
            let s = d1 / (d1 - d2);
            if d1 > 0.0 {
                lo = lo.max(s);
            } else {
                hi = hi.min(s);
            }
        }
        if !(lo > hi + margin) {
            return true;
        }
    }
    false
}

/// Clip the convex polygon `src` by the half-space n·x - d ≤ 0 into `dst`; returns the vertex
/// count, or `None` when no vertex is outside (`src` is then the result; `dst` is left
/// unspecified). A vertex with n·x - d = 0 counts as inside. The crossing point of an edge is
/// computed by a formula symmetric in its end points, so an edge shared by two faces is cut at
/// the same point from both sides.
///
/// Branch-free in the common case (the classification of the vertices is data-dependent and
/// mispredicts as a branch): every edge's crossing point is computed and written, and the
/// output count advances only where the edge changes side; likewise each vertex is written and
/// counted only when inside. The results are those of [`clip_branchy`] bit for bit (the same
/// expressions, the same output order). Sign patterns with more than two side changes (only
/// possible through rounding on nearly degenerate polygons) and polygons without room for the
/// unconditional writes go to [`clip_branchy`].
#[inline(always)]
fn clip<const NP: usize>(src: &[V3], n: &V3, d: f64, dst: &mut [V3; NP]) -> Option<usize> {
    // Fixed lengths unroll completely (distances in registers); the dispatch replaces the
    // loop-exit branch of a variable-length loop. Written as nested conditionals rather than
    // a `match`, which compiles to a jump table whose indirect branch predicts worse
    // (measured: s = 0.5 overlapping pairs 12-14 % faster, the others within noise).
    let m = src.len();
    if m <= 4 {
        if m == 3 && NP > 4 {
            return clip_fixed::<3, NP>(src.try_into().unwrap(), n, d, dst);
        }
        if m == 4 && NP > 5 {
            return clip_fixed::<4, NP>(src.try_into().unwrap(), n, d, dst);
        }
    } else {
        if m == 5 && NP > 6 {
            return clip_fixed::<5, NP>(src.try_into().unwrap(), n, d, dst);
        }
        if m == 6 && NP > 7 {
            return clip_fixed::<6, NP>(src.try_into().unwrap(), n, d, dst);
        }
    }
    clip_branchy(src, n, d, dst)
}

/// [`clip`] for an M-gon, M + 1 < NP.
#[inline(always)]
fn clip_fixed<const M: usize, const NP: usize>(src: &[V3; M], n: &V3, d: f64, dst: &mut [V3; NP]) -> Option<usize> {
    // dist[k] = n·x_k - d; bit k of `ins` when vertex k is inside (NaN counts as outside, as
    // in the branchy version).
    let mut dist = [0.0f64; M];
    let mut ins = 0u32;
    for k in 0..M {
        let dk = n.dot(&src[k]) - d;
        dist[k] = dk;
        ins |= ((dk <= 0.0) as u32) << k;
    }
    let full = (1u32 << M) - 1;
    if ins == full {
        return None;
    }
    // Side changes between vertex k-1 (cyclically) and vertex k.
    let chg = (ins ^ ((ins << 1) | (ins >> (M - 1)))) & full;
    if chg.count_ones() > 2 {
        return clip_branchy(src, n, d, dst);
    }
    let mut out = 0;
    for k in 0..M {
        let (prev, dprev) = (src[(k + M - 1) % M], dist[(k + M - 1) % M]);
        let (cur, dcur) = (src[k], dist[k]);
        // Written always, kept (out advances) only where the edge changes side; index
        // out <= M + 1 < NP as at most two crossings are kept.
        dst[out] = (prev * dcur - cur * dprev) * (1.0 / (dcur - dprev));
        out += (chg >> k) as usize & 1;
        dst[out] = cur;
        out += (ins >> k) as usize & 1;
    }
    Some(out)
}

/// [`clip`] with branches on each vertex's side (any sign pattern, any length that fits).
#[inline(never)]
fn clip_branchy<const NP: usize>(src: &[V3], n: &V3, d: f64, dst: &mut [V3; NP]) -> Option<usize> {
    let m = src.len();
    let mut out = 0;
    let mut outside = false;
    let mut prev = src[m - 1];
    let mut dprev = n.dot(&prev) - d;
    for &cur in src {
        let dcur = n.dot(&cur) - d;
        if dcur <= 0.0 {
            if dprev > 0.0 {
                dst[out] = (prev * dcur - cur * dprev) * (1.0 / (dcur - dprev));
                out += 1;
            }
            dst[out] = cur;
            out += 1;
        } else {
            outside = true;
            if dprev <= 0.0 {
                dst[out] = (prev * dcur - cur * dprev) * (1.0 / (dcur - dprev));
                out += 1;
            }
        }
        prev = cur;
        dprev = dcur;
    }
    if outside {
        Some(out)
    } else {
        None
    }
}

/// Running sums over the pieces of ∂I, in A's body frame.
struct Acc<const NF: usize> {
    /// Reference point o of the volume sum (first vertex of the first piece).
    o: V3,
    /// Whether o is set.
    started: bool,
    /// 3 V = Σ_f A_f n_f · (p_f - o).
    vol3: f64,
    /// Σ_{f on A} A_f n_f.
    s_a: V3,
    /// Σ_{f on A} (A_f c_f) × n_f, lever arm from A's centroid (the origin).
    tau_a: V3,
    /// Σ_{f on B} (A_f c_f) × n_f about the origin; shifted to B's centroid at the end.
    tau_b0: V3,
    /// Σ_{f on B} A_f n_f (closure: equals -s_a up to rounding).
    s_b: V3,
    /// Area of each face's piece.
    area_a: [f64; NF],
    area_b: [f64; NF],
    total_area: f64,
}

impl<const NF: usize> Acc<NF> {
    /// Add the piece `poly` (convex, counter-clockwise about its unit normal `n`).
    /// Returns its area A_f and first moment A_f c_f (about the origin).
    #[inline(always)]
    fn piece(&mut self, poly: &[V3], n: &V3) -> (f64, V3) {
        let p0 = poly[0];
        let mut a2 = 0.0;
        let mut m6 = V3::zeros();
        let mut e1 = poly[1] - p0;
        for q in &poly[2..] {
            let e2 = q - p0;
            // Twice the signed area of the fan triangle (p0, p_k, p_k+1) about n.
            let t2 = n.dot(&e1.cross(&e2));
            a2 += t2;
            m6 += t2 * (e1 + e2);
            e1 = e2;
        }
        let area = 0.5 * a2;
        // First moment: Σ_tri area_tri (p0 + p_k + p_k+1)/3 = A p0 + Σ (t2/2)(e1 + e2)/3.
        let moment = area * p0 + m6 / 6.0;
        if !self.started {
            self.o = p0;
            self.started = true;
        }
        self.vol3 += area * n.dot(&(p0 - self.o));
        self.total_area += area;
        (area, moment)
    }
}

/// The face planes n·x <= d of one grain in A's frame as lanes (structure of arrays), lanes
/// past the grain's plane count zero.
struct Planes<const N: usize> {
    x: [f64; N],
    y: [f64; N],
    z: [f64; N],
    d: [f64; N],
}

impl<const N: usize> Planes<N> {
    #[inline(always)]
    fn new() -> Self {
        Planes { x: [0.0; N], y: [0.0; N], z: [0.0; N], d: [0.0; N] }
    }

    /// Normal of plane j.
    #[inline(always)]
    fn n(&self, j: usize) -> V3 {
        V3::new(self.x[j], self.y[j], self.z[j])
    }

    /// Signed distance n_j·x - d_j, the dot product summed left to right as `Vector3::dot`.
    #[inline(always)]
    fn dist(&self, j: usize, x: &V3) -> f64 {
        self.x[j] * x.x + self.y[j] * x.y + self.z[j] * x.z - self.d[j]
    }

    /// Bit masks over the lanes j (four at a time; zero lanes past N, with distance 0):
    /// (n_j·x - d_j > 0, n_j·x - d_j > -cd, n_j·x - d_j > cd).
    #[inline(always)]
    fn outside(&self, x: &V3, cd: f64) -> (u32, u32, u32) {
        let (mut m, mut o, mut e) = (0u32, 0u32, 0u32);
        let mut c = 0;
        while c < N {
            let (nx, ny, nz, d) = (chunk(&self.x, c), chunk(&self.y, c), chunk(&self.z, c), chunk(&self.d, c));
            let (m4, o4, e4) = dist_masks(&nx, &ny, &nz, &d, x.x, x.y, x.z, cd);
            m |= m4 << c;
            o |= o4 << c;
            e |= e4 << c;
            c += 4;
        }
        (m, o, e)
    }
}

/// The polyhedral kernel; see [`super::overlap`]. Dispatches on the shapes' sizes so that
/// small shapes get small stack buffers (zeroing them is a real part of the cost). Only the
/// bounding-sphere test and the dispatch are inlined into the caller: the two paths are
/// separate functions, so that the near-round shapes' centre-line test runs in a small frame
/// (in one function with the exact-count kernels it paid their prologue and spills).
#[inline(always)]
pub(super) fn poly_poly(
    pa: &Polyhedron,
    posa: &Pose,
    pb: &Polyhedron,
    posb: &Pose,
    tol: &OverlapTol,
) -> Result<Option<Overlap>, GeomError> {
    let d_lab = posb.r - posa.r;
    let rsum = pa.circumradius + pb.circumradius;
    if !(d_lab.norm_squared() < rsum * rsum) {
        return Ok(None);
    }
    // The two paths recompute d_lab (a subtraction) rather than take it: with the caller's
    // own arguments only, the calls can be tail calls.
    if runs_search(pa, pb) {
        poly_search(pa, posa, pb, posb, tol)
    } else {
        poly_small(pa, posa, pb, posb, tol)
    }
}

/// The lab-frame result of a kernel's A-frame one.
#[inline(always)]
fn to_lab(r: Option<(Overlap, V3)>, posa: &Pose) -> Option<Overlap> {
    r.map(|(r, _)| {
        let q = &posa.q;
        Overlap {
            volume: r.volume,
            dv_dr_a: q * r.dv_dr_a,
            dv_dtheta_a: q * r.dv_dtheta_a,
            dv_dtheta_b: q * r.dv_dtheta_b,
            faces_a: r.faces_a,
            faces_b: r.faces_b,
        }
    })
}

/// B's centroid seen from A's: the lab-frame difference d = r_B - r_A, A's inverse orientation
/// and t = q_A⁻¹ d (A's body frame).
#[inline(always)]
fn centre_line(posa: &Pose, posb: &Pose) -> (V3, UnitQuaternion<f64>, V3) {
    let d_lab = posb.r - posa.r;
    let qa_inv = posa.q.inverse();
    (d_lab, qa_inv, qa_inv * d_lab)
}

/// [`poly_poly`] for near-round shapes (those that run the separating-axis search; never the
/// exact-count ones), bounding spheres overlapping: the centre-line axis first, before the
/// rotation matrix is built, as it rejects about 2/3 of their rejected pairs. Along d = -t
/// (A's frame) the Minkowski difference D = B' - A reaches at most
/// d·w = h_B(u_B) + h_A(t) - |t|², u_B = -Rᵀ t the same direction in B's frame, here rotated
/// from the lab frame directly; it is a certificate with the margin of `gjk_separated`
/// (slacks of the support functions plus coplanar · L, far above the rounding of u_B and of
/// the sum).
#[inline(never)]
fn poly_search(
    pa: &Polyhedron,
    posa: &Pose,
    pb: &Polyhedron,
    posb: &Pose,
    tol: &OverlapTol,
) -> Result<Option<Overlap>, GeomError> {
    let (d_lab, _, t) = centre_line(posa, posb);
    let scale = max_cmp(pa.circumradius, pb.circumradius);
    let margin = pa.support_slack() + pb.support_slack() + tol.coplanar * scale;
    let u_b: V3 = posb.q.inverse() * (-d_lab);
    let dw = pb.support_value(&u_b) + pa.support_value(&t) - t.norm_squared();
    if dw < 0.0 && dw * dw > margin * margin * t.norm_squared() {
        return Ok(None);
    }
    poly_screened(pa, posa, pb, posb, tol, &t, &u_b, margin)
}

/// [`poly_search`] past the centre-line test: the rest of the screening, then the exact
/// stages.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn poly_screened(
    pa: &Polyhedron,
    posa: &Pose,
    pb: &Polyhedron,
    posb: &Pose,
    tol: &OverlapTol,
    t: &V3,
    u_b: &V3,
    margin: f64,
) -> Result<Option<Overlap>, GeomError> {
    let rotation = || (posa.q.inverse() * posb.q).to_rotation_matrix().into_inner();
    // Grains whose planes are orbits of the cubic group: the rest of the search in O(1)
    // per plane test (`orbit_screen`), then the exact stages only.
    let (rot, screened) = match (&pa.plane_orbit, &pb.plane_orbit) {
        (Some(oa), Some(ob)) => match orbit_screen(pa, pb, oa, ob, rotation, t, u_b, margin) {
            Some(rot) => (rot, true),
            None => return Ok(None),
        },
        _ => (rotation(), false),
    };
    Ok(to_lab(general(pa, pb, &rot, t, tol, screened)?, posa))
}

/// [`poly_poly`] for the other shapes (bounding spheres overlapping): tetrahedron, cube and
/// octahedron pairs take the exact-count instantiations (loops of known length).
#[inline(never)]
fn poly_small(
    pa: &Polyhedron,
    posa: &Pose,
    pb: &Polyhedron,
    posb: &Pose,
    tol: &OverlapTol,
) -> Result<Option<Overlap>, GeomError> {
    let (_, qa_inv, t) = centre_line(posa, posb);
    let rotation = || -> Matrix3<f64> { (qa_inv * posb.q).to_rotation_matrix().into_inner() };
    let counts = |p: &Polyhedron| (p.planes.len(), p.vertices.len(), p.uniform_face_len);
    let exact = if FIXED_COUNTS && counts(pa) == counts(pb) { counts(pa) } else { (0, 0, 0) };
    debug_assert!(exact.0 == 0 || (has_counts(pa, exact.0, exact.1, exact.2) && has_counts(pb, exact.0, exact.1, exact.2)));
    let r = if exact == (4, 4, 3) {
        kernel::<4, 4, 7, true>(pa, pb, &rotation(), &t, tol)?
    } else if exact == (6, 8, 4) {
        kernel::<6, 8, 10, true>(pa, pb, &rotation(), &t, tol)?
    } else if exact == (8, 6, 3) {
        kernel::<8, 6, 11, true>(pa, pb, &rotation(), &t, tol)?
    } else {
        general(pa, pb, &rotation(), &t, tol, false)?
    };
    Ok(to_lab(r, posa))
}

/// Switch of the exact-count kernel instantiations `kernel::<_, _, _, true>` (pairs of
/// tetrahedra, of cubes, of octahedra); with `false` every pair takes the general
/// instantiations. Both give bit-identical results (the same expressions in the same order;
/// only loop bounds become constants), see `exact_count_kernels_agree_with_the_general_one`.
const FIXED_COUNTS: bool = true;

/// The general (runtime-count) kernel instantiation with buffers large enough for the pair.
/// `screened`: [`orbit_screen`] has run (see [`kernel_impl`]).
#[inline(always)]
fn general(
    pa: &Polyhedron,
    pb: &Polyhedron,
    rot: &Matrix3<f64>,
    t: &V3,
    tol: &OverlapTol,
    screened: bool,
) -> Result<Option<(Overlap, V3)>, GeomError> {
    let nf = pa.planes.len().max(pb.planes.len());
    let nv = pa.vertices.len().max(pb.vertices.len());
    if nf <= 8 && nv <= 8 {
        kernel_general::<8, 8, 16>(pa, pb, rot, t, tol, screened)
    } else if nf <= 16 && nv <= 24 {
        kernel_general::<16, 24, 32>(pa, pb, rot, t, tol, screened)
    } else if nf <= MAX_FACES && nv <= MAX_VERTS {
        kernel_general::<MAX_FACES, MAX_VERTS, MAX_POLY>(pa, pb, rot, t, tol, screened)
    } else {
        Err(too_big(pa, pb))
    }
}

/// [`kernel`] for any counts within the buffers, as a separate function: inlining these into
/// `poly_poly` next to the exact-count ones slowed the other shapes' rejections by ~3 %
/// (callgrind).
#[inline(never)]
fn kernel_general<const NF: usize, const NV: usize, const NP: usize>(
    pa: &Polyhedron,
    pb: &Polyhedron,
    rot: &Matrix3<f64>,
    t: &V3,
    tol: &OverlapTol,
    screened: bool,
) -> Result<Option<(Overlap, V3)>, GeomError> {
    // `poly_poly` has run the centre-line test (when the search applies).
    kernel_impl::<NF, NV, NP, false>(pa, pb, rot, t, tol, true, screened)
}

/// Whether `p` has exactly `nf` faces, `nv` vertices and `fl` vertices on every face (its
/// [`Polyhedron::uniform_face_len`], re-checked on the faces in debug builds).
#[inline(always)]
fn has_counts(p: &Polyhedron, nf: usize, nv: usize, fl: usize) -> bool {
    let r = p.planes.len() == nf && p.vertices.len() == nv && p.uniform_face_len == fl;
    debug_assert!(!r || (p.faces.len() == nf && p.faces.iter().all(|f| f.len() == fl)));
    r
}

/// Separation tests and clipping in A's body frame, with buffers for at most NF faces, NV
/// vertices per grain and NP vertices per clipped polygon. `rot` maps B's body frame to A's,
/// `t` is B's centroid in A's frame. Returns the overlap with vectors in A's frame and
/// Σ_{f on B} A_f n_f (closure checks); `None` when I is empty or of zero volume.
///
/// With `EXACT` both grains have exactly NF faces, NV vertices and NP - NF vertices on every
/// face (checked by the caller): the counts are then compile-time constants and the loops
/// over planes, vertices and face vertices unroll.
// Inlined into `poly_poly` for the exact-count pairs (a call costs the tetrahedron 5 % of an
// overlapping pair, 15 % of a rejected one: callgrind);
// the general instantiations go through the non-inlined [`kernel_general`].
#[inline(always)]
pub(super) fn kernel<const NF: usize, const NV: usize, const NP: usize, const EXACT: bool>(
    pa: &Polyhedron,
    pb: &Polyhedron,
    rot: &Matrix3<f64>,
    t: &V3,
    tol: &OverlapTol,
) -> Result<Option<(Overlap, V3)>, GeomError> {
    kernel_impl::<NF, NV, NP, EXACT>(pa, pb, rot, t, tol, false, false)
}

/// [`kernel`]; with `centre_done` the caller has already tried the centre-line axis (see
/// `poly_poly`), which is then skipped here; with `screened` it has also run the quick tests
/// and the separating-axis search ([`orbit_screen`]), and only the exact stages run.
#[inline(always)]
fn kernel_impl<const NF: usize, const NV: usize, const NP: usize, const EXACT: bool>(
    pa: &Polyhedron,
    pb: &Polyhedron,
    rot: &Matrix3<f64>,
    t: &V3,
    tol: &OverlapTol,
    centre_done: bool,
    screened: bool,
) -> Result<Option<(Overlap, V3)>, GeomError> {
    debug_assert!(!EXACT || (has_counts(pa, NF, NV, NP - NF) && has_counts(pb, NF, NV, NP - NF)));
    let nfa = if EXACT { NF } else { pa.planes.len() };
    let nfb = if EXACT { NF } else { pb.planes.len() };
    let nva = if EXACT { NV } else { pa.vertices.len() };
    let nvb = if EXACT { NV } else { pb.vertices.len() };
    let planes_a = &pa.planes[..nfa];
    let planes_b = &pb.planes[..nfb];
    let verts_a = &pa.vertices[..nva];
    let scale = pa.circumradius.max(pb.circumradius);

    // The separating-axis search pays off only where the vertex masks below are costly.
    // (NF > 8 is implied, as 2 · 8 · 8 < GJK_MIN_MASK_WORK; stated so that the small-buffer
    // instantiation compiles without the search.)
    let search = NF > 8 && runs_search(pa, pb);
    // Near-round shapes: the centre-line axis first (two O(1) support evaluations), the
    // separating axis of most of their rejected pairs.
    if search && !centre_done {
        let margin = pa.support_slack() + pb.support_slack() + tol.coplanar * scale;
        let d = -t;
        let dw = d.dot(&support_diff(pa, pb, rot, t, &d));
        if dw < 0.0 && dw * dw > margin * margin * d.norm_squared() {
            return Ok(None);
        }
    }
    // B's plane offsets in A's frame, d'_j = d_j + (R n_j)·t = d_j + n_j·(Rᵀ t): the quick
    // test of B's planes needs only these, and the rotated normals only when it fails.
    // Computed after A's quick test (it rejects ~2/3 of the pairs it sees), or at once when
    // the pair has been screened.
    let mut db = [0.0; NF];
    let offsets_b = |db: &mut [f64; NF]| {
        let u = tr_mul(rot, t);
        for (j, p) in planes_b.iter().enumerate() {
            db[j] = p.d + p.n.dot(&u);
        }
    };
    if screened {
        offsets_b(&mut db);
    } else {
        let qa = quick_separated_a(pa, pb, rot, t, search);
        if qa == Quick::Separated {
            return Ok(None);
        }
        offsets_b(&mut db);
        let qb = quick_separated_b(pa, pb, rot, t, &db[..nfb], search);
        if qb == Quick::Separated {
            return Ok(None);
        }
        // A separating-axis search unless a point of one grain lies in the other.
        if search
            && qa == Quick::Unknown
            && qb == Quick::Unknown
            && !centre_segment_meets(pa, pb, t, &db[..nfb])
            && gjk_separated(pa, pb, rot, t, pa.support_slack() + pb.support_slack() + tol.coplanar * scale, GJK_MAX_ITER)
        {
            return Ok(None);
        }
    }
    // B's planes in A's frame, n'_j = R n_j (with d'_j), and A's planes, as lanes: the
    // distances of one vertex to all planes of the other grain are then one vector expression.
    // Lanes past the plane count stay zero (distance 0) and are masked off by act_a / act_b.
    let mut pl_b = Planes::<NF>::new();
    for (j, p) in planes_b.iter().enumerate() {
        let n = &p.n;
        // R n as nalgebra's product computes it (row by column, summed left to right).
        pl_b.x[j] = rot[(0, 0)] * n.x + rot[(0, 1)] * n.y + rot[(0, 2)] * n.z;
        pl_b.y[j] = rot[(1, 0)] * n.x + rot[(1, 1)] * n.y + rot[(1, 2)] * n.z;
        pl_b.z[j] = rot[(2, 0)] * n.x + rot[(2, 1)] * n.y + rot[(2, 2)] * n.z;
        pl_b.d[j] = db[j];
    }
    let mut pl_a = Planes::<NF>::new();
    for (i, p) in planes_a.iter().enumerate() {
        pl_a.x[i] = p.n.x;
        pl_a.y[i] = p.n.y;
        pl_a.z[i] = p.n.z;
        pl_a.d[i] = p.d;
    }
    let lanes_a = if nfa == 32 { u32::MAX } else { (1u32 << nfa) - 1 };
    let lanes_b = if nfb == 32 { u32::MAX } else { (1u32 << nfb) - 1 };

    // Active planes: those that can cut the other grain at all, i.e. meet its bounding sphere
    // (a plane with the other grain strictly inside its half-space neither cuts the other's
    // faces nor carries a piece of ∂I). act_b: B's planes j with d'_j < R_A; act_a: A's planes
    // i with d_i - n_i·t < R_B.
    let (mut act_a, mut act_b) = (0u32, 0u32);
    let mut c = 0;
    while c < NF {
        let (nx, ny, nz, d) = (chunk(&pl_a.x, c), chunk(&pl_a.y, c), chunk(&pl_a.z, c), chunk(&pl_a.d, c));
        // d_i - n_i·t < R_B, i.e. -(d_i - n_i·t) > -R_B (the same comparison).
        let mut h = [0.0; 4];
        for l in 0..4 {
            h[l] = -(d[l] - (nx[l] * t.x + ny[l] * t.y + nz[l] * t.z));
        }
        act_a |= gt_mask(&h, -pb.circumradius) << c;
        let db4 = chunk(&pl_b.d, c);
        // d'_j < R_A as -d'_j > -R_A.
        act_b |= gt_mask(&db4.map(|x| -x), -pa.circumradius) << c;
        c += 4;
    }
    act_a &= lanes_a;
    act_b &= lanes_b;

    let mut vb = [V3::zeros(); NV];
    for (k, v) in pb.vertices[..nvb].iter().enumerate() {
        vb[k] = rot * v + t;
    }
    let vb = &vb[..nvb];

    // Vertex masks against the other grain's (sphere-active) planes, with the coplanarity
    // tolerance cd = coplanar · L: bit j of out_a[v] when A's vertex v is strictly outside B's
    // plane j (d > 0), bit j of on_a[v] when it is outside or within cd of it (d > -cd);
    // likewise out_b / on_b for B's vertices and A's planes. A plane with every vertex of the
    // other grain strictly outside separates the grains; a plane with none outside or on it
    // neither cuts the other grain nor carries a piece of ∂I.
    let cd = tol.coplanar * scale;
    // deep_a / deep_b: outside by more than cd (d > cd, and d > 0 for any cd), for
    // `edges_meet`.
    let mut out_a = [0u32; NV];
    let mut deep_a = [0u32; NV];
    let (mut all_a, mut cut_b) = (act_b, 0u32);
    for (v, x) in verts_a.iter().enumerate() {
        let (m, o, e) = pl_b.outside(x, cd);
        out_a[v] = m & act_b;
        deep_a[v] = e & m & act_b;
        all_a &= m;
        cut_b |= o & act_b;
    }
    let mut out_b = [0u32; NV];
    let mut deep_b = [0u32; NV];
    let (mut all_b, mut cut_a) = (act_a, 0u32);
    for (k, x) in vb.iter().enumerate() {
        let (m, o, e) = pl_a.outside(x, cd);
        out_b[k] = m & act_a;
        deep_b[k] = e & m & act_a;
        all_b &= m;
        cut_a |= o & act_a;
    }
    if all_a != 0 || all_b != 0 {
        return Ok(None);
    }
    // No face plane separates. If no vertex of either grain lies in the other, I can still be
    // empty (separated by an edge-edge plane, ~1 rejected pair in 10): every vertex of I is a
    // point of an edge of one grain lying in the other grain, so when no edge meets the other
    // grain I has no vertex and is empty (see `edges_meet` for why this is conservative under
    // rounding, so that faces lying in each other's planes never trigger it).
    if out_a[..nva].iter().all(|&m| m != 0) && out_b[..vb.len()].iter().all(|&m| m != 0) {
        let dist_b = |j: usize, x: &V3| pl_b.dist(j, x);
        let dist_a = |i: usize, x: &V3| pl_a.dist(i, x);
        if !edges_meet(&pa.edges, &pa.vertices, &out_a, &deep_a, tol.coplanar, &dist_b)
            && !edges_meet(&pb.edges, vb, &out_b, &deep_b, tol.coplanar, &dist_a)
        {
            return Ok(None);
        }
    }
    // Planes that meet the other grain: only their faces can bound I.
    let (act_a, act_b) = (cut_a, cut_b);

    // Nearly parallel and coincident pairs among the planes that meet the other grain, as
    // bit masks per face of A over B's planes (the split planes Q are recomputed where used,
    // by the same expressions on both sides).
    let pt = PairTol {
        reach: (3.0 * tol.near_parallel + tol.coplanar) * scale,
        np2: tol.near_parallel * tol.near_parallel,
        cn2: tol.coplanar * tol.coplanar,
        cd,
    };
    let mut same_a = [0u32; NF]; // bits j: split face i of A by Q_ij (same normals)
    let mut opp_a = [0u32; NF]; // bits j: split face i of A by Q_ij (opposite normals)
    let mut cop_a = [0u32; NF]; // bits j: coincident (same side): face i of A not cut by j
    let mut same_b = [0u32; NF]; // bits i: split face j of B by -Q_ij
    let mut opp_b = [0u32; NF]; // bits i: split face j of B by Q_ij
    let mut drop_b = 0u32; // faces of B coincident with a face of A (same side): dropped
    let mut ai = act_a;
    while ai != 0 {
        let i = ai.trailing_zeros() as usize;
        ai &= ai - 1;
        let p = &pa.planes[i];
        // Screen: pair_kind is Far unless |d'_j ∓ d_i| <= reach (its first tests).
        let mut near = 0u32;
        let mut c = 0;
        while c < NF {
            let db4 = chunk(&pl_b.d, c);
            let (ds, dop) = (db4.map(|x| (x - p.d).abs()), db4.map(|x| (x + p.d).abs()));
            near |= (le_mask(&ds, pt.reach) | le_mask(&dop, pt.reach)) << c;
            c += 4;
        }
        let mut bj = act_b & near;
        while bj != 0 {
            let j = bj.trailing_zeros() as usize;
            bj &= bj - 1;
            match pair_kind(&p.n, p.d, &pl_b.n(j), pl_b.d[j], &pt) {
                PairKind::Far => {}
                PairKind::NearSame => {
                    same_a[i] |= 1 << j;
                    same_b[j] |= 1 << i;
                }
                PairKind::NearOpp => {
                    opp_a[i] |= 1 << j;
                    opp_b[j] |= 1 << i;
                }
                PairKind::CoplanarSame => {
                    cop_a[i] |= 1 << j;
                    drop_b |= 1 << j;
                }
                PairKind::CoplanarOpp => return Ok(None),
            }
        }
    }

    let mut acc = Acc {
        o: V3::zeros(),
        started: false,
        vol3: 0.0,
        s_a: V3::zeros(),
        tau_a: V3::zeros(),
        tau_b0: V3::zeros(),
        s_b: V3::zeros(),
        area_a: [0.0; NF],
        area_b: [0.0; NF],
        total_area: 0.0,
    };
    let mut buf1 = [V3::zeros(); NP];
    let mut buf2 = [V3::zeros(); NP];

    // Faces of A clipped by B.
    let mut fa = act_a;
    'faces_a: while fa != 0 {
        let i = fa.trailing_zeros() as usize;
        fa &= fa - 1;
        let face = &pa.faces[i][..if EXACT { NP - NF } else { pa.faces[i].len() }];
        if face.len() + nfb > NP {
            return Err(too_big(pa, pb));
        }
        let (mut any, mut all) = (0u32, u32::MAX);
        for &v in face {
            any |= out_a[v];
            all &= out_a[v];
        }
        // Entirely outside a plane of B: no piece (a nearly parallel plane is left to Q, as
        // it is for B's face; a coincident one keeps the face).
        let (sq, oq, cq) = (same_a[i], opp_a[i], cop_a[i]);
        let nq = sq | oq;
        if all & !(nq | cq) != 0 {
            continue;
        }
        let (ni, di) = (&pa.planes[i].n, pa.planes[i].d);
        for (k, &v) in face.iter().enumerate() {
            buf1[k] = pa.vertices[v];
        }
        let (mut src, mut dst) = (&mut buf1, &mut buf2);
        let mut m = face.len();
        let mut bits = (any & !cq) | nq;
        while bits != 0 {
            let j = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let (nj, dj) = (pl_b.n(j), pl_b.d[j]);
            let r = if sq & (1 << j) != 0 {
                clip(&src[..m], &(nj - ni), dj - di, dst)
            } else if oq & (1 << j) != 0 {
                clip(&src[..m], &(nj + ni), dj + di, dst)
            } else {
                clip(&src[..m], &nj, dj, dst)
            };
            if let Some(k) = r {
                m = k;
                std::mem::swap(&mut src, &mut dst);
                if m < 3 {
                    continue 'faces_a;
                }
            }
        }
        let (area, moment) = acc.piece(&src[..m], ni);
        acc.area_a[i] = area;
        acc.s_a += area * ni;
        acc.tau_a += moment.cross(ni);
    }

    // Faces of B clipped by A.
    let mut fb = act_b & !drop_b;
    'faces_b: while fb != 0 {
        let j = fb.trailing_zeros() as usize;
        fb &= fb - 1;
        let face = &pb.faces[j][..if EXACT { NP - NF } else { pb.faces[j].len() }];
        if face.len() + nfa > NP {
            return Err(too_big(pa, pb));
        }
        let (mut any, mut all) = (0u32, u32::MAX);
        for &v in face {
            any |= out_b[v];
            all &= out_b[v];
        }
        let (sq, oq) = (same_b[j], opp_b[j]);
        let nq = sq | oq;
        if all & !nq != 0 {
            continue;
        }
        let (nj, dj) = (&pl_b.n(j), pl_b.d[j]);
        for (k, &v) in face.iter().enumerate() {
            buf1[k] = vb[v];
        }
        let (mut src, mut dst) = (&mut buf1, &mut buf2);
        let mut m = face.len();
        let mut bits = any | nq;
        while bits != 0 {
            let i = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let p = &pa.planes[i];
            // Q = (n_j ∓ n_i)·x - (d_j ∓ d_i), computed as for A's face i. B keeps Q >= 0 when
            // the normals agree (clip by -Q, its exact negation), Q <= 0 when they are opposite.
            let r = if sq & (1 << i) != 0 {
                clip(&src[..m], &(-(nj - p.n)), -(dj - p.d), dst)
            } else if oq & (1 << i) != 0 {
                clip(&src[..m], &(nj + p.n), dj + p.d, dst)
            } else {
                clip(&src[..m], &p.n, p.d, dst)
            };
            if let Some(k) = r {
                m = k;
                std::mem::swap(&mut src, &mut dst);
                if m < 3 {
                    continue 'faces_b;
                }
            }
        }
        let (area, moment) = acc.piece(&src[..m], nj);
        acc.area_b[j] = area;
        acc.s_b += area * nj;
        acc.tau_b0 += moment.cross(nj);
    }

    let volume = acc.vol3 / 3.0;
    if !(volume > 0.0) {
        return Ok(None);
    }
    let thr = tol.face_area * acc.total_area;
    let mut faces_a = 0u64;
    for i in 0..nfa {
        faces_a |= ((acc.area_a[i] > thr) as u64) << i;
    }
    let mut faces_b = 0u64;
    for j in 0..nfb {
        faces_b |= ((acc.area_b[j] > thr) as u64) << j;
    }
    // Lever arms from B's centroid t: Σ A_f (c_f - t) × n_f = Σ (A_f c_f) × n_f - t × Σ A_f n_f.
    let dv_dtheta_b = acc.tau_b0 - t.cross(&acc.s_b);
    Ok(Some((
        Overlap { volume, dv_dr_a: acc.s_a, dv_dtheta_a: acc.tau_a, dv_dtheta_b, faces_a, faces_b },
        acc.s_b,
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Plane;
    use nalgebra::{Rotation3, UnitQuaternion};

    fn cube() -> Polyhedron {
        let mut pl = Vec::new();
        for i in 0..3 {
            for s in [-1.0, 1.0] {
                let mut n = V3::zeros();
                n[i] = s;
                pl.push(Plane { n, d: 0.5 });
            }
        }
        Polyhedron::from_planes(&pl).unwrap()
    }

    fn tetra() -> Polyhedron {
        let pl: Vec<Plane> = [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]
            .iter()
            .map(|n| Plane { n: V3::from(*n), d: 0.6 })
            .collect();
        Polyhedron::from_planes(&pl).unwrap()
    }

    /// Deterministic pseudo-random numbers in [-1, 1) (a 64-bit LCG).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    /// ∂I is closed: Σ_{f on A} A_f n_f + Σ_{f on B} A_f n_f = 0 to rounding, including when
    /// faces are nearly parallel (the shared split plane) or coincident (one piece kept).
    #[test]
    fn pieces_close_up() {
        let mut g = Lcg(7);
        let shapes = [cube(), tetra()];
        let tol = OverlapTol::default();
        let mut seen = 0;
        for k in 0..4000 {
            let (pa, pb) = (&shapes[k % 2], &shapes[(k / 2) % 2]);
            let axis = V3::new(g.next(), g.next(), g.next());
            // A quarter of the cases: rotation snapped to identity, tilted by 10^-(0..15).
            let rot = if k % 4 == 0 {
                let tilt = 10f64.powf(-7.5 * (g.next() + 1.0));
                Rotation3::from_scaled_axis(axis.normalize() * tilt)
            } else {
                Rotation3::from_scaled_axis(axis * 3.0)
            };
            let t = V3::new(g.next(), g.next(), g.next()) * 0.8;
            let Ok(Some((o, s_b))) = kernel::<8, 8, 16, false>(pa, pb, rot.matrix(), &t, &tol) else {
                continue;
            };
            seen += 1;
            assert!((o.dv_dr_a + s_b).norm() <= 1e-13, "k = {k}: S_A {:?} S_B {:?}", o.dv_dr_a, s_b);
        }
        assert!(seen > 1000);
    }

    /// The early rejections (quick planes, vertex masks, edge intervals) against a brute-force
    /// separating-axis test over face normals and all edge-edge cross products: a pair that the
    /// axes separate by more than 1e-9 gives no overlap, a pair that every axis sees overlapping
    /// by more than 1e-9 gives V > 0; and pairs separated only by an edge-edge axis occur.
    #[test]
    fn rejections_agree_with_brute_force_separating_axes() {
        let mut g = Lcg(11);
        let shapes = [cube(), tetra()];
        let tol = OverlapTol::default();
        let (mut edge_only, mut overlapping, mut separated) = (0, 0, 0);
        for k in 0..20000 {
            let (pa, pb) = (&shapes[k % 2], &shapes[(k / 2) % 2]);
            let rot = Rotation3::from_scaled_axis(V3::new(g.next(), g.next(), g.next()) * 3.0);
            let r = *rot.matrix();
            let t = V3::new(g.next(), g.next(), g.next()) * (pa.circumradius + pb.circumradius) * 0.8;
            let (face_gap, edge_gap) = brute_force_gaps(pa, pb, &r, &t);
            let sep = face_gap.max(edge_gap);
            let got = kernel::<8, 8, 16, false>(pa, pb, &r, &t, &tol).unwrap();
            if sep > 1e-9 {
                assert!(got.is_none(), "k = {k}: separated by {sep} but V = {:?}", got.map(|o| o.0.volume));
                separated += 1;
                edge_only += (face_gap < 0.0) as usize;
            } else if sep < -1e-9 {
                assert!(got.is_some_and(|o| o.0.volume > 0.0), "k = {k}: overlapping by {} but no overlap", -sep);
                overlapping += 1;
            }
        }
        assert!(edge_only > 100 && overlapping > 1000 && separated > 1000, "{edge_only} {overlapping} {separated}");
    }

    /// Brute-force separating axes of A and B' = R B + t (A's frame): the largest gap over the
    /// face normals of both, and the largest over all edge-edge cross products (together the
    /// exact SAT for convex polyhedra; positive = separated by that much, negative =
    /// overlapping).
    fn brute_force_gaps(pa: &Polyhedron, pb: &Polyhedron, r: &Matrix3<f64>, t: &V3) -> (f64, f64) {
        let vb: Vec<V3> = pb.vertices.iter().map(|v| r * v + t).collect();
        let gap = |n: &V3| {
            let n = n.normalize();
            let (mut a0, mut a1, mut b0, mut b1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for v in &pa.vertices {
                a0 = a0.min(n.dot(v));
                a1 = a1.max(n.dot(v));
            }
            for v in &vb {
                b0 = b0.min(n.dot(v));
                b1 = b1.max(n.dot(v));
            }
            (b0 - a1).max(a0 - b1)
        };
        let face = pa.planes.iter().map(|p| gap(&p.n)).chain(pb.planes.iter().map(|p| gap(&(r * p.n)))).fold(f64::MIN, f64::max);
        let mut edge = f64::MIN;
        for ea in &pa.edges {
            for eb in &pb.edges {
                let c = (pa.vertices[ea[1]] - pa.vertices[ea[0]]).cross(&(vb[eb[1]] - vb[eb[0]]));
                if c.norm() > 1e-6 {
                    edge = edge.max(gap(&c));
                }
            }
        }
        (face, edge)
    }

    /// The separation of [`brute_force_gaps`]: the larger of the face and edge gaps.
    fn brute_force_gap(pa: &Polyhedron, pb: &Polyhedron, r: &Matrix3<f64>, t: &V3) -> f64 {
        let (face, edge) = brute_force_gaps(pa, pb, r, t);
        face.max(edge)
    }

    fn family() -> Vec<Polyhedron> {
        use crate::{Shape, ShapeKind};
        let mut v: Vec<Polyhedron> = [0.0, 0.25, 0.5, 0.75, 1.0]
            .iter()
            .map(|&s| Shape::new(ShapeKind::Octahedral { s }).unwrap().polyhedron().unwrap().clone())
            .collect();
        v.push(Shape::new(ShapeKind::Tetrahedron).unwrap().polyhedron().unwrap().clone());
        v
    }

    /// The closed-form support function of the cubic shapes equals the maximum over the
    /// vertices to within its slack, and its point is within the slack of a maximising vertex;
    /// likewise the value alone (`support_value`).
    #[test]
    fn support_matches_the_vertex_maximum() {
        let mut g = Lcg(5);
        for p in family() {
            let is_orbit = matches!(p.support, crate::Support::Orbit { .. });
            assert_eq!(is_orbit, p.vertices.len() != 4, "orbit detection");
            for _ in 0..2000 {
                let u = V3::new(g.next(), g.next(), g.next());
                let brute = p.vertices.iter().map(|v| u.dot(v)).fold(f64::MIN, f64::max);
                let (h, x) = p.support_point(&u);
                assert!(h >= brute - 1e-15 && h <= brute + p.support_slack() * u.norm() + 1e-15, "{h} vs {brute}");
                assert!(p.vertices.iter().any(|v| (v - x).norm() <= p.support_slack() + 1e-15));
                assert!((u.dot(&x) - h).abs() <= 1e-15);
                // The value alone: within the slack of the vertex maximum (either side).
                let hv = p.support_value(&u);
                let tol = p.support_slack() * u.norm() + 1e-15;
                assert!(hv >= brute - tol && hv <= brute + tol, "{hv} vs {brute}");
            }
            assert!(p.support_slack() < 1e-13);
        }
    }

    /// The quick face tests and the separating-axis search (`gjk_separated`) against the
    /// brute-force SAT on every pair of the octahedral family and the tetrahedron: a claimed
    /// separation is real (brute-force gap > -1e-12), a claimed meeting too (gap < 1e-12),
    /// the search certifies nearly every clearly separated pair, and the whole kernel's
    /// rejections agree with the SAT.
    #[test]
    fn search_and_quick_tests_agree_with_brute_force_separating_axes() {
        let mut g = Lcg(13);
        let shapes = family();
        let tol = OverlapTol::default();
        let (mut sep_clear, mut gjk_hits, mut quick_sep, mut meets) = (0, 0, [0; 2], 0);
        for k in 0..6000 {
            let (pa, pb) = (&shapes[k % 6], &shapes[(k / 6) % 6]);
            let rot = Rotation3::from_scaled_axis(V3::new(g.next(), g.next(), g.next()) * 3.0);
            let r = *rot.matrix();
            let t = V3::new(g.next(), g.next(), g.next()) * (pa.circumradius + pb.circumradius) * 0.75;
            if t.norm() >= pa.circumradius + pb.circumradius {
                continue;
            }
            let sep = brute_force_gap(pa, pb, &r, &t);
            let scale = pa.circumradius.max(pb.circumradius);
            let margin = pa.support_slack() + pb.support_slack() + tol.coplanar * scale;
            let nb = pb.planes.len();
            let db: Vec<f64> = pb.planes.iter().map(|p| p.d + p.n.dot(&r.tr_mul(&t))).collect();
            for (side, q) in [quick_separated_a(pa, pb, &r, &t, true), quick_separated_b(pa, pb, &r, &t, &db[..nb], true)].into_iter().enumerate() {
                match q {
                    Quick::Separated => {
                        assert!(sep > -1e-12, "k = {k}: quick test separates an overlap of {}", -sep);
                        quick_sep[side] += 1;
                    }
                    Quick::Meets => {
                        assert!(sep < 1e-12, "k = {k}: quick test meets a gap of {sep}");
                        meets += 1;
                    }
                    Quick::Unknown => {}
                }
            }
            if centre_segment_meets(pa, pb, &t, &db) {
                assert!(sep < 1e-12, "k = {k}: centre segment meets a gap of {sep}");
            }
            let hit = gjk_separated(pa, pb, &r, &t, margin, GJK_MAX_ITER);
            if hit {
                assert!(sep > 0.0, "k = {k}: search separates a pair with SAT gap {sep}");
                gjk_hits += 1;
            }
            if sep > 1e-6 {
                sep_clear += 1;
            }
            let got = kernel::<MAX_FACES, MAX_VERTS, MAX_POLY, false>(pa, pb, &r, &t, &tol).unwrap();
            if sep > 1e-9 {
                assert!(got.is_none(), "k = {k}: separated by {sep} but V = {:?}", got.map(|o| o.0.volume));
            } else if sep < -1e-9 {
                assert!(got.is_some_and(|o| o.0.volume > 0.0), "k = {k}: overlapping by {} but no overlap", -sep);
            }
        }
        // Each quick test alone separates a good part of the separated pairs (about a third).
        assert!(sep_clear > 1000 && quick_sep[0] > sep_clear / 5 && quick_sep[1] > sep_clear / 5 && meets > 500, "{sep_clear} {quick_sep:?} {meets}");
        assert!(gjk_hits as f64 >= 0.97 * sep_clear as f64, "search certified {gjk_hits} of {sep_clear}");
    }

    /// `orbit_screen` is sound and nearly complete: on random poses of the family pairs it
    /// never separates a pair the brute-force SAT finds overlapping, and it certifies at
    /// least 97 % of those separated by more than 1e-6; at poses bisected to contact and moved
    /// by ±10^-(6..14) of the distance it never separates an overlapping pair.
    #[test]
    fn orbit_screen_agrees_with_brute_force_separating_axes() {
        let mut g = Lcg(23);
        let shapes: Vec<Polyhedron> = family().into_iter().filter(|p| p.plane_orbit.is_some()).collect();
        assert_eq!(shapes.len(), 5);
        let tol = OverlapTol::default();
        let screen = |pa: &Polyhedron, pb: &Polyhedron, r: &Matrix3<f64>, t: &V3| {
            let scale = pa.circumradius.max(pb.circumradius);
            let margin = pa.support_slack() + pb.support_slack() + tol.coplanar * scale;
            let u_b = -r.tr_mul(t);
            orbit_screen(pa, pb, pa.plane_orbit.as_ref().unwrap(), pb.plane_orbit.as_ref().unwrap(), || *r, t, &u_b, margin)
                .is_none()
        };
        let (mut clear, mut certified, mut near) = (0, 0, 0);
        for k in 0..6000 {
            let (pa, pb) = (&shapes[k % 5], &shapes[(k / 5) % 5]);
            let r = *Rotation3::from_scaled_axis(V3::new(g.next(), g.next(), g.next()) * 3.0).matrix();
            let t = V3::new(g.next(), g.next(), g.next()) * (pa.circumradius + pb.circumradius) * 0.75;
            let sep = brute_force_gap(pa, pb, &r, &t);
            let hit = screen(pa, pb, &r, &t);
            if hit {
                assert!(sep > 0.0, "k = {k}: screen separates a pair with SAT gap {sep}");
            }
            if sep > 1e-6 {
                clear += 1;
                certified += hit as usize;
            }
            // Bisect the distance along t to contact, then step to either side of it.
            if k % 10 == 0 && t.norm() > 0.0 {
                let (mut lo, mut hi) = (0.0, 4.0 * (pa.circumradius + pb.circumradius) / t.norm());
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    if brute_force_gap(pa, pb, &r, &(t * mid)) > 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                for e in 6..=14 {
                    let tt = t * (lo * (1.0 - 10f64.powi(-e)));
                    assert!(!screen(pa, pb, &r, &tt), "k = {k}: separates at 1e-{e} inside contact");
                    near += 1;
                }
            }
        }
        assert!(clear > 1000 && certified as f64 >= 0.97 * clear as f64, "certified {certified} of {clear}");
        assert!(near > 4000, "{near}");
    }

    /// The whole entry point `poly_poly` (with its centre-line test on the lab-frame
    /// quaternions before the rotation matrix is built) against the brute-force SAT on random
    /// poses of the octahedral family and the tetrahedron: separated by more than 1e-9 gives no
    /// overlap, overlapping by more than 1e-9 gives V > 0, and both occur often.
    #[test]
    fn entry_point_rejections_agree_with_brute_force_on_the_family() {
        let mut g = Lcg(19);
        let shapes = family();
        let tol = OverlapTol::default();
        let (mut separated, mut overlapping) = (0, 0);
        for k in 0..3000 {
            let (pa, pb) = (&shapes[k % 6], &shapes[(k / 6) % 6]);
            let qa = UnitQuaternion::from_scaled_axis(V3::new(g.next(), g.next(), g.next()) * 3.0);
            let qb = UnitQuaternion::from_scaled_axis(V3::new(g.next(), g.next(), g.next()) * 3.0);
            let ra = V3::new(g.next(), g.next(), g.next());
            let d = V3::new(g.next(), g.next(), g.next()) * (pa.circumradius + pb.circumradius) * 0.75;
            let (posa, posb) = (Pose::new(ra, qa), Pose::new(ra + d, qb));
            let r = *(qa.inverse() * qb).to_rotation_matrix().matrix();
            let sep = brute_force_gap(pa, pb, &r, &(qa.inverse() * d));
            let got = poly_poly(pa, &posa, pb, &posb, &tol).unwrap();
            if sep > 1e-9 {
                assert!(got.is_none(), "k = {k}: separated by {sep} but V = {:?}", got.map(|o| o.volume));
                separated += 1;
            } else if sep < -1e-9 {
                assert!(got.is_some_and(|o| o.volume > 0.0), "k = {k}: overlapping by {} but no overlap", -sep);
                overlapping += 1;
            }
        }
        assert!(separated > 500 && overlapping > 500, "{separated} {overlapping}");
    }

    /// The exact-count instantiations (tetrahedron, cube, octahedron) against the general one,
    /// on random poses plus near-parallel (rotation within 10^-(0..15) of the identity, or of a
    /// half-turn that makes two faces opposite) and touching ones (such faces within
    /// ±10^-(6..15) of contact): volume and gradients to 1e-13 relative (they are in fact
    /// bit-identical, the same expressions in the same order), face masks and V = 0 equal.
    #[test]
    fn exact_count_kernels_agree_with_the_general_one() {
        use crate::{Shape, ShapeKind};
        let mut g = Lcg(17);
        let tol = OverlapTol::default();
        let oct = Shape::new(ShapeKind::Octahedral { s: 0.0 }).unwrap().polyhedron().unwrap().clone();
        let tet = Shape::new(ShapeKind::Tetrahedron).unwrap().polyhedron().unwrap().clone();
        let shapes = [tet, tetra(), cube(), oct];
        assert_eq!(shapes.iter().map(|p| p.uniform_face_len).collect::<Vec<_>>(), [3, 3, 4, 3]);
        let (mut hits, mut zero, mut touching, mut identical) = (0, 0, 0, 0);
        let n_cases = 40000; // 20000 tetrahedron pairs (two tetrahedra), 10000 each of cube, octahedron
        for k in 0..n_cases {
            let p = &shapes[k % 4];
            let axis = V3::new(g.next(), g.next(), g.next());
            let lateral = V3::new(g.next(), g.next(), g.next()) * 0.3;
            let (r, t) = match (k / 4) % 4 {
                // Generic pose.
                0 | 1 => (*Rotation3::from_scaled_axis(axis * 3.0).matrix(), V3::new(g.next(), g.next(), g.next()) * p.circumradius * 1.6),
                // Nearly the same orientation: faces nearly parallel, same normals.
                2 => {
                    let tilt = 10f64.powf(-7.5 * (g.next() + 1.0));
                    (*Rotation3::from_scaled_axis(axis.normalize() * tilt).matrix(), lateral * p.circumradius)
                }
                // Face 0 of B (nearly) opposite face 0 of A, nearly touching: a half-turn about
                // an axis perpendicular to n_0, tilted by 10^-(0..15), then t along n_0 at a
                // distance d_0 + d'_0 (1 ± 10^-(6..15)).
                _ => {
                    let n0 = p.planes[0].n;
                    let perp = n0.cross(&axis).normalize();
                    let tilt = 10f64.powf(-7.5 * (g.next() + 1.0));
                    let r = Rotation3::from_scaled_axis(axis.normalize() * tilt) * Rotation3::from_scaled_axis(perp * std::f64::consts::PI);
                    let r = *r.matrix();
                    let eps = g.next().signum() * 10f64.powf(-6.0 - 4.5 * (g.next() + 1.0));
                    // B's plane 0 (normal ≈ -n0) passes through ≈ t - d_0 n0; A's is n0·x = d_0.
                    let lat = lateral - n0 * n0.dot(&lateral);
                    (r, n0 * (2.0 * p.planes[0].d * (1.0 + eps)) + lat * 0.5 * p.inradius)
                }
            };
            let general = kernel::<MAX_FACES, MAX_VERTS, MAX_POLY, false>(p, p, &r, &t, &tol).unwrap();
            let exact = match (p.planes.len(), p.vertices.len()) {
                (4, 4) => kernel::<4, 4, 7, true>(p, p, &r, &t, &tol),
                (6, 8) => kernel::<6, 8, 10, true>(p, p, &r, &t, &tol),
                _ => kernel::<8, 6, 11, true>(p, p, &r, &t, &tol),
            }
            .unwrap();
            match (general, exact) {
                (None, None) => zero += 1,
                (Some((a, sa)), Some((b, sb))) => {
                    hits += 1;
                    // Shallow overlaps of the nearly touching faces.
                    touching += ((k / 4) % 4 == 3 && a.volume < 1e-4 * p.volume) as usize;
                    let close = |x: f64, y: f64, scale: f64| (x - y).abs() <= 1e-13 * scale;
                    let vs = a.volume.abs().max(1e-300);
                    assert!(close(a.volume, b.volume, vs), "k = {k}: V {} vs {}", a.volume, b.volume);
                    let gs = a.dv_dr_a.norm() + a.dv_dtheta_a.norm() + a.dv_dtheta_b.norm() + 1e-300;
                    for (x, y) in [(a.dv_dr_a, b.dv_dr_a), (a.dv_dtheta_a, b.dv_dtheta_a), (a.dv_dtheta_b, b.dv_dtheta_b), (sa, sb)] {
                        assert!((x - y).norm() <= 1e-13 * gs, "k = {k}: gradient {x:?} vs {y:?}");
                    }
                    assert_eq!((a.faces_a, a.faces_b), (b.faces_a, b.faces_b), "k = {k}: face masks");
                    identical += (a.volume.to_bits() == b.volume.to_bits() && a.dv_dr_a == b.dv_dr_a && a.dv_dtheta_a == b.dv_dtheta_a && a.dv_dtheta_b == b.dv_dtheta_b) as usize;
                }
                (a, b) => panic!("k = {k}: general {:?} vs exact {:?}", a.map(|o| o.0.volume), b.map(|o| o.0.volume)),
            }
        }
        assert!(hits > n_cases / 4 && zero > n_cases / 10 && touching > n_cases / 20, "{hits} {zero} {touching}");
        // Bit-identical in practice (the same operations); the tolerance above is the contract.
        assert_eq!(identical, hits);
    }

    #[test]
    fn too_many_faces_is_an_error_not_a_panic() {
        // A 40-gonal prism: 42 faces.
        let mut pl: Vec<Plane> = (0..40)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 40.0;
                Plane { n: V3::new(a.cos(), a.sin(), 0.0), d: 1.0 }
            })
            .collect();
        pl.push(Plane { n: V3::z(), d: 1.0 });
        pl.push(Plane { n: -V3::z(), d: 1.0 });
        let prism = Polyhedron::from_planes(&pl).unwrap();
        let p = Pose::new(V3::zeros(), UnitQuaternion::identity());
        let r = poly_poly(&prism, &p, &cube(), &p, &OverlapTol::default());
        assert!(matches!(r, Err(GeomError::UnsupportedPair(..))));
    }
}
