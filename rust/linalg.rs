//! Small dense kernels that work in caller-owned storage, so that the hot loop does not
//! allocate (nalgebra's decompositions take ownership and allocate their results).

use nalgebra::{DMatrix, DVector, Matrix6, Vector6};

/// Overwrites the lower triangle of `a` (n x n, symmetric positive definite) with its
/// Cholesky factor `L` (`a = L L^T`); the strict upper triangle is left untouched.
/// Returns the index of the first non-positive pivot if `a` is not positive definite.
pub fn cholesky_in_place(a: &mut DMatrix<f64>) -> Result<(), usize> {
    let n = a.nrows();
    cholesky_slice(a.as_mut_slice(), n)
}

/// Calls `$f` with the size as a literal for the sizes of an arm (up to 6 joints), so that
/// each inlined copy has constant loop bounds the compiler unrolls and checks once, and
/// with the size as a variable beyond.
macro_rules! for_small_sizes {
    ($f:expr, $n:expr, $($arg:expr),*) => {
        match $n {
            1 => ($f)($($arg,)* 1),
            2 => ($f)($($arg,)* 2),
            3 => ($f)($($arg,)* 3),
            4 => ($f)($($arg,)* 4),
            5 => ($f)($($arg,)* 5),
            6 => ($f)($($arg,)* 6),
            n => ($f)($($arg,)* n),
        }
    };
}
pub(crate) use for_small_sizes;

/// [`cholesky_in_place`] on an `n x n` column-major slice (left-looking).
pub fn cholesky_slice(a: &mut [f64], n: usize) -> Result<(), usize> {
    for_small_sizes!(cholesky_body_plain, n, a)
}

#[inline(always)]
fn cholesky_body_plain(a: &mut [f64], n: usize) -> Result<(), usize> {
    cholesky_body::<false>(a, &mut [], n)
}

/// [`cholesky_slice`] that also writes the reciprocals of the factor's diagonal into
/// `inv_diag` (n). Both scale the column below each pivot by the pivot's reciprocal
/// instead of dividing by the pivot: one division per column instead of one per entry (a
/// division costs several multiplications' time on a single, partly pipelined unit). The
/// closed-chain evaluator factors two mass matrices per evaluation and solves with them
/// twice ([`forward_substitute_inv`], [`back_substitute_inv`]), which together divided
/// about 80 times an evaluation before.
pub fn cholesky_slice_inv(a: &mut [f64], n: usize, inv_diag: &mut [f64]) -> Result<(), usize> {
    for_small_sizes!(cholesky_body_keeping, n, a, inv_diag)
}

#[inline(always)]
fn cholesky_body_keeping(a: &mut [f64], inv_diag: &mut [f64], n: usize) -> Result<(), usize> {
    cholesky_body::<true>(a, inv_diag, n)
}

/// The factorisation of [`cholesky_slice`] and [`cholesky_slice_inv`]; with `KEEP` the
/// pivots' reciprocals go to `inv_diag` (n), without it `inv_diag` is not read or written.
#[inline(always)]
fn cholesky_body<const KEEP: bool>(a: &mut [f64], inv_diag: &mut [f64], n: usize) -> Result<(), usize> {
    let a = &mut a[..n * n];
    // Cut to n up front (one check), as `a`.
    let inv_diag = if KEEP { &mut inv_diag[..n] } else { inv_diag };
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[k * n + j] * a[k * n + j];
        }
        if !(d > 0.0) || !d.is_finite() {
            return Err(j);
        }
        let d = d.sqrt();
        let r = 1.0 / d;
        a[j * n + j] = d;
        if KEEP {
            inv_diag[j] = r;
        }
        for i in (j + 1)..n {
            let mut s = a[j * n + i];
            for k in 0..j {
                s -= a[k * n + i] * a[k * n + j];
            }
            a[j * n + i] = s * r;
        }
    }
    Ok(())
}

