//! Torque distribution (the paper's eq. 36, DESIGN.md §3.5, §3.11): the joint torques
//! of both arms that produce a generalised object force, from the object-space model's
//! `B`, and the torque directions that only squeeze the plate.

use nalgebra::DMatrix;

use crate::error::{check_vector, Error, Result};
use crate::linalg;
use crate::object_model::ObjectModelData;

/// Torque distribution, eq. (36) read as DESIGN.md §3.5: the joint torques (n1 + n2) of
/// least weighted norm `tau^T W tau` that produce the generalised object force
/// `tau_bar` (k), `tau = W^-1 B^T (B W^-1 B^T)^-1 tau_bar`. `weights` is the diagonal
/// of W (all ones: the minimum-norm right inverse `B^+`). Writes `out`; no allocation.
pub fn distribute(data: &mut ObjectModelData, tau_bar: &[f64], weights: Option<&[f64]>, out: &mut [f64]) -> Result<()> {
    let (k, nq) = data.b.shape();
    check_vector("tau_bar", tau_bar, k)?;
    if out.len() != nq {
        return Err(Error::Shape {
            what: "torques",
            expected: format!("length {nq}"),
            got: format!("length {}", out.len()),
        });
    }
    if let Some(w) = weights {
        check_vector("weights", w, nq)?;
        if let Some(i) = w.iter().position(|v| !(*v > 0.0)) {
            return Err(Error::InvalidArgument {
                what: "weights",
                reason: format!("must be positive, weights[{i}] = {}", w[i]),
            });
        }
    }
    let singular = || Error::Singular {
        during: "torque distribution",
        detail: "the input map B has lost rank (the arms cannot move the object in some direction)".into(),
    };
    if weights.is_none() {
        let (bs, ls) = (data.b.as_slice(), data.bbt.as_mut_slice());
        let done = match k {
            1 => distribute_fixed::<1>(bs, tau_bar, out, ls),
            2 => distribute_fixed::<2>(bs, tau_bar, out, ls),
            3 => distribute_fixed::<3>(bs, tau_bar, out, ls),
            4 => distribute_fixed::<4>(bs, tau_bar, out, ls),
            5 => distribute_fixed::<5>(bs, tau_bar, out, ls),
            6 => distribute_fixed::<6>(bs, tau_bar, out, ls),
            _ => None,
        };
        if let Some(ok) = done {
            return if ok { Ok(()) } else { Err(singular()) };
        }
    }
    let winv = |c: usize| weights.map_or(1.0, |w| 1.0 / w[c]);
    // On the column-major storage (b[(r, c)] = bs[c k + r]); the Cholesky factorisation
    // reads (and overwrites) the lower triangle only, so only that is formed.
    let bs = data.b.as_slice();
    {
        let gs = data.bbt.as_mut_slice();
        for s in 0..k {
            for r in s..k {
                let mut v = 0.0;
                for (c, col) in bs.chunks_exact(k).enumerate() {
                    v += col[r] * winv(c) * col[s];
                }
                gs[s * k + r] = v;
            }
        }
    }
    linalg::cholesky_in_place(&mut data.bbt).map_err(|_| singular())?;
    let kv = data.kvec.as_mut_slice();
    kv.copy_from_slice(tau_bar);
    linalg::cholesky_solve_in_place(&data.bbt, kv);
    for (c, o) in out.iter_mut().enumerate() {
        let col = &bs[c * k..(c + 1) * k];
        let mut v = 0.0;
        for r in 0..k {
            v += col[r] * kv[r];
        }
        *o = winv(c) * v;
    }
    Ok(())
}

/// [`distribute`] without weights for K free coordinates, in fixed size: the Cholesky
/// factorisation of `B B^T` and the two substitutions of `linalg::cholesky_in_place` and
/// `cholesky_solve_in_place` (whose factor is left in `factor`, K x K by columns, lower
/// triangle, for the squeeze regulation), by the pivots' reciprocals: K divisions, not
/// about K^2. `Some(false)` if `B B^T` is not positive definite.
fn distribute_fixed<const K: usize>(bs: &[f64], tau_bar: &[f64], out: &mut [f64], factor: &mut [f64]) -> Option<bool> {
    // l[i][j], i >= j: B B^T, then its Cholesky factor; inv[j] = 1 / l[j][j].
    let mut l = [[0.0; K]; K];
    let mut inv = [0.0; K];
    for col in bs.chunks_exact(K) {
        for s in 0..K {
            let cs = col[s];
            for r in s..K {
                l[r][s] += col[r] * cs;
            }
        }
    }
    for j in 0..K {
        let mut d = l[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > 0.0) || !d.is_finite() {
            return Some(false);
        }
        let d = d.sqrt();
        l[j][j] = d;
        inv[j] = 1.0 / d;
        for i in j + 1..K {
            let mut s = l[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s * inv[j];
        }
    }
    let mut y = [0.0; K];
    y.copy_from_slice(tau_bar);
    for k in 0..K {
        let yk = y[k] * inv[k];
        y[k] = yk;
        for i in k + 1..K {
            y[i] -= l[i][k] * yk;
        }
    }
    for i in (0..K).rev() {
        let mut dot = 0.0;
        for j in i + 1..K {
            dot += y[j] * l[j][i];
        }
        y[i] = (y[i] - dot) * inv[i];
    }
    for j in 0..K {
        for i in j..K {
            factor[j * K + i] = l[i][j];
        }
    }
    for (col, o) in bs.chunks_exact(K).zip(out.iter_mut()) {
        let mut v = 0.0;
        for r in 0..K {
            v += col[r] * y[r];
        }
        *o = v;
    }
    Some(true)
}


/// Orthonormal basis (n1+n2 x n1+n2-k) of the null space of `B`: torque directions that
/// move nothing and only squeeze the plate (DESIGN.md §3.11). Allocates.
pub fn squeeze_directions(data: &ObjectModelData) -> DMatrix<f64> {
    let b = &data.b;
    let nq = b.ncols();
    let btb = b.transpose() * b;
    let eig = btb.symmetric_eigen();
    let max = eig.eigenvalues.max().max(f64::MIN_POSITIVE);
    let idx: Vec<usize> = (0..nq).filter(|&i| eig.eigenvalues[i] < 1e-12 * max).collect();
    DMatrix::from_fn(nq, idx.len(), |r, c| eig.eigenvectors[(r, idx[c])])
}
