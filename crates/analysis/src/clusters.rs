//! Face-face clusters and their percolation by lattice winding.
//!
//! The face-face graph (petgraph `UnGraph`): one node per grain, one edge per face-face contact
//! (i, j, n) carrying its lattice shift n (grain j's image at `s_j + n` touches grain i at
//! `s_i`). Clusters are its connected components; a grain without face-face contacts is a
//! cluster of size 1.
//!
//! Percolation (spanning the box is not enough in a periodic system): a breadth-first search
//! from a root places each grain k of a cluster at an image offset o_k (o_root = 0; crossing
//! edge (i, j, n) from i gives o_j = o_i + n). Every edge not in the BFS tree closes a cycle
//! whose net lattice shift is the winding vector w = o_i + n - o_j; a cluster percolates when
//! some cycle winds, w != 0. The windings of a cluster generate a sublattice of Z^3; its rank
//! (0 to 3) says in how many independent lattice directions the cluster is infinite (1: a chain
//! or sheet-free fibre, 2: a layer, 3: a network spanning all directions), and a basis of it
//! (integer vectors, echelon form) names the directions. `percolates_along[k]` is true when the
//! sublattice has a vector with nonzero component along lattice vector a_k.

use petgraph::graph::{NodeIndex, UnGraph};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, VecDeque};

/// One face-face cluster.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Cluster {
    /// Number of grains.
    pub size: usize,
    /// Number of face-face contacts inside it.
    pub n_edges: usize,
    /// Rank of its winding sublattice (0 = finite cluster, 1..3 = percolating).
    pub winding_rank: usize,
    /// A basis of the winding sublattice (integer lattice vectors, echelon form).
    pub winding_basis: Vec<[i64; 3]>,
    /// Whether it winds along lattice vector a_k, k = 0, 1, 2.
    pub percolates_along: [bool; 3],
}

/// The face-face clusters of a packing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Clusters {
    /// All clusters with at least one face-face contact (size >= 2, or a single grain touching
    /// its own image), largest first (ties by smallest grain index).
    pub clusters: Vec<Cluster>,
    /// For each grain, the index into `clusters` of its cluster; `None` for grains without
    /// face-face contacts.
    pub cluster_of: Vec<Option<usize>>,
    /// For each grain, the size of its cluster (1 for isolated grains): the colouring of the
    /// paper's thumbnails.
    pub size_of_grain: Vec<usize>,
    /// Size distribution: (size, number of clusters of that size), sizes ascending, size 1
    /// included.
    pub size_counts: Vec<(usize, usize)>,
    /// Largest cluster size (1 when there are no face-face contacts, 0 for an empty packing).
    pub largest: usize,
    /// Largest cluster size over N.
    pub largest_fraction: f64,
    /// Number of percolating clusters (winding rank >= 1).
    pub n_percolating: usize,
    /// Largest winding rank over all clusters.
    pub max_winding_rank: usize,
}

/// Build the face-face graph of `n` grains from edges (i, j, shift).
pub fn face_face_graph(n: usize, edges: &[(usize, usize, [i32; 3])]) -> UnGraph<(), [i32; 3]> {
    let mut g = UnGraph::with_capacity(n, edges.len());
    for _ in 0..n {
        g.add_node(());
    }
    for &(i, j, s) in edges {
        g.add_edge(NodeIndex::new(i), NodeIndex::new(j), s);
    }
    g
}

/// Reduce integer vectors to the Hermite normal form basis of the lattice they generate
/// (fraction-free: Euclid's algorithm on each column keeps the same integer lattice; then each
/// pivot is positive and the entries above it are reduced into [0, pivot), which makes the
/// basis unique for a given lattice).
pub fn lattice_basis(vectors: &[[i64; 3]]) -> Vec<[i64; 3]> {
    let mut rows: Vec<[i64; 3]> = vectors.iter().copied().filter(|v| *v != [0, 0, 0]).collect();
    let mut basis: Vec<[i64; 3]> = Vec::new();
    for col in 0..3 {
        // Euclid on column `col` among the remaining rows until at most one is nonzero there.
        loop {
            let mut nz: Vec<usize> = (0..rows.len()).filter(|&r| rows[r][col] != 0).collect();
            if nz.len() <= 1 {
                break;
            }
            nz.sort_by_key(|&r| rows[r][col].abs());
            let p = nz[0];
            for &r in &nz[1..] {
                let f = rows[r][col] / rows[p][col];
                let pivot = rows[p];
                for (x, y) in rows[r].iter_mut().zip(pivot) {
                    *x -= f * y;
                }
            }
        }
        if let Some(p) = (0..rows.len()).find(|&r| rows[r][col] != 0) {
            let mut v = rows.swap_remove(p);
            if v[col] < 0 {
                v = [-v[0], -v[1], -v[2]];
            }
            for b in basis.iter_mut() {
                let f = b[col].div_euclid(v[col]);
                for c in 0..3 {
                    b[c] -= f * v[c];
                }
            }
            basis.push(v);
        }
        rows.retain(|v| *v != [0, 0, 0]);
    }
    basis
}