/// `1/2 x^T A x = 1/2 |L^T x|^2` for `A = L L^T` from the factor `L` of
/// [`cholesky_slice`] (n x n column-major, lower triangle; the upper is not read): a
/// kinetic energy `1/2 qd^T M qd` from the factor the evaluator leaves, in n(n+1)/2
/// products instead of a pass over the links.
pub fn half_quadratic_from_factor(l: &[f64], n: usize, x: &[f64]) -> f64 {
    for_small_sizes!(half_quadratic_body, n, l, x)
}

#[inline(always)]
fn half_quadratic_body(l: &[f64], x: &[f64], n: usize) -> f64 {
    let x = &x[..n];
    let mut sum = 0.0;
    for (j, col) in l[..n * n].chunks_exact(n).enumerate() {
        // (L^T x)_j: column j of L from the diagonal down, against x from j.
        let y: f64 = col[j..].iter().zip(&x[j..]).map(|(a, b)| a * b).sum();
        sum += y * y;
    }
    0.5 * sum
}

/// [`forward_substitute_slice`] with the reciprocals of `L`'s diagonal from
/// [`cholesky_slice_inv`]: multiplications instead of divisions.
pub fn forward_substitute_inv(ls: &[f64], inv_diag: &[f64], n: usize, b: &mut [f64]) {
    for_small_sizes!(forward_inv_body, n, ls, inv_diag, b)
}

#[inline(always)]
fn forward_inv_body(ls: &[f64], inv_diag: &[f64], b: &mut [f64], n: usize) {
    let b = &mut b[..n];
    let inv_diag = &inv_diag[..n];
    for (k, col) in ls[..n * n].chunks_exact(n).enumerate() {
        let yk = b[k] * inv_diag[k];
        b[k] = yk;
        for (bi, lik) in b[k + 1..].iter_mut().zip(&col[k + 1..]) {
            *bi -= lik * yk;
        }
    }
}

/// [`back_substitute_slice`] with the reciprocals of `L`'s diagonal from
/// [`cholesky_slice_inv`].
pub fn back_substitute_inv(ls: &[f64], inv_diag: &[f64], n: usize, y: &mut [f64]) {
    for_small_sizes!(back_inv_body, n, ls, inv_diag, y)
}

#[inline(always)]
fn back_inv_body(ls: &[f64], inv_diag: &[f64], y: &mut [f64], n: usize) {
    let y = &mut y[..n];
    let inv_diag = &inv_diag[..n];
    for (i, col) in ls[..n * n].chunks_exact(n).enumerate().rev() {
        let dot: f64 = y[i + 1..].iter().zip(&col[i + 1..]).map(|(x, l)| x * l).sum();
        y[i] = (y[i] - dot) * inv_diag[i];
    }
}

/// [`forward_substitute_inv`] on six right-hand sides at once, kept as rows: `L Z = B`
/// for `B` (n x 6) given transposed in `bt` (6 x n column-major, column r is row r of
/// `B`), `Z^T` written to `zt` (the same shape). Row by row of Z
/// (`z_k = (b_k - sum_{r<k} L_kr z_r) / L_kk`, the subtractions in the order of r, as
/// [`forward_substitute_inv`] takes them), every step on whole 6-vectors, reading `B`
/// once: the closed-chain evaluator's `Z = L^-1 Phi^T` for each arm.
pub fn forward_substitute_rows6_inv_from(ls: &[f64], inv_diag: &[f64], n: usize, bt: &[f64], zt: &mut [f64]) {
    for_small_sizes!(forward_rows6_body, n, ls, inv_diag, bt, zt)
}

#[inline(always)]
fn forward_rows6_body(ls: &[f64], inv_diag: &[f64], bt: &[f64], zt: &mut [f64], n: usize) {
    let (ls, inv_diag, bt, zt) = (&ls[..n * n], &inv_diag[..n], &bt[..6 * n], &mut zt[..6 * n]);
    for k in 0..n {
        let (done, rest) = zt.split_at_mut(6 * k);
        let mut zk = [0.0; 6];
        zk.copy_from_slice(&bt[6 * k..6 * k + 6]);
        for (r, zr) in done.chunks_exact(6).enumerate() {
            // L_kr: row k of column r (column-major).
            let lkr = ls[r * n + k];
            for (a, b) in zk.iter_mut().zip(zr) {
                *a -= lkr * b;
            }
        }
        let inv = inv_diag[k];
        for (out, a) in rest[..6].iter_mut().zip(&zk) {
            *out = a * inv;
        }
    }
}

