//! Neighbour search: which particles lie within the kernel support of each other.
//!
//! A pair `(i, j)`, `i ≠ j`, are neighbours when `|r_ij|² < s²`, with `s` the kernel
//! support and `r_ij` from [`Domain::displacement`] (minimum image on periodic axes).
//! The neighbour list is flat (CSR-like): row `i` is `indices[offsets[i]..offsets[i+1]]`.
//! A particle is never its own neighbour; operators add the self term where it exists.

use crate::domain::{Domain, Vector};

/// Flat neighbour list of the query particles `0..len()`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NeighbourList {
    pub(crate) offsets: Vec<usize>,
    pub(crate) indices: Vec<u32>,
}

impl NeighbourList {
    pub fn new() -> Self {
        Self { offsets: vec![0], indices: Vec::new() }
    }

    /// Number of query particles (rows).
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Neighbours of query particle `i`.
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Total number of (directed) pairs.
    pub fn pair_count(&self) -> usize {
        self.indices.len()
    }

    /// Mean number of neighbours per query particle (self excluded).
    pub fn mean_count(&self) -> f64 {
        if self.is_empty() {
            0.0
        } else {
            self.pair_count() as f64 / self.len() as f64
        }
    }

    /// The same list with each row sorted ascending (for comparisons in tests).
    pub fn sorted(&self) -> Self {
        let mut out = self.clone();
        for i in 0..out.len() {
            out.indices[out.offsets[i]..out.offsets[i + 1]].sort_unstable();
        }
        out
    }
}

/// The O(N²) search, kept as the test oracle for the cell-linked list: rows for the query
/// particles `0..n_query`, candidates among all `positions`, rows sorted ascending.
pub fn brute_force<const D: usize>(
    domain: &Domain<D>,
    positions: &[Vector<D>],
    n_query: usize,
    support: f64,
) -> NeighbourList {
    let support_sq = support * support;
    let mut list = NeighbourList::new();
    for (i, x_i) in positions.iter().enumerate().take(n_query) {
        for (j, x_j) in positions.iter().enumerate() {
            if i != j && domain.displacement(x_i, x_j).norm_squared() < support_sq {
                list.indices.push(j as u32);
            }
        }
        list.offsets.push(list.indices.len());
    }
    list
}
