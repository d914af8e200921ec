//! Desired object trajectories on the free coordinates (k of them: `[x, z, roll, pitch]`
//! for the paper pair, DESIGN.md §3.1).
//!
//! The paper moves the plate from `X_o,initial = [0.12 0 0.2 0.15 0 0]` to
//! `X_o,final = [0.15 0 0.1 0.3 0.1 0]` (section 5) without saying how; the rest-to-rest
//! minimum-jerk quintic is the usual choice: zero velocity and acceleration at both ends,
//! so a controller that starts on the path is not kicked by the reference.

use crate::closed_chain::{FreeCoordinates, COORDINATE_NAMES};
use crate::error::{check_vector, Error, Result};

/// Rest-to-rest minimum-jerk motion from `start` to `end` (k each) over `duration` s:
/// `xi_d = start + (end - start) s(t / duration)` with `s(u) = 10 u^3 - 15 u^4 + 6 u^5`.
/// Before 0 it is at `start`, after `duration` at `end`, both at rest.
#[derive(Debug, Clone, PartialEq)]
pub struct Quintic {
    start: Vec<f64>,
    end: Vec<f64>,
    duration: f64,
}

impl Quintic {
    /// Validates: equal lengths, finite entries, a positive finite duration (s).
    pub fn new(start: &[f64], end: &[f64], duration: f64) -> Result<Quintic> {
        check_coordinate_count("trajectory start", start.len())?;
        check_vector("trajectory start", start, start.len())?;
        check_vector("trajectory end", end, start.len())?;
        if !(duration.is_finite() && duration > 0.0) {
            return Err(Error::InvalidArgument {
                what: "trajectory duration",
                reason: format!("must be a positive finite time in s, got {duration}"),
            });
        }
        // The peak jerk, 60 |end - start| / T^3: beyond floating point (a move in 1e-300 s)
        // the samples' rates would be NaN and infinities.
        let delta = start.iter().zip(end).fold(0.0_f64, |m, (a, b)| m.max((b - a).abs()));
        if delta > 0.0 && !(60.0 * delta / (duration * duration * duration)).is_finite() {
            return Err(Error::InvalidArgument {
                what: "trajectory duration",
                reason: format!("{duration:e} s is too short for a move of {delta:.3e}: its accelerations are beyond floating point"),
            });
        }
        Ok(Quintic {
            start: start.to_vec(),
            end: end.to_vec(),
            duration,
        })
    }

    pub fn start(&self) -> &[f64] {
        &self.start
    }

    pub fn end(&self) -> &[f64] {
        &self.end
    }

    /// s
    pub fn duration(&self) -> f64 {
        self.duration
    }

    fn sample(&self, t: f64, xi: &mut [f64], xi_dot: &mut [f64], xi_ddot: &mut [f64]) {
        let d = self.duration;
        let u = (t / d).clamp(0.0, 1.0);
        let (s, sd, sdd) = if t <= 0.0 || t >= d {
            (u, 0.0, 0.0)
        } else {
            let (u2, u3) = (u * u, u * u * u);
            (
                u3 * (10.0 - 15.0 * u + 6.0 * u2),
                30.0 * u2 * (1.0 - 2.0 * u + u2) / d,
                60.0 * u * (1.0 - 3.0 * u + 2.0 * u2) / (d * d),
            )
        };
        for j in 0..self.start.len() {
            let delta = self.end[j] - self.start[j];
            xi[j] = self.start[j] + delta * s;
            xi_dot[j] = delta * sd;
            xi_ddot[j] = delta * sdd;
        }
    }
}

/// Most via-points [`Trajectory::via`] takes: its spline is solved as one dense system
/// of `6 (points - 1)` unknowns.
pub const MAX_VIA_POINTS: usize = 200;

/// How a [`Piecewise`] path was made (for `repr` and reports).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PiecewiseKind {
    /// [`Trajectory::via`]: minimum-jerk spline through via-points, at rest at both ends.
    Via,
    /// [`Trajectory::sampled`]: natural cubic spline through samples.
    Sampled,
    /// [`Trajectory::hermite`]: quintic Hermite segments through samples of position,
    /// velocity and acceleration.
    Hermite,
}