/// Cholesky factor of a symmetric positive definite 6 x 6 matrix with the reciprocals of
/// its diagonal: the factor of the evaluator's `S = Phi M^-1 Phi^T` and of the
/// projection's `Phi Phi^T`, factored once and solved with once or twice by
/// multiplications (nalgebra's `Cholesky::solve` divides by the diagonal at every solve;
/// its factorisation of a fixed 6 x 6, which this keeps, is fully unrolled and cheaper
/// than a loop over a slice).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cholesky6 {
    /// `L`, lower triangle (zero above).
    pub l: Matrix6<f64>,
    /// `1 / L_ii`.
    pub inv_diag: [f64; 6],
}

impl Cholesky6 {
    /// The factor of the matrix whose lower triangle is `s` (the strict upper part is not
    /// read: what [`gram_lower6`] builds); `None` if it is not positive definite.
    pub fn new(s: &Matrix6<f64>) -> Option<Cholesky6> {
        let l = s.cholesky()?.unpack();
        Some(Cholesky6 { l, inv_diag: [0, 1, 2, 3, 4, 5].map(|i| 1.0 / l[(i, i)]) })
    }

    /// `L L^T x = b`, in place.
    pub fn solve_mut(&self, b: &mut Vector6<f64>) {
        forward_inv_body(self.l.as_slice(), &self.inv_diag, b.as_mut_slice(), 6);
        back_inv_body(self.l.as_slice(), &self.inv_diag, b.as_mut_slice(), 6);
    }

    /// `L L^T x = b`.
    pub fn solve(&self, b: &Vector6<f64>) -> Vector6<f64> {
        let mut x = *b;
        self.solve_mut(&mut x);
        x
    }
}

/// `S = sum_c z_c z_c^T` over the 6-vectors `cols` (contiguous, `6 x N` column-major),
/// lower triangle only: what a Cholesky factorisation reads (nalgebra's reads the lower
/// triangle; the strict upper part is left zero). 21 products a column instead of a
/// full outer product's 36.
pub fn gram_lower6(cols: &[f64]) -> Matrix6<f64> {
    let mut s = Matrix6::zeros();
    for z in cols.chunks_exact(6) {
        for c in 0..6 {
            for r in c..6 {
                s[(r, c)] += z[r] * z[c];
            }
        }
    }
    s
}

/// Solves `L y = b` in place (`b` becomes `y`), `L` the factor of [`cholesky_in_place`].
pub fn forward_substitute(l: &DMatrix<f64>, b: &mut [f64]) {
    forward_substitute_slice(l.as_slice(), l.nrows(), b);
}

/// [`forward_substitute`] with `L` an `n x n` column-major slice. Column-oriented: it
/// walks columns of `L`, contiguous in storage.
pub fn forward_substitute_slice(ls: &[f64], n: usize, b: &mut [f64]) {
    for_small_sizes!(forward_body, n, ls, b)
}

#[inline(always)]
fn forward_body(ls: &[f64], b: &mut [f64], n: usize) {
    let b = &mut b[..n];
    for (k, col) in ls[..n * n].chunks_exact(n).enumerate() {
        let yk = b[k] / col[k];
        b[k] = yk;
        for (bi, lik) in b[k + 1..].iter_mut().zip(&col[k + 1..]) {
            *bi -= lik * yk;
        }
    }
}

/// Solves `L^T x = y` in place (`y` becomes `x`): row i of `L^T` is column i of `L`.
pub fn back_substitute(l: &DMatrix<f64>, y: &mut [f64]) {
    back_substitute_slice(l.as_slice(), l.nrows(), y);
}