/// Connected components of the face-face graph with their winding sublattices.
pub fn clusters(graph: &UnGraph<(), [i32; 3]>) -> Clusters {
    let n = graph.node_count();
    let mut comp: Vec<Option<usize>> = vec![None; n];
    let mut offset = vec![[0i64; 3]; n];
    let mut found: Vec<(usize, Cluster, Vec<usize>)> = Vec::new();
    let mut queue = VecDeque::new();
    let mut edge_seen = vec![false; graph.edge_count()];
    for root in 0..n {
        if comp[root].is_some() {
            continue;
        }
        let c = found.len();
        comp[root] = Some(c);
        offset[root] = [0; 3];
        queue.push_back(root);
        let mut members = vec![root];
        let mut windings = Vec::new();
        let mut n_edges = 0;
        while let Some(a) = queue.pop_front() {
            for e in graph.edges(NodeIndex::new(a)) {
                use petgraph::visit::EdgeRef;
                let id = e.id().index();
                if edge_seen[id] {
                    continue;
                }
                edge_seen[id] = true;
                n_edges += 1;
                // Orient the stored edge (i -> j, shift n) from a.
                let (i, j) = graph.edge_endpoints(e.id()).expect("edge of this graph");
                let n_ij = *e.weight();
                let (b, shift) = if i.index() == a {
                    (j.index(), n_ij.map(i64::from))
                } else {
                    (i.index(), n_ij.map(|v| -i64::from(v)))
                };
                let ob =
                    [offset[a][0] + shift[0], offset[a][1] + shift[1], offset[a][2] + shift[2]];
                match comp[b] {
                    None => {
                        comp[b] = Some(c);
                        offset[b] = ob;
                        members.push(b);
                        queue.push_back(b);
                    }
                    Some(_) => {
                        let w = [ob[0] - offset[b][0], ob[1] - offset[b][1], ob[2] - offset[b][2]];
                        if w != [0, 0, 0] {
                            windings.push(w);
                        }
                    }
                }
            }
        }
        let basis = lattice_basis(&windings);
        let mut along = [false; 3];
        for v in &basis {
            for k in 0..3 {
                along[k] |= v[k] != 0;
            }
        }
        let cl = Cluster {
            size: members.len(),
            n_edges,
            winding_rank: basis.len(),
            winding_basis: basis,
            percolates_along: along,
        };
        found.push((root, cl, members));
    }
    let mut size_of_grain = vec![0; n];
    let mut hist: BTreeMap<usize, usize> = BTreeMap::new();
    for (_, cl, members) in &found {
        *hist.entry(cl.size).or_default() += 1;
        for &m in members {
            size_of_grain[m] = cl.size;
        }
    }
    // Keep clusters with a face-face contact (size >= 2, or one grain touching its own image),
    // largest first; the root (smallest index) breaks ties.
    let mut big: Vec<(usize, Cluster, Vec<usize>)> =
        found.into_iter().filter(|(_, cl, _)| cl.n_edges > 0).collect();
    big.sort_by(|a, b| b.1.size.cmp(&a.1.size).then(a.0.cmp(&b.0)));
    let mut cluster_of = vec![None; n];
    for (k, (_, _, members)) in big.iter().enumerate() {
        for &m in members {
            cluster_of[m] = Some(k);
        }
    }
    let clusters: Vec<Cluster> = big.into_iter().map(|(_, cl, _)| cl).collect();
    let largest = clusters.first().map_or(if n > 0 { 1 } else { 0 }, |c| c.size);
    Clusters {
        n_percolating: clusters.iter().filter(|c| c.winding_rank > 0).count(),
        max_winding_rank: clusters.iter().map(|c| c.winding_rank).max().unwrap_or(0),
        largest,
        largest_fraction: if n > 0 { largest as f64 / n as f64 } else { 0.0 },
        size_counts: hist.into_iter().collect(),
        size_of_grain,
        cluster_of,
        clusters,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chain_that_wraps_percolates() {
        // 4 grains along a_0 at s_x = 0, 0.25, 0.5, 0.75; the last touches the image of the
        // first at s_x = 1: a ring around the torus.
        let edges =
            vec![(0, 1, [0, 0, 0]), (1, 2, [0, 0, 0]), (2, 3, [0, 0, 0]), (3, 0, [1, 0, 0])];
        let c = clusters(&face_face_graph(5, &edges));
        assert_eq!(c.clusters.len(), 1);
        let cl = &c.clusters[0];
        assert_eq!((cl.size, cl.n_edges, cl.winding_rank), (4, 4, 1));
        assert_eq!(cl.winding_basis, vec![[1, 0, 0]]);
        assert_eq!(cl.percolates_along, [true, false, false]);
        assert_eq!(c.size_of_grain, vec![4, 4, 4, 4, 1]);
        assert_eq!(c.size_counts, vec![(1, 1), (4, 1)]);
        assert_eq!((c.n_percolating, c.largest), (1, 4));
        // edge stored the other way round: same result
        let edges =
            vec![(1, 0, [0, 0, 0]), (1, 2, [0, 0, 0]), (3, 2, [0, 0, 0]), (0, 3, [-1, 0, 0])];
        assert_eq!(
            clusters(&face_face_graph(4, &edges)).clusters[0].winding_basis,
            vec![[1, 0, 0]]
        );
    }

    #[test]
    fn chain_that_spans_the_box_without_wrapping_does_not_percolate() {
        // Same chain from s_x = 0 to 0.95 (spans the box) but the ends are not joined; and a
        // closed loop inside the cell whose shifts cancel (goes out through one face and back
        // in through it).
        let span = vec![(0, 1, [0, 0, 0]), (1, 2, [0, 0, 0]), (2, 3, [0, 0, 0])];
        let c = clusters(&face_face_graph(4, &span));
        assert_eq!((c.clusters[0].size, c.clusters[0].winding_rank, c.n_percolating), (4, 0, 0));
        let back = vec![(0, 1, [1, 0, 0]), (1, 2, [0, 0, 0]), (2, 0, [-1, 0, 0])];
        let c = clusters(&face_face_graph(3, &back));
        assert_eq!(c.clusters[0].winding_rank, 0);
        assert_eq!(c.clusters[0].percolates_along, [false; 3]);
    }

    #[test]
    fn self_image_contacts_and_rank_three() {
        // A grain touching its own image along a_2 percolates along a_2 by itself.
        let c = clusters(&face_face_graph(1, &[(0, 0, [0, 0, 1])]));
        assert_eq!(c.clusters[0].winding_basis, vec![[0, 0, 1]]);
        // windings (1,1,0), (1,-1,0), (0,0,2): rank 3; the lattice they generate has basis
        // (1,1,0), (0,2,0), (0,0,2) in echelon form.
        let edges =
            vec![(0, 1, [0, 0, 0]), (1, 0, [1, 1, 0]), (0, 1, [1, -1, 0]), (1, 1, [0, 0, 2])];
        let c = clusters(&face_face_graph(2, &edges));
        let cl = &c.clusters[0];
        assert_eq!(cl.winding_rank, 3);
        assert_eq!(cl.percolates_along, [true; 3]);
        assert_eq!(cl.winding_basis, vec![[1, 1, 0], [0, 2, 0], [0, 0, 2]]);
    }

    /// Pins rank 2 (a layer), worked by hand. Cluster A: four grains on a 2 x 2 periodic square
    /// grid in the (a_0, a_1) plane (0 at (0, 0), 1 at (1/2, 0), 2 at (0, 1/2), 3 at (1/2, 1/2)),
    /// each joined to its right and upper neighbour, wrapping through the cell faces: 8 edges, 3
    /// in the BFS tree, 5 cycles winding (1,0,0) twice, (0,1,0) twice and one plaquette 0; basis
    /// (1,0,0), (0,1,0). Cluster B: grains 4, 5 with windings (1,0,1) (the 4-5-4 cycle) and
    /// (0,0,2) (4 touching its own image): the lattice they generate has echelon basis
    /// (1,0,1), (0,0,2), rank 2, along a_0 and a_2 only. Grain 6 is isolated.
    #[test]
    fn layers_have_rank_two() {
        let edges = vec![
            (0, 1, [0, 0, 0]),
            (1, 0, [1, 0, 0]),
            (2, 3, [0, 0, 0]),
            (3, 2, [1, 0, 0]),
            (0, 2, [0, 0, 0]),
            (2, 0, [0, 1, 0]),
            (1, 3, [0, 0, 0]),
            (3, 1, [0, 1, 0]),
            (4, 5, [0, 0, 0]),
            (5, 4, [1, 0, 1]),
            (4, 4, [0, 0, 2]),
        ];
        let c = clusters(&face_face_graph(7, &edges));
        assert_eq!(c.clusters.len(), 2);
        let a = &c.clusters[0];
        assert_eq!((a.size, a.n_edges, a.winding_rank), (4, 8, 2));
        assert_eq!(a.winding_basis, vec![[1, 0, 0], [0, 1, 0]]);
        assert_eq!(a.percolates_along, [true, true, false]);
        let b = &c.clusters[1];
        assert_eq!((b.size, b.n_edges, b.winding_rank), (2, 3, 2));
        assert_eq!(b.winding_basis, vec![[1, 0, 1], [0, 0, 2]]);
        assert_eq!(b.percolates_along, [true, false, true]);
        assert_eq!(c.cluster_of, vec![Some(0), Some(0), Some(0), Some(0), Some(1), Some(1), None]);
        assert_eq!(c.size_counts, vec![(1, 1), (2, 1), (4, 1)]);
        assert_eq!((c.n_percolating, c.max_winding_rank, c.largest), (2, 2, 4));
        assert!((c.largest_fraction - 4.0 / 7.0).abs() < 1e-15);
    }

    #[test]
    fn basis_of_dependent_windings() {
        assert_eq!(lattice_basis(&[[2, 0, 0], [3, 0, 0]]), vec![[1, 0, 0]]);
        assert_eq!(lattice_basis(&[[1, 1, 0], [2, 2, 0], [-1, -1, 0]]), vec![[1, 1, 0]]);
        assert_eq!(lattice_basis(&[[0, 0, 0]]), Vec::<[i64; 3]>::new());
    }
}
