//! The matrix products of a step: a banded matrix (the beam's K and C) times a vector, a
//! dense row-major matrix (a pre-inverted block) times a vector. Hand-written: nalgebra has
//! no banded storage, and K and C of a Hermitian beam are banded (bandwidth 3), so a dense
//! product would multiply mostly zeros every step.

use nalgebra::DMatrix;

pub(super) fn bandwidth(m: &DMatrix<f64>) -> usize {
    let mut bw = 0;
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            if m[(i, j)] != 0.0 {
                bw = bw.max(i.abs_diff(j));
            }
        }
    }
    bw
}

/// A banded square matrix stored row by row: row i holds columns `lo(i)..lo(i)+len(i)`.
pub(super) struct Band {
    lo: Vec<usize>,
    rows: Vec<Vec<f64>>,
}

impl Band {
    pub(super) fn new(m: &DMatrix<f64>, bw: usize) -> Band {
        let n = m.nrows();
        let mut lo = Vec::with_capacity(n);
        let mut rows = Vec::with_capacity(n);
        for i in 0..n {
            let l = i.saturating_sub(bw);
            let h = (i + bw + 1).min(n);
            lo.push(l);
            rows.push((l..h).map(|j| m[(i, j)]).collect());
        }
        Band { lo, rows }
    }

    /// (M x)_i.
    fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let (row, l) = (&self.rows[i], self.lo[i]);
        row.iter()
            .zip(&x[l..l + row.len()])
            .map(|(a, b)| a * b)
            .sum()
    }

    /// xᵀ M x.
    pub(super) fn quad(&self, x: &[f64]) -> f64 {
        let mut q = 0.0;
        for (i, xi) in x.iter().enumerate().take(self.rows.len()) {
            q += xi * self.row_dot(i, x);
        }
        q
    }

    /// out −= M x.
    pub(super) fn matvec_sub(&self, x: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate().take(self.rows.len()) {
            *o -= self.row_dot(i, x);
        }
    }
}

/// out = M x for a square column-major matrix stored as a slice.
pub(super) fn dense_matvec(m: &[f64], x: &[f64], out: &mut [f64]) {
    let n = x.len();
    out.iter_mut().for_each(|o| *o = 0.0);
    for (j, &xj) in x.iter().enumerate() {
        if xj == 0.0 {
            continue;
        }
        let col = &m[j * n..(j + 1) * n];
        for (o, &mij) in out.iter_mut().zip(col) {
            *o += mij * xj;
        }
    }
}

/// out[off..off+n] = M x[off..off+n] for a row-major n×n slice.
pub(super) fn block_matvec(m: &[f64], x: &[f64], out: &mut [f64], off: usize, n: usize) {
    let xs = &x[off..off + n];
    for i in 0..n {
        let row = &m[i * n..(i + 1) * n];
        out[off + i] = row.iter().zip(xs).map(|(a, b)| a * b).sum();
    }
}

pub(super) fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    m.transpose().as_slice().to_vec()
}
