//! Small allocation-free factorisations on preallocated nalgebra storage (fixed or dynamic).
//!
//! nalgebra's `Cholesky::new` consumes its input, which for dynamic sizes means a copy per
//! call; these work in place on buffers owned by a workspace.

use nalgebra::{allocator::Allocator, DefaultAllocator, Dim, Matrix, OMatrix, RawStorage, RawStorageMut};

/// In-place Cholesky factorisation `A = L·Lᵀ` of the symmetric matrix in `a` (only the lower
/// triangle is read). On success the lower triangle holds `L` and the strict upper triangle is
/// zeroed; returns `false` (leaving `a` partly overwritten) when a pivot is not positive.
pub fn cholesky_in_place<D: Dim>(a: &mut OMatrix<f64, D, D>) -> bool
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if !(d > 0.0) {
            return false;
        }
        let ljj = d.sqrt();
        a[(j, j)] = ljj;
        let inv = 1.0 / ljj;
        for i in (j + 1)..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s * inv;
        }
        for i in 0..j {
            a[(i, j)] = 0.0;
        }
    }
    true
}

/// Solves `L·Lᵀ·X = B` in place (`b` becomes `X`), with `l` from [`cholesky_in_place`].
pub fn cholesky_solve_in_place<D: Dim, C: Dim, S>(l: &OMatrix<f64, D, D>, b: &mut Matrix<f64, D, C, S>)
where
    DefaultAllocator: Allocator<D, D>,
    S: RawStorage<f64, D, C> + RawStorageMut<f64, D, C>,
{
    let n = l.nrows();
    for c in 0..b.ncols() {
        // forward: L y = b
        for i in 0..n {
            let mut s = b[(i, c)];
            for k in 0..i {
                s -= l[(i, k)] * b[(k, c)];
            }
            b[(i, c)] = s / l[(i, i)];
        }
        // backward: Lᵀ x = y
        for i in (0..n).rev() {
            let mut s = b[(i, c)];
            for k in (i + 1)..n {
                s -= l[(k, i)] * b[(k, c)];
            }
            b[(i, c)] = s / l[(i, i)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix4, DMatrix};

    #[test]
    fn cholesky_matches_nalgebra() {
        let b = Matrix4::new(4.0, 1.0, 0.5, 0.2, 1.0, 3.0, 0.3, 0.1, 0.5, 0.3, 2.0, 0.4, 0.2, 0.1, 0.4, 1.5);
        let mut l = b;
        assert!(cholesky_in_place(&mut l));
        let reference = b.cholesky().unwrap().l();
        assert!((l - reference).abs().max() < 1e-14);
        let mut x = Matrix4::identity();
        cholesky_solve_in_place(&l, &mut x);
        assert!((x * b - Matrix4::identity()).abs().max() < 1e-13);
        let mut d = DMatrix::from_row_slice(4, 4, b.as_slice());
        assert!(cholesky_in_place(&mut d));
        assert!((d - DMatrix::from_row_slice(4, 4, l.transpose().as_slice())).abs().max() < 1e-15);
    }

    #[test]
    fn cholesky_rejects_indefinite() {
        let mut a = Matrix4::from_diagonal(&nalgebra::Vector4::new(1.0, -1.0, 1.0, 1.0));
        assert!(!cholesky_in_place(&mut a));
    }
}