/// [`back_substitute`] with `L` an `n x n` column-major slice.
pub fn back_substitute_slice(ls: &[f64], n: usize, y: &mut [f64]) {
    for_small_sizes!(back_body, n, ls, y)
}

#[inline(always)]
fn back_body(ls: &[f64], y: &mut [f64], n: usize) {
    let y = &mut y[..n];
    for (i, col) in ls[..n * n].chunks_exact(n).enumerate().rev() {
        let dot: f64 = y[i + 1..].iter().zip(&col[i + 1..]).map(|(x, l)| x * l).sum();
        y[i] = (y[i] - dot) / col[i];
    }
}

/// Solves `L L^T x = b` in place (`b` becomes `x`) with the factor of [`cholesky_in_place`].
pub fn cholesky_solve_in_place(l: &DMatrix<f64>, b: &mut [f64]) {
    forward_substitute(l, b);
    back_substitute(l, b);
}

/// Solves `L L^T X = B` in place, column by column.
pub fn cholesky_solve_matrix_in_place(l: &DMatrix<f64>, b: &mut DMatrix<f64>) {
    for c in 0..b.ncols() {
        let col = b.column_mut(c);
        // Columns of a DMatrix are contiguous.
        let s = col.data.into_slice_mut();
        cholesky_solve_in_place(l, s);
    }
}

/// Copies `src` into `dst` (same shape) without allocating.
#[inline]
pub fn copy_into(dst: &mut DMatrix<f64>, src: &DMatrix<f64>) {
    dst.copy_from(src);
}

/// `y = A x` into preallocated `y`.
#[inline]
pub fn mat_vec(a: &DMatrix<f64>, x: &DVector<f64>, y: &mut DVector<f64>) {
    a.mul_to(x, y);
}

/// LU factorisation with partial pivoting of the square `a`, in place (`L` unit lower
/// below the diagonal, `U` on and above it); `perm` (n) receives the row order.
/// Fails with the column index of a pivot below `tol * max|a|`. Column-oriented (the
/// elimination walks contiguous columns of nalgebra's column-major storage).
pub fn lu_in_place(a: &mut DMatrix<f64>, perm: &mut [usize], tol: f64) -> Result<(), usize> {
    let n = a.nrows();
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(f64::MIN_POSITIVE);
    for (i, p) in perm.iter_mut().enumerate() {
        *p = i;
    }
    for k in 0..n {
        let mut piv = k;
        let mut best = a[(k, k)].abs();
        for i in (k + 1)..n {
            if a[(i, k)].abs() > best {
                best = a[(i, k)].abs();
                piv = i;
            }
        }
        if !(best > tol * scale) {
            return Err(k);
        }
        if piv != k {
            a.swap_rows(k, piv);
            perm.swap(k, piv);
        }
        let data = a.as_mut_slice();
        let (left, right) = data.split_at_mut((k + 1) * n);
        let colk = &mut left[k * n..(k + 1) * n];
        let d = colk[k];
        for l in colk[k + 1..].iter_mut() {
            *l /= d;
        }
        let colk = &left[k * n..(k + 1) * n];
        for colj in right.chunks_exact_mut(n) {
            let u = colj[k];
            if u != 0.0 {
                for (x, l) in colj[k + 1..].iter_mut().zip(&colk[k + 1..]) {
                    *x -= l * u;
                }
            }
        }
    }
    Ok(())
}