/// A piecewise polynomial path: knots `t_0 < ... < t_m`, on segment i and coordinate j
/// `xi_j(t) = sum_p c[i][j][p] (t - t_i)^p` (degree up to 5), on `[t_0, t_m]` with the
/// segments' derivatives (at the knots themselves too). Before `t_0` it is at its first
/// value and after `t_m` at its last, both at rest (velocity and acceleration zero: a
/// path that does not start or end at rest jumps in velocity there).
#[derive(Debug, Clone, PartialEq)]
pub struct Piecewise {
    pub kind: PiecewiseKind,
    times: Vec<f64>,
    k: usize,
    /// (m k) coefficient rows, segment-major.
    coeffs: Vec<[f64; 6]>,
}

fn check_times(what: &'static str, times: &[f64]) -> Result<()> {
    if times.len() < 2 {
        return Err(Error::Shape {
            what,
            expected: "at least 2 times".into(),
            got: format!("{}", times.len()),
        });
    }
    crate::error::check_finite(what, times)?;
    if let Some(i) = (1..times.len()).find(|&i| !(times[i] > times[i - 1])) {
        return Err(Error::InvalidArgument {
            what,
            reason: format!("must increase strictly, but entry {i} ({}) is not after entry {} ({})", times[i], i - 1, times[i - 1]),
        });
    }
    Ok(())
}

/// A path moves a system's free coordinates: from one to six (the object pose's).
/// An empty one was accepted here and refused only by the run it was given to.
fn check_coordinate_count(what: &'static str, k: usize) -> Result<()> {
    if !(1..=6).contains(&k) {
        return Err(Error::InvalidArgument {
            what,
            reason: format!("has {k} coordinates; a path moves a system's free coordinates, 1 to 6 of them"),
        });
    }
    Ok(())
}

fn check_rows(what: &'static str, rows: &[Vec<f64>], count: usize) -> Result<usize> {
    if rows.len() != count {
        return Err(Error::Shape {
            what,
            expected: format!("{count} rows (one per time)"),
            got: format!("{} rows", rows.len()),
        });
    }
    let k = rows.first().map(|r| r.len()).unwrap_or(0);
    if !rows.is_empty() {
        check_coordinate_count(what, k)?;
    }
    for r in rows {
        check_vector(what, r, k)?;
    }
    Ok(k)
}

impl Piecewise {
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    fn segments(&self) -> usize {
        self.times.len() - 1
    }

    /// The minimum-jerk spline through `points[i]` at `times[i]`, at rest (zero velocity
    /// and acceleration) at the first and last point: quintic segments with continuous
    /// derivatives up to the fourth at the via-points (the Euler-Lagrange conditions of
    /// minimising the integral of the squared jerk), so position, velocity and
    /// acceleration are continuous (C2, in fact C4). With two points it is the
    /// rest-to-rest quintic.
    pub fn via(points: &[Vec<f64>], times: &[f64]) -> Result<Piecewise> {
        check_times("via times", times)?;
        if times.len() > MAX_VIA_POINTS {
            return Err(Error::InvalidArgument {
                what: "via points",
                reason: format!("{} points, at most {MAX_VIA_POINTS} (use Trajectory.sampled for dense samples)", times.len()),
            });
        }
        let k = check_rows("via points", points, times.len())?;
        let m = times.len() - 1;
        let n = 6 * m;
        // Row of the d-th derivative of a segment at local time tau, into columns 6i..6i+6.
        let deriv = |d: usize, tau: f64| -> [f64; 6] {
            let mut row = [0.0; 6];
            for (p, r) in row.iter_mut().enumerate() {
                if p >= d {
                    let fall: f64 = ((p - d + 1)..=p).map(|x| x as f64).product();
                    *r = fall * tau.powi((p - d) as i32);
                }
            }
            row
        };
        let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
        let mut b = nalgebra::DMatrix::<f64>::zeros(n, k);
        let mut row = 0;
        let put = |a: &mut nalgebra::DMatrix<f64>, row: usize, seg: usize, coef: [f64; 6], sign: f64| {
            for p in 0..6 {
                a[(row, 6 * seg + p)] += sign * coef[p];
            }
        };
        for i in 0..m {
            let h = times[i + 1] - times[i];
            put(&mut a, row, i, deriv(0, 0.0), 1.0);
            for j in 0..k {
                b[(row, j)] = points[i][j];
            }
            row += 1;
            put(&mut a, row, i, deriv(0, h), 1.0);
            for j in 0..k {
                b[(row, j)] = points[i + 1][j];
            }
            row += 1;
        }
        for d in [1, 2] {
            put(&mut a, row, 0, deriv(d, 0.0), 1.0);
            row += 1;
            put(&mut a, row, m - 1, deriv(d, times[m] - times[m - 1]), 1.0);
            row += 1;
        }
        for i in 1..m {
            let h = times[i] - times[i - 1];
            for d in 1..=4 {
                put(&mut a, row, i - 1, deriv(d, h), 1.0);
                put(&mut a, row, i, deriv(d, 0.0), -1.0);
                row += 1;
            }
        }
        let x = a.lu().solve(&b).ok_or_else(|| Error::Singular {
            during: "via-point spline",
            detail: "the spline's linear system is singular".into(),
        })?;
        let mut coeffs = vec![[0.0; 6]; m * k];
        for i in 0..m {
            for j in 0..k {
                for p in 0..6 {
                    coeffs[i * k + j][p] = x[(6 * i + p, j)];
                }
            }
        }
        Ok(Piecewise { kind: PiecewiseKind::Via, times: times.to_vec(), k, coeffs })
    }