/// Solves `A x = b` with the factors of [`lu_in_place`]; `work` (n) is scratch, `b` becomes `x`.
pub fn lu_solve_in_place(lu: &DMatrix<f64>, perm: &[usize], b: &mut [f64], work: &mut [f64]) {
    let n = lu.nrows();
    let s = lu.as_slice();
    let y = &mut work[..n];
    for i in 0..n {
        y[i] = b[perm[i]];
    }
    // L y = P b (unit diagonal), column by column.
    for k in 0..n {
        let col = &s[k * n..(k + 1) * n];
        let yk = y[k];
        if yk != 0.0 {
            for (yi, l) in y[k + 1..].iter_mut().zip(&col[k + 1..]) {
                *yi -= l * yk;
            }
        }
    }
    // U x = y, column by column from the last.
    for k in (0..n).rev() {
        let col = &s[k * n..(k + 1) * n];
        let xk = y[k] / col[k];
        y[k] = xk;
        for (yi, u) in y[..k].iter_mut().zip(&col[..k]) {
            *yi -= u * xk;
        }
    }
    b[..n].copy_from_slice(y);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lower triangle of `Z Z^T` against nalgebra's dense product, and nalgebra's
    /// Cholesky factor of it (the strict upper part zero) against the factor of the full
    /// symmetric matrix: the same factor, which is what the evaluator relies on.
    #[test]
    fn gram_lower6_is_the_lower_half_of_z_z_transpose() {
        let mut rng = crate::kinematics::tests::Rng(42);
        for n in [6, 10, 12] {
            let z = nalgebra::Matrix6xX::<f64>::from_iterator(n, (0..6 * n).map(|_| rng.uniform(-1.0, 1.0)));
            let s = gram_lower6(z.as_slice());
            let full = &z * z.transpose();
            for c in 0..6 {
                for r in 0..6 {
                    if r >= c {
                        assert!((s[(r, c)] - full[(r, c)]).abs() < 1e-14, "n = {n} ({r}, {c})");
                    } else {
                        assert_eq!(s[(r, c)], 0.0);
                    }
                }
            }
            let l_lower = s.cholesky().unwrap().unpack();
            let l_full = full.cholesky().unwrap().unpack();
            assert!((l_lower - l_full).norm() < 1e-13, "n = {n}");
        }
    }

    /// `1/2 x^T A x` from the factor of [`cholesky_slice_inv`] against the dense product
    /// with `A` itself, on random SPD matrices of sizes 1 to 7 (the arms' and beyond the
    /// literal sizes); the factor's upper triangle (A's, left in place) is not read.
    #[test]
    fn half_quadratic_from_the_factor_is_half_x_a_x() {
        let mut rng = crate::kinematics::tests::Rng(23);
        for n in 1..=7 {
            for _ in 0..5 {
                let b = nalgebra::DMatrix::<f64>::from_fn(n, n, |_, _| rng.uniform(-1.0, 1.0));
                let a = &b * b.transpose() + nalgebra::DMatrix::<f64>::identity(n, n) * 0.1;
                let x = nalgebra::DVector::<f64>::from_fn(n, |_, _| rng.uniform(-2.0, 2.0));
                let want = 0.5 * x.dot(&(&a * &x));
                let mut l = a.clone();
                let mut inv = vec![0.0; n];
                cholesky_slice_inv(l.as_mut_slice(), n, &mut inv).unwrap();
                let got = half_quadratic_from_factor(l.as_slice(), n, x.as_slice());
                assert!((got - want).abs() < 1e-13 * (1.0 + want.abs()), "n = {n}: {got} vs {want}");
            }
        }
    }

    /// The factor with reciprocal pivots against nalgebra's Cholesky (the factor and the
    /// solution of a system, on random SPD matrices of the arms' sizes and 6 x 6), the
    /// reciprocals against the diagonal, and the first non-positive pivot reported.
    #[test]
    fn cholesky_with_reciprocal_pivots_is_the_cholesky_factor() {
        let mut rng = crate::kinematics::tests::Rng(17);
        for n in 1..=7 {
            for _ in 0..5 {
                let g = DMatrix::<f64>::from_fn(n, n + 2, |_, _| rng.uniform(-1.0, 1.0));
                let a = &g * g.transpose() + DMatrix::identity(n, n) * 0.1;
                let reference = a.clone().cholesky().unwrap();
                let mut l = a.clone();
                let mut inv = vec![0.0; n];
                cholesky_slice_inv(l.as_mut_slice(), n, &mut inv).unwrap();
                let lr = reference.l();
                for c in 0..n {
                    assert!((inv[c] * l[(c, c)] - 1.0).abs() < 1e-15);
                    for r in c..n {
                        assert!((l[(r, c)] - lr[(r, c)]).abs() < 1e-13, "n = {n} ({r}, {c})");
                    }
                }
                let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
                let mut x = b.clone();
                forward_substitute_inv(l.as_slice(), &inv, n, &mut x);
                back_substitute_inv(l.as_slice(), &inv, n, &mut x);
                let expected = reference.solve(&DVector::from_column_slice(&b));
                assert!((DVector::from_column_slice(&x) - &expected).norm() < 1e-12 * (1.0 + expected.norm()), "n = {n}");
                // Six right-hand sides kept as rows: L Z = B with B^T (6 x n) in place,
                // against nalgebra's triangular solve with the reference factor.
                let bt = nalgebra::Matrix6xX::<f64>::from_fn(n, |r, c| ((r * 7 + c * 3) as f64 * 0.37).cos());
                let mut zt = nalgebra::Matrix6xX::<f64>::zeros(n);
                forward_substitute_rows6_inv_from(l.as_slice(), &inv, n, bt.as_slice(), zt.as_mut_slice());
                let z = lr.solve_lower_triangular(&bt.transpose()).unwrap();
                assert!((zt.transpose() - &z).amax() < 1e-12 * (1.0 + z.amax()), "rows, n = {n}");
                if n == 6 {
                    let mut lower = Matrix6::<f64>::zeros();
                    for c in 0..6 {
                        for r in c..6 {
                            lower[(r, c)] = a[(r, c)];
                        }
                    }
                    let ch = Cholesky6::new(&lower).unwrap();
                    let x6 = ch.solve(&Vector6::from_column_slice(&b));
                    assert!((DVector::from_column_slice(x6.as_slice()) - &expected).norm() < 1e-12 * (1.0 + expected.norm()));
                    assert!((ch.l - Matrix6::from_column_slice(lr.as_slice())).norm() < 1e-13);
                }
            }
        }
        let mut bad = [1.0, 2.0, 2.0, 1.0];
        assert_eq!(cholesky_slice_inv(&mut bad, 2, &mut [0.0; 2]), Err(1));
        let mut not_pd = Matrix6::<f64>::identity();
        not_pd[(4, 4)] = -1.0;
        assert!(Cholesky6::new(&not_pd).is_none());
        not_pd[(4, 4)] = f64::NAN;
        assert!(Cholesky6::new(&not_pd).is_none());
    }

    #[test]
    fn cholesky_solves_a_spd_system() {
        let b = DMatrix::from_row_slice(3, 3, &[2.0, 0.3, -0.1, 0.3, 1.5, 0.2, -0.1, 0.2, 1.0]);
        let mut l = b.clone();
        cholesky_in_place(&mut l).unwrap();
        let mut x = vec![1.0, -2.0, 0.5];
        cholesky_solve_in_place(&l, &mut x);
        let r = &b * DVector::from_vec(x) - DVector::from_vec(vec![1.0, -2.0, 0.5]);
        assert!(r.norm() < 1e-14);
        let mut bad = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert_eq!(cholesky_in_place(&mut bad), Err(1));
    }

    #[test]
    fn lu_solves_a_general_system_and_detects_singularity() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 1.0, 1.0, -1.0, 0.5, 3.0, 0.2, -2.0]);
        let mut lu = a.clone();
        let mut perm = [0usize; 3];
        lu_in_place(&mut lu, &mut perm, 1e-14).unwrap();
        let mut x = [1.0, 2.0, 3.0];
        let mut w = [0.0; 3];
        lu_solve_in_place(&lu, &perm, &mut x, &mut w);
        let r = &a * DVector::from_row_slice(&x) - DVector::from_row_slice(&[1.0, 2.0, 3.0]);
        assert!(r.norm() < 1e-14);
        let mut sing = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]);
        assert!(lu_in_place(&mut sing, &mut [0, 0], 1e-12).is_err());
    }
}