    /// The natural cubic spline through `xi[i]` at `t[i]` (zero acceleration at both
    /// ends; position, velocity and acceleration continuous), solved by the tridiagonal
    /// (Thomas) algorithm in O(m).
    pub fn sampled(t: &[f64], xi: &[Vec<f64>]) -> Result<Piecewise> {
        check_times("sample times", t)?;
        let k = check_rows("samples", xi, t.len())?;
        let m = t.len() - 1;
        let h: Vec<f64> = (0..m).map(|i| t[i + 1] - t[i]).collect();
        let mut coeffs = vec![[0.0; 6]; m * k];
        let (mut c_prime, mut d_prime, mut second) = (vec![0.0; m + 1], vec![0.0; m + 1], vec![0.0; m + 1]);
        for j in 0..k {
            // Second derivatives M_i: natural ends M_0 = M_m = 0, interior rows
            // h_(i-1) M_(i-1) + 2 (h_(i-1) + h_i) M_i + h_i M_(i+1) = 6 (slope_i - slope_(i-1)).
            c_prime.fill(0.0);
            d_prime.fill(0.0);
            for i in 1..m {
                let slope = |i: usize| (xi[i + 1][j] - xi[i][j]) / h[i];
                let (lower, diag, upper) = (h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]);
                let rhs = 6.0 * (slope(i) - slope(i - 1));
                let denom = diag - lower * c_prime[i - 1];
                c_prime[i] = upper / denom;
                d_prime[i] = (rhs - lower * d_prime[i - 1]) / denom;
            }
            second.fill(0.0);
            for i in (1..m).rev() {
                second[i] = d_prime[i] - c_prime[i] * second[i + 1];
            }
            for i in 0..m {
                let (y0, y1, m0, m1, hi) = (xi[i][j], xi[i + 1][j], second[i], second[i + 1], h[i]);
                coeffs[i * k + j] = [y0, (y1 - y0) / hi - hi * (2.0 * m0 + m1) / 6.0, m0 / 2.0, (m1 - m0) / (6.0 * hi), 0.0, 0.0];
            }
        }
        Ok(Piecewise { kind: PiecewiseKind::Sampled, times: t.to_vec(), k, coeffs })
    }

    /// Quintic Hermite segments through samples of position, velocity and acceleration
    /// at `t[i]`: exact there, and C2 (each segment matches both ends' three values).
    pub fn hermite(t: &[f64], xi: &[Vec<f64>], xi_dot: &[Vec<f64>], xi_ddot: &[Vec<f64>]) -> Result<Piecewise> {
        check_times("sample times", t)?;
        let k = check_rows("samples xi", xi, t.len())?;
        if check_rows("samples xi_dot", xi_dot, t.len())? != k || check_rows("samples xi_ddot", xi_ddot, t.len())? != k {
            return Err(Error::Shape {
                what: "samples",
                expected: format!("xi, xi_dot and xi_ddot of {k} coordinates each"),
                got: "rows of other lengths".into(),
            });
        }
        let m = t.len() - 1;
        let mut coeffs = vec![[0.0; 6]; m * k];
        for i in 0..m {
            let h = t[i + 1] - t[i];
            for j in 0..k {
                let (p0, v0, a0) = (xi[i][j], xi_dot[i][j], xi_ddot[i][j]);
                let (p1, v1, a1) = (xi[i + 1][j], xi_dot[i + 1][j], xi_ddot[i + 1][j]);
                let (h2, h3, h4, h5) = (h * h, h * h * h, h.powi(4), h.powi(5));
                let c3 = (20.0 * (p1 - p0) - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h2) / (2.0 * h3);
                let c4 = (30.0 * (p0 - p1) + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h2) / (2.0 * h4);
                let c5 = (12.0 * (p1 - p0) - 6.0 * (v1 + v0) * h - (a0 - a1) * h2) / (2.0 * h5);
                coeffs[i * k + j] = [p0, v0, a0 / 2.0, c3, c4, c5];
            }
        }
        Ok(Piecewise { kind: PiecewiseKind::Hermite, times: t.to_vec(), k, coeffs })
    }

    fn sample(&self, t: f64, xi: &mut [f64], xi_dot: &mut [f64], xi_ddot: &mut [f64]) {
        let m = self.segments();
        let (seg, tau, rest) = if t < self.times[0] {
            (0, 0.0, true)
        } else if t > self.times[m] {
            (m - 1, self.times[m] - self.times[m - 1], true)
        } else {
            // The last knot at or before t.
            let i = self.times.partition_point(|&x| x <= t).saturating_sub(1).min(m - 1);
            (i, t - self.times[i], false)
        };
        for j in 0..self.k {
            let c = &self.coeffs[seg * self.k + j];
            let mut x = 0.0;
            let mut v = 0.0;
            let mut a = 0.0;
            for p in (0..6).rev() {
                x = x * tau + c[p];
                if p >= 1 {
                    v = v * tau + p as f64 * c[p];
                }
                if p >= 2 {
                    a = a * tau + (p * (p - 1)) as f64 * c[p];
                }
            }
            xi[j] = x;
            xi_dot[j] = if rest { 0.0 } else { v };
            xi_ddot[j] = if rest { 0.0 } else { a };
        }
    }
}

/// A desired object motion on the free coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory {
    /// Minimum-jerk rest-to-rest motion.
    Quintic(Quintic),
    /// Regulation: hold the free coordinates at this value (k).
    Hold(Vec<f64>),
    /// Through via-points or samples ([`Piecewise`]).
    Piecewise(Piecewise),
}

impl Trajectory {
    /// A quintic between two free-coordinate vectors (k each) over `duration` s.
    pub fn quintic(start: &[f64], end: &[f64], duration: f64) -> Result<Trajectory> {
        Ok(Trajectory::Quintic(Quintic::new(start, end, duration)?))
    }

    /// A quintic between two full object poses `x0` (6 each): their free coordinates are
    /// interpolated; the dependent ones must agree (the plate cannot move along them).
    pub fn quintic_between_poses(free: &FreeCoordinates, start: &[f64], end: &[f64], duration: f64) -> Result<Trajectory> {
        check_vector("trajectory start pose", start, 6)?;
        check_vector("trajectory end pose", end, 6)?;
        for &i in &free.dependent {
            if (start[i] - end[i]).abs() > 1e-12 {
                return Err(Error::Infeasible {
                    what: "trajectory",
                    detail: format!(
                        "{} is not a free coordinate of this system (free: {:?}) but changes from {} to {}",
                        COORDINATE_NAMES[i],
                        free.names(),
                        start[i],
                        end[i]
                    ),
                });
            }
        }
        let pick = |x: &[f64]| free.free.iter().map(|&i| x[i]).collect::<Vec<f64>>();
        Trajectory::quintic(&pick(start), &pick(end), duration)
    }

    /// Rest-to-rest minimum-jerk motion through via-points (see [`Piecewise::via`]).
    pub fn via(points: &[Vec<f64>], times: &[f64]) -> Result<Trajectory> {
        Ok(Trajectory::Piecewise(Piecewise::via(points, times)?))
    }

    /// The natural cubic spline through samples (see [`Piecewise::sampled`]).
    pub fn sampled(t: &[f64], xi: &[Vec<f64>]) -> Result<Trajectory> {
        Ok(Trajectory::Piecewise(Piecewise::sampled(t, xi)?))
    }

    /// Quintic Hermite interpolation of sampled position, velocity and acceleration.
    pub fn hermite(t: &[f64], xi: &[Vec<f64>], xi_dot: &[Vec<f64>], xi_ddot: &[Vec<f64>]) -> Result<Trajectory> {
        Ok(Trajectory::Piecewise(Piecewise::hermite(t, xi, xi_dot, xi_ddot)?))
    }

    /// Holding `xi` (k) still.
    pub fn hold(xi: &[f64]) -> Result<Trajectory> {
        check_coordinate_count("hold position", xi.len())?;
        check_vector("hold position", xi, xi.len())?;
        Ok(Trajectory::Hold(xi.to_vec()))
    }

    /// Number of coordinates k.
    pub fn len(&self) -> usize {
        match self {
            Trajectory::Quintic(q) => q.start.len(),
            Trajectory::Hold(x) => x.len(),
            Trajectory::Piecewise(p) => p.k,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Time (s) from which the reference is at rest for good: the quintic's duration,
    /// 0 for a hold. The simulation's hold-phase metrics start here.
    pub fn end_time(&self) -> f64 {
        match self {
            Trajectory::Quintic(q) => q.duration,
            Trajectory::Hold(_) => 0.0,
            Trajectory::Piecewise(p) => p.times[p.segments()],
        }
    }

    /// Writes `xi_d(t)`, `xi_d_dot(t)`, `xi_d_ddot(t)` (k each; t in s). No allocation.
    pub fn sample(&self, t: f64, xi: &mut [f64], xi_dot: &mut [f64], xi_ddot: &mut [f64]) -> Result<()> {
        let k = self.len();
        for (what, len) in [("xi_d", xi.len()), ("xi_d_dot", xi_dot.len()), ("xi_d_ddot", xi_ddot.len())] {
            if len != k {
                return Err(Error::Shape {
                    what: "trajectory sample",
                    expected: format!("{what} of length {k}"),
                    got: format!("length {len}"),
                });
            }
        }
        if !t.is_finite() {
            return Err(Error::NonFinite { what: "trajectory time", index: 0, value: t });
        }
        match self {
            Trajectory::Quintic(q) => q.sample(t, xi, xi_dot, xi_ddot),
            Trajectory::Hold(x) => {
                xi.copy_from_slice(x);
                xi_dot.fill(0.0);
                xi_ddot.fill(0.0);
            }
            Trajectory::Piecewise(p) => p.sample(t, xi, xi_dot, xi_ddot),
        }
        Ok(())
    }
}

impl Piecewise {
    /// Knots, coordinate count and coefficient rows: the serialised form (`codec`).
    pub fn parts(&self) -> (&[f64], usize, &[[f64; 6]]) {
        (&self.times, self.k, &self.coeffs)
    }

    /// A path from [`Piecewise::parts`], checked for consistent sizes and finite values.
    pub fn from_parts(kind: PiecewiseKind, times: Vec<f64>, k: usize, coeffs: Vec<[f64; 6]>) -> Result<Piecewise> {
        check_times("trajectory times", &times)?;
        if k == 0 || coeffs.len() != (times.len() - 1) * k {
            return Err(Error::Shape {
                what: "trajectory coefficients",
                expected: format!("{} rows of {k} coordinates", times.len() - 1),
                got: format!("{} rows", coeffs.len()),
            });
        }
        for c in &coeffs {
            crate::error::check_finite("trajectory coefficients", c)?;
        }
        Ok(Piecewise { kind, times, k, coeffs })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_chain::{DualArmModel, PAPER_FINAL_POSE, PAPER_INITIAL_POSE};

    fn at(tr: &Trajectory, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let k = tr.len();
        let (mut a, mut b, mut c) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
        tr.sample(t, &mut a, &mut b, &mut c).unwrap();
        (a, b, c)
    }

    #[test]
    fn quintic_rates_are_the_derivatives_of_its_position_and_it_rests_at_both_ends() {
        let tr = Trajectory::quintic(&[0.12, 0.2, 0.15, 0.0], &[0.15, 0.1, 0.3, 0.1], 4.0).unwrap();
        let h = 1e-5;
        for &t in &[0.3, 1.1, 2.0, 3.7] {
            let (_, v, a) = at(&tr, t);
            let (xp, vp, _) = at(&tr, t + h);
            let (xm, vm, _) = at(&tr, t - h);
            for j in 0..4 {
                let fd_v = (xp[j] - xm[j]) / (2.0 * h);
                let fd_a = (vp[j] - vm[j]) / (2.0 * h);
                assert!((fd_v - v[j]).abs() < 1e-9, "velocity {j} at {t}: {fd_v} vs {}", v[j]);
                assert!((fd_a - a[j]).abs() < 1e-7, "acceleration {j} at {t}: {fd_a} vs {}", a[j]);
            }
        }
        // Closed form at the midpoint: s = 1/2, s' = 15/8 / T, s'' = 0.
        let (x, v, a) = at(&tr, 2.0);
        assert!((x[0] - 0.135).abs() < 1e-15);
        assert!((v[0] - 0.03 * 15.0 / 8.0 / 4.0).abs() < 1e-15);
        assert!(a[0].abs() < 1e-15);
        for &t in &[-1.0, 0.0, 4.0, 9.0] {
            let (x, v, a) = at(&tr, t);
            let want = if t <= 0.0 { [0.12, 0.2, 0.15, 0.0] } else { [0.15, 0.1, 0.3, 0.1] };
            for j in 0..4 {
                assert_eq!(x[j], want[j]);
                assert_eq!((v[j], a[j]), (0.0, 0.0));
            }
        }
    }

    #[test]
    fn the_paper_path_moves_only_the_free_coordinates() {
        let m = DualArmModel::paper().unwrap();
        let tr = Trajectory::quintic_between_poses(&m.free, &PAPER_INITIAL_POSE, &PAPER_FINAL_POSE, 4.0).unwrap();
        assert_eq!(tr.len(), 4);
        let (x, _, _) = at(&tr, 4.0);
        assert_eq!(x, vec![0.15, 0.1, 0.3, 0.1]);
        assert_eq!(tr.end_time(), 4.0);
        assert_eq!(Trajectory::hold(&x).unwrap().end_time(), 0.0);
        let mut bad = PAPER_FINAL_POSE;
        bad[5] = 0.2;
        let e = Trajectory::quintic_between_poses(&m.free, &PAPER_INITIAL_POSE, &bad, 4.0).unwrap_err();
        assert!(e.to_string().contains("yaw"), "{e}");
    }

    #[test]
    fn two_via_points_are_the_quintic_and_via_points_are_passed_with_c4_continuity() {
        let (a, b) = (vec![0.12, 0.2, 0.15, 0.0], vec![0.15, 0.1, 0.3, 0.1]);
        let q = Trajectory::quintic(&a, &b, 4.0).unwrap();
        let v = Trajectory::via(&[a.clone(), b.clone()], &[0.0, 4.0]).unwrap();
        for &t in &[0.0, 0.7, 2.0, 3.3, 4.0, 5.0] {
            let (x1, v1, a1) = at(&q, t);
            let (x2, v2, a2) = at(&v, t);
            for j in 0..4 {
                assert!((x1[j] - x2[j]).abs() < 1e-13 && (v1[j] - v2[j]).abs() < 1e-13 && (a1[j] - a2[j]).abs() < 1e-12, "t = {t}");
            }
        }
        let mid = vec![0.2, 0.15, 0.2, -0.1];
        let tr = Trajectory::via(&[a.clone(), mid.clone(), b.clone()], &[0.0, 1.5, 4.0]).unwrap();
        assert!(at(&tr, 1.5).0.iter().zip(&mid).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) < 1e-13);
        // Continuity across the via-point, and the derivatives are those of the position.
        let e = 1e-7;
        let (l, r) = (at(&tr, 1.5 - e), at(&tr, 1.5 + e));
        for j in 0..4 {
            assert!((l.1[j] - r.1[j]).abs() < 1e-5 && (l.2[j] - r.2[j]).abs() < 1e-4);
        }
        let h = 1e-5;
        let (xp, vp, _) = at(&tr, 2.2 + h);
        let (xm, vm, _) = at(&tr, 2.2 - h);
        let (_, v0, a0) = at(&tr, 2.2);
        for j in 0..4 {
            assert!(((xp[j] - xm[j]) / (2.0 * h) - v0[j]).abs() < 1e-8);
            assert!(((vp[j] - vm[j]) / (2.0 * h) - a0[j]).abs() < 1e-6);
        }
        assert_eq!(tr.end_time(), 4.0);
    }

    #[test]
    fn a_sampled_spline_and_a_hermite_path_reproduce_what_they_interpolate() {
        // A straight line is its own natural spline; a Hermite quintic reproduces any
        // quintic exactly.
        let t: Vec<f64> = (0..=10).map(|i| 0.1 * i as f64).collect();
        let line: Vec<Vec<f64>> = t.iter().map(|&s| vec![1.0 + 2.0 * s, -s]).collect();
        let tr = Trajectory::sampled(&t, &line).unwrap();
        let (x, v, a) = at(&tr, 0.37);
        assert!((x[0] - 1.74).abs() < 1e-14 && (v[0] - 2.0).abs() < 1e-13 && a[0].abs() < 1e-12);
        let f = |s: f64| (s.powi(5) - 2.0 * s.powi(3) + s, 5.0 * s.powi(4) - 6.0 * s * s + 1.0, 20.0 * s.powi(3) - 12.0 * s);
        let rows = |g: &dyn Fn(f64) -> f64| t.iter().map(|&s| vec![g(s)]).collect::<Vec<_>>();
        let h = Trajectory::hermite(&t, &rows(&|s| f(s).0), &rows(&|s| f(s).1), &rows(&|s| f(s).2)).unwrap();
        for &s in &[0.05, 0.33, 0.91] {
            let (x, v, a) = at(&h, s);
            assert!((x[0] - f(s).0).abs() < 1e-13 && (v[0] - f(s).1).abs() < 1e-12 && (a[0] - f(s).2).abs() < 1e-10);
        }
        assert!(Trajectory::sampled(&[0.0, 0.0], &line[..2]).is_err());
        assert!(Trajectory::via(&line[..2], &[0.0]).is_err());
    }

    #[test]
    fn bad_trajectories_are_refused() {
        assert!(Trajectory::quintic(&[0.0; 4], &[0.0; 3], 1.0).is_err());
        assert!(Trajectory::quintic(&[0.0; 4], &[0.0; 4], 0.0).is_err());
        assert!(Trajectory::quintic(&[f64::NAN; 4], &[0.0; 4], 1.0).is_err());
        let tr = Trajectory::hold(&[0.1, 0.2]).unwrap();
        let mut s = [0.0; 3];
        assert!(tr.sample(0.0, &mut s, &mut [0.0; 2], &mut [0.0; 2]).is_err());
        assert!(tr.sample(f64::NAN, &mut [0.0; 2], &mut [0.0; 2], &mut [0.0; 2]).is_err());
    }
}
