//! Two arms' link-frame recursions run as one, on pairs of f64 ([`Pair`]): robot 1 in
//! lane 0, robot 2 in lane 1. The recursions are one chain of 3-vector sums and
//! products; one arm alone leaves SSE2's two-wide registers half used, side by side one
//! instruction does both arms' flop. Each operation is the IEEE one lane by lane, so each
//! arm gets its scalar pass's numbers bit for bit (tested here against the passes of
//! [`super`]). The bodies are the scalar passes' own generic ones
//! (`link_frame_forward`, `link_frame_backward`, `slotine_li_forward`, over
//! [`crate::pair::Lane`]); this file pairs their inputs and splits their outputs. Two arms
//! pair when they have the same joint count, at most [`PAIR_MAX_DOF`] (both presets'
//! pairs); others run one arm at a time.

use super::{body_regressor_transpose, link_frame_backward, link_frame_forward, slotine_li_forward, torques_backward};
use crate::kinematics::{ArmData, DhStep};
use crate::model::ArmModel;
use crate::pair::{Lane, Pair};
use crate::spatial::{Force, Motion, SpatialInertia, Vec3};
use nalgebra::Vector3;

/// Largest joint count two arms' recursions run side by side for ([`PairData`]; the
/// arms of the presets have 5 or 6); longer arms run one at a time.
pub const PAIR_MAX_DOF: usize = 6;

/// The pairing rule: two chains of `n0` and `n1` links run as one when they have the same
/// length, from 1 to [`PAIR_MAX_DOF`].
fn pairs(n0: usize, n1: usize) -> bool {
    n0 == n1 && (1..=PAIR_MAX_DOF).contains(&n0)
}

/// Workspace of the recursions that run two arms of the same joint count n at once, arm
/// i in lane i of [`Pair`]s ([`mass_and_bias_in_link_frames_pair`]). Built by
/// [`PairData::new`] for its two models. (Forward kinematics stays one arm at a time:
/// on pairs, handing each arm its frames back took more instructions than it saved.)
#[derive(Debug, Clone)]
pub struct PairData {
    // ---- computed by the paired passes of dynamics (mass and bias, CRBA, Slotine-Li) ----
    /// (n) joint i's DH factors of both arms.
    pub steps: Vec<DhStep<Pair>>,
    /// (n) link wrenches, then summed down the chain (link frames).
    pub f: Vec<Force<Pair>>,
    /// (n) composite inertias of links i..n in frame i.
    pub composite: Vec<SpatialInertia<Pair>>,
    /// (n x n, column-major) mass matrices.
    pub m: Vec<Pair>,
    /// (n) biases `C qd + g`.
    pub tau: Vec<Pair>,
}

impl PairData {
    /// `None` unless both arms have the same joint count, at most [`PAIR_MAX_DOF`].
    pub fn new(models: [&ArmModel; 2]) -> Option<PairData> {
        let n = models[0].dof();
        if !pairs(n, models[1].dof()) {
            return None;
        }
        let zero = Pair::splat(0.0);
        Some(PairData {
            steps: vec![DhStep::pair([&DhStep::IDENTITY; 2]); n],
            f: vec![Force::zero(); n],
            composite: vec![SpatialInertia::zero(); n],
            m: vec![zero; n * n],
            tau: vec![zero; n],
        })
    }
}

/// The link inertias of two arms side by side (arm i in lane i), for
/// [`mass_and_bias_in_link_frames_pair`]: `None` unless both have the same joint count,
/// at most [`PAIR_MAX_DOF`].
pub fn pair_inertias(inertias: [&[SpatialInertia]; 2]) -> Option<Vec<SpatialInertia<Pair>>> {
    if !pairs(inertias[0].len(), inertias[1].len()) {
        return None;
    }
    Some(inertias[0].iter().zip(inertias[1]).map(|(a, b)| pair_of(a, b)).collect())
}

/// `a` in lane 0, `b` in lane 1.
#[inline]
pub fn pair_of(a: &SpatialInertia, b: &SpatialInertia) -> SpatialInertia<Pair> {
    SpatialInertia { mass: Pair::new(a.mass, b.mass), h: pair_vector(&a.h, &b.h), i_o: a.i_o.zip_map(&b.i_o, Pair::new) }
}

/// Two arms whose link-frame recursions run as one, on pairs (arm i in lane i): their
/// link inertias side by side, set once from the model, and the paired passes'
/// workspace. What a workspace holds (`Option<PairedArms>`) when its two arms pair.
#[derive(Debug, Clone)]
pub struct PairedArms {
    /// (n) the link inertias the passes take, both arms' side by side ([`pair_inertias`]).
    pub inertias: Vec<SpatialInertia<Pair>>,
    /// The passes' workspace.
    pub data: PairData,
}

impl PairedArms {
    /// `None` unless the arms have the same joint count n, at most
    /// [`PAIR_MAX_DOF`], and `inertias` n each.
    pub fn new(models: [&ArmModel; 2], inertias: [&[SpatialInertia]; 2]) -> Option<PairedArms> {
        let data = PairData::new(models)?;
        let inertias = pair_inertias(inertias).filter(|p| p.len() == data.steps.len())?;
        Some(PairedArms { inertias, data })
    }
}

/// `a` in lane 0, `b` in lane 1.
#[inline(always)]
fn pair_vector(a: &Vec3, b: &Vec3) -> Vector3<Pair> {
    Vector3::new(Pair::new(a.x, b.x), Pair::new(a.y, b.y), Pair::new(a.z, b.z))
}

/// [`mass_and_bias_in_link_frames`](super::mass_and_bias_in_link_frames) of two arms with
/// the same joint count n (at most [`PAIR_MAX_DOF`]) at once: the same recursion on
/// pairs, arm i in lane i, which gives each arm's scalar result bit for bit (tested) for
/// about the instructions of one (`crate::pair`). `inertias` are both arms' link inertias
/// side by side ([`pair_inertias`]). Writes each arm's `mass_matrix` (both triangles) and
/// `tau`, its last link's `v` and `a` (what
/// [`tool_bias_after_link_terms`](super::tool_bias_after_link_terms) reads), and `pair`;
/// the other links' `v` and `a` and each arm's `f` and `composite` are not written
/// (handing every link's twist and acceleration back took 190 instructions of the 3,800).
pub fn mass_and_bias_in_link_frames_pair(
    models: [&ArmModel; 2],
    data: [&mut ArmData; 2],
    qd: [&[f64]; 2],
    inertias: &[SpatialInertia<Pair>],
    pair: &mut PairData,
) {
    let n = models[0].dof();
    debug_assert!(n == models[1].dof() && pair.steps.len() == n);
    crate::linalg::for_small_sizes!(mass_and_bias_pair_body, n, models, data, qd, inertias, pair)
}

#[inline(always)]
fn mass_and_bias_pair_body(
    models: [&ArmModel; 2],
    data: [&mut ArmData; 2],
    qd: [&[f64]; 2],
    inertias: &[SpatialInertia<Pair>],
    pair: &mut PairData,
    n: usize,
) {
    let [d0, d1] = data;
    let steps = pair_steps(d0, d1, &mut pair.steps[..n]);
    let (qd0, qd1) = (&qd[0][..n], &qd[1][..n]);
    let mut qdp = [Pair::splat(0.0); PAIR_MAX_DOF];
    for i in 0..n {
        qdp[i] = Pair::new(qd0[i], qd1[i]);
    }
    let qdp = &qdp[..n];
    let gravity_up = pair_vector(&-models[0].gravity_base, &-models[1].gravity_base);
    let (v0, a0) = (&mut d0.v[..n], &mut d0.a[..n]);
    let (v1, a1) = (&mut d1.v[..n], &mut d1.a[..n]);
    let f = &mut pair.f[..n];
    link_frame_forward(steps, &inertias[..n], qdp, gravity_up, f, |i, v, a| {
        // Only the tool's link is read after the pass (n is a literal here: the other
        // links' stores are not compiled).
        if i + 1 == n {
            (v0[i], v1[i]) = lanes_of_motion(v);
            (a0[i], a1[i]) = lanes_of_motion(a);
        }
    });
    let (tau, m) = (&mut pair.tau[..n], &mut pair.m[..n * n]);
    link_frame_backward::<true, Pair>(steps, &inertias[..n], f, tau, &mut pair.composite[..n], m);
    split_lanes(m, &mut d0.mass_matrix.as_mut_slice()[..n * n], &mut d1.mass_matrix.as_mut_slice()[..n * n]);
    split_lanes(tau, &mut d0.tau.as_mut_slice()[..n], &mut d1.tau.as_mut_slice()[..n]);
}

/// `steps` (n) = joint i's DH factors of both arms side by side, from each arm's
/// `joint_dh` (an earlier forward-kinematics pass).
#[inline(always)]
fn pair_steps<'a>(d0: &ArmData, d1: &ArmData, steps: &'a mut [DhStep<Pair>]) -> &'a [DhStep<Pair>] {
    let n = steps.len();
    let (s0, s1) = (&d0.joint_dh[..n], &d1.joint_dh[..n]);
    for i in 0..n {
        steps[i] = DhStep::pair([&s0[i], &s1[i]]);
    }
    steps
}

/// Lane 0 of `pairs` into `out0`, lane 1 into `out1` (all of one length).
#[inline(always)]
fn split_lanes(pairs: &[Pair], out0: &mut [f64], out1: &mut [f64]) {
    let n = pairs.len();
    let (out0, out1) = (&mut out0[..n], &mut out1[..n]);
    for k in 0..n {
        [out0[k], out1[k]] = pairs[k].lanes();
    }
}

/// [`crba_after_kinematics`](super::crba_after_kinematics) of two arms with the same joint
/// count at once (as [`mass_and_bias_in_link_frames_pair`] runs the RNEA's pass): the mass
/// matrices of the link inertias `inertias` (both arms' side by side, [`pair_inertias`]),
/// the same bit for bit. Writes each arm's `mass_matrix` (both triangles) and `pair.steps`,
/// `pair.composite`, `pair.m`; each arm's `composite` is not written.
pub fn crba_pair_after_kinematics(data: [&mut ArmData; 2], inertias: &[SpatialInertia<Pair>], pair: &mut PairData) {
    let n = pair.steps.len();
    crate::linalg::for_small_sizes!(crba_pair_body, n, data, inertias, pair)
}

#[inline(always)]
fn crba_pair_body(data: [&mut ArmData; 2], inertias: &[SpatialInertia<Pair>], pair: &mut PairData, n: usize) {
    let [d0, d1] = data;
    let steps = pair_steps(d0, d1, &mut pair.steps[..n]);
    let m = &mut pair.m[..n * n];
    link_frame_backward::<false, Pair>(steps, &inertias[..n], &mut [], &mut [], &mut pair.composite[..n], m);
    split_lanes(m, &mut d0.mass_matrix.as_mut_slice()[..n * n], &mut d1.mass_matrix.as_mut_slice()[..n * n]);
}

/// Lane 0 and lane 1 of a motion of pairs.
#[inline(always)]
fn lanes_of_motion(m: &Motion<Pair>) -> (Motion, Motion) {
    let split = |v: &Vector3<Pair>| {
        let (x, y, z) = (v.x.lanes(), v.y.lanes(), v.z.lanes());
        (Vec3::new(x[0], y[0], z[0]), Vec3::new(x[1], y[1], z[1]))
    };
    let ((l0, l1), (w0, w1)) = (split(&m.lin), split(&m.ang));
    (Motion::new(l0, w0), Motion::new(l1, w1))
}

/// [`mass_and_slotine_li_in_link_frames`](super::mass_and_slotine_li_in_link_frames)
/// (gravity included) of two arms with the same joint count at once, arm i in lane i (as
/// [`mass_and_bias_in_link_frames_pair`]), for
/// the link inertias `inertias` (both arms' side by side, [`pair_inertias`]) and each
/// arm's rates `qd[i]`, `qd_r[i]`, `qdd_r[i]`: the same mass matrices and
/// `tau = M qdd_r + C qd_r + g` bit for bit (tested). Writes each arm's `mass_matrix`
/// (both triangles) and `tau`, and `pair`; each arm's `v`, `v_r`, `a`, `f` and
/// `composite` are not written.
pub fn mass_and_slotine_li_in_link_frames_pair(
    data: [&mut ArmData; 2],
    rates: [[&[f64]; 3]; 2],
    gravity_base: [&Vec3; 2],
    inertias: &[SpatialInertia<Pair>],
    pair: &mut PairData,
) {
    slotine_li_pair::<true>(data, rates, gravity_base, inertias, pair);
}

/// [`slotine_li_after_kinematics`](super::slotine_li_after_kinematics) (gravity included)
/// of two arms with the same joint count at once, as
/// [`mass_and_slotine_li_in_link_frames_pair`] without the mass
/// matrices: each arm's `tau = M qdd_r + C qd_r + g` bit for bit (tested), what the
/// computed-torque law's model force needs. Writes each arm's `tau` and `pair`'s `steps`,
/// `f` and `tau`; each arm's `v`, `v_r`, `a` and `f` are not written.
pub fn slotine_li_in_link_frames_pair(
    data: [&mut ArmData; 2],
    rates: [[&[f64]; 3]; 2],
    gravity_base: [&Vec3; 2],
    inertias: &[SpatialInertia<Pair>],
    pair: &mut PairData,
) {
    slotine_li_pair::<false>(data, rates, gravity_base, inertias, pair);
}

/// The two paired Slotine-Li passes without a per-link step.
fn slotine_li_pair<const MASS: bool>(
    data: [&mut ArmData; 2],
    rates: [[&[f64]; 3]; 2],
    gravity_base: [&Vec3; 2],
    inertias: &[SpatialInertia<Pair>],
    pair: &mut PairData,
) {
    let n = pair.steps.len();
    let per_link = |_: usize, _: &DhStep<Pair>, _: &Motion<Pair>, _: &Motion<Pair>, _: &Motion<Pair>| {};
    crate::linalg::for_small_sizes!(slotine_li_pair_body::<MASS, _>, n, data, rates, gravity_base, inertias, pair, per_link)
}

/// [`slotine_li_and_regressor_transpose_after_kinematics`](super::slotine_li_and_regressor_transpose_after_kinematics)
/// of two arms with the same joint count at once (arm i in lane i): for the link inertias
/// `inertias` (both arms' side by side, e.g. of an adaptive estimate, [`pair_of`]) each
/// arm's `tau = Y_i rho_i` and `out[i] = Y_i^T u[i]` (10 n), bit for bit (tested). Writes
/// each arm's `tau`, `out` and `pair`'s `steps`, `f`, `tau`; each arm's `v`, `v_r`, `a`,
/// `f` are not written.
pub fn slotine_li_and_regressor_transpose_pair(
    data: [&mut ArmData; 2],
    rates: [[&[f64]; 3]; 2],
    u: [&[f64]; 2],
    gravity_base: [&Vec3; 2],
    inertias: &[SpatialInertia<Pair>],
    pair: &mut PairData,
    out: [&mut [f64]; 2],
) {
    let n = pair.steps.len();
    let [out0, out1] = out;
    let (u0, u1, out0, out1) = (&u[0][..n], &u[1][..n], &mut out0[..10 * n], &mut out1[..10 * n]);
    let mut w = Motion::<Pair>::zero();
    let per_link = |i: usize, step: &DhStep<Pair>, v: &Motion<Pair>, v_r: &Motion<Pair>, a: &Motion<Pair>| {
        w = step.motion_to_child(&w.plus_joint(Pair::new(u0[i], u1[i])));
        let y = body_regressor_transpose(v, v_r, a, &w);
        let (o0, o1) = (&mut out0[10 * i..10 * i + 10], &mut out1[10 * i..10 * i + 10]);
        for k in 0..10 {
            [o0[k], o1[k]] = y[k].lanes();
        }
    };
    crate::linalg::for_small_sizes!(slotine_li_pair_body::<false, _>, n, data, rates, gravity_base, inertias, pair, per_link)
}

/// The body of the paired Slotine-Li passes for `n` a literal, calling `per_link(i, step_i,
/// v_i, v_r_i, a_i)` (both arms' link i, link frames) as each link's rates are found; with
/// `MASS` the way back is [`link_frame_backward`](super::link_frame_backward) (the mass
/// matrices too), without it [`torques_backward`](super::torques_backward).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn slotine_li_pair_body<const MASS: bool, F: FnMut(usize, &DhStep<Pair>, &Motion<Pair>, &Motion<Pair>, &Motion<Pair>)>(
    data: [&mut ArmData; 2],
    rates: [[&[f64]; 3]; 2],
    gravity_base: [&Vec3; 2],
    inertias: &[SpatialInertia<Pair>],
    pair: &mut PairData,
    per_link: F,
    n: usize,
) {
    let [d0, d1] = data;
    let steps = pair_steps(d0, d1, &mut pair.steps[..n]);
    let mut paired = [[Pair::splat(0.0); PAIR_MAX_DOF]; 3];
    for (r, p) in paired.iter_mut().enumerate() {
        let (x0, x1) = (&rates[0][r][..n], &rates[1][r][..n]);
        for i in 0..n {
            p[i] = Pair::new(x0[i], x1[i]);
        }
    }
    let gravity_up = pair_vector(&-gravity_base[0], &-gravity_base[1]);
    let f = &mut pair.f[..n];
    let [qd, qd_r, qdd_r] = &paired;
    slotine_li_forward(steps, &inertias[..n], [&qd[..n], &qd_r[..n], &qdd_r[..n]], gravity_up, f, per_link);
    let tau = &mut pair.tau[..n];
    if MASS {
        let m = &mut pair.m[..n * n];
        link_frame_backward::<true, Pair>(steps, &inertias[..n], f, tau, &mut pair.composite[..n], m);
        split_lanes(m, &mut d0.mass_matrix.as_mut_slice()[..n * n], &mut d1.mass_matrix.as_mut_slice()[..n * n]);
    } else {
        torques_backward(steps, f, tau);
    }
    split_lanes(tau, &mut d0.tau.as_mut_slice()[..n], &mut d1.tau.as_mut_slice()[..n]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::tests::robot2_base;
    use crate::dynamics::*;
    use crate::kinematics::tests::Rng;
    use crate::spatial::{Mat3, Pose};

    /// The passes on pairs are each arm's own, bit for bit: the mass-and-bias pass's mass
    /// matrix, bias and the tool link's velocity and acceleration, the CRBA's mass matrix,
    /// the fused Slotine-Li pass's mass matrix and `M qdd_r + C qd_r + g`, the Slotine-Li
    /// pass alone, and the adaptive law's `Y rho` and `Y^T u` for an estimate's inertias,
    /// for the plant's pairs (robot 1 with a tip, its bases and g differing per arm); and
    /// value for value (a zero's sign aside) for arms whose joints differ in having a twist
    /// or an offset where the other has none (the pair then takes the general transform in
    /// both lanes, exact in the lane that does not need it). Swapping the lanes fails it
    /// (the arms differ).
    #[test]
    fn the_pair_pass_is_each_arms_pass_bit_for_bit() {
        let tilted = Pose::new(crate::spatial::rot_from_rpy(&Vec3::new(0.4, -0.7, 2.1)), Vec3::new(0.3, -0.2, 0.6));
        let paper = ArmModel::paper();
        let mut plain = crate::model::ArmSpec {
            name: "untwisted".into(),
            joints: paper.joints.clone(),
            links: paper.links.clone(),
            limits: None,
            base: tilted,
        };
        for (j, joint) in plain.joints.iter_mut().enumerate() {
            match j % 3 {
                0 => joint.alpha = 0.0,
                1 => (joint.a, joint.d) = (0.0, 0.0),
                _ => (joint.alpha, joint.a, joint.d) = (0.3, 0.12, -0.05),
            }
        }
        let plain = ArmModel::new(plain).unwrap();
        let puma = ArmModel::puma560();
        let pairs = [
            (paper.clone(), paper.with_base(robot2_base()).unwrap()),
            (paper.clone(), plain.clone()),
            (plain.with_gravity(3.7).unwrap(), paper.clone()),
            (puma.clone(), puma.with_base(tilted).unwrap().with_gravity(3.7).unwrap()),
        ];
        let tip = SpatialInertia::from_com(0.8, &Vec3::new(0.05, -0.1, 0.2), &Mat3::new(0.02, 0.001, 0.0, 0.001, 0.03, -0.002, 0.0, -0.002, 0.01));
        let mut rng = Rng(41);
        for (m0, m1) in pairs {
            // Bit for bit where both arms take the same transforms; where they do not, a
            // zero may come out with the other sign (1 y + 0 z is y, but +0 for y = -0).
            let shape = |m: &ArmModel| m.joints.iter().map(|j| (j.alpha == 0.0, j.a == 0.0 && j.d == 0.0)).collect::<Vec<_>>();
            let bits = shape(&m0) == shape(&m1);
            let same = |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| if bits { x.to_bits() == y.to_bits() } else { x == y });
            let n = m0.dof();
            let mut with_tip = m0.inertia.clone();
            with_tip[n - 1] = with_tip[n - 1].plus(&tip);
            let inertias = [with_tip, m1.inertia.clone()];
            let paired = pair_inertias([&inertias[0], &inertias[1]]).expect("same joint count");
            let own = pair_inertias([&m0.inertia, &m1.inertia]).expect("same joint count");
            let models = [&m0, &m1];
            let mut single = [ArmData::new(&m0), ArmData::new(&m1)];
            let mut both = [ArmData::new(&m0), ArmData::new(&m1)];
            let mut pair = PairData::new([&m0, &m1]).expect("a pair");
            for _ in 0..20 {
                let q = [rng.vec(n, -3.0, 3.0), rng.vec(n, -3.0, 3.0)];
                let qd = [rng.vec(n, -2.0, 2.0), rng.vec(n, -2.0, 2.0)];
                for i in 0..2 {
                    for d in [&mut single[i], &mut both[i]] {
                        crate::kinematics::forward_kinematics_from(models[i], d, &q[i], &models[i].base);
                    }
                    mass_and_bias_in_link_frames(models[i], &mut single[i], &qd[i], &inertias[i]);
                }
                let [b0, b1] = &mut both;
                mass_and_bias_in_link_frames_pair(models, [b0, b1], [&qd[0], &qd[1]], &paired, &mut pair);
                for i in 0..2 {
                    let (s, b) = (&single[i], &both[i]);
                    let what = format!("{} beside {}", models[i].name, models[1 - i].name);
                    assert!(same(s.mass_matrix.as_slice(), b.mass_matrix.as_slice()), "{what}: M");
                    assert!(same(s.tau.as_slice(), b.tau.as_slice()), "{what}: bias");
                    let k = n - 1;
                    assert!(same(s.v[k].to_vector().as_slice(), b.v[k].to_vector().as_slice()), "{what}: v[{k}]");
                    assert!(same(s.a[k].to_vector().as_slice(), b.a[k].to_vector().as_slice()), "{what}: a[{k}]");
                }
                // The CRBA alone, of the models' own inertias.
                for i in 0..2 {
                    crba_after_kinematics(models[i], &mut single[i]);
                }
                let [b0, b1] = &mut both;
                crba_pair_after_kinematics([b0, b1], &own, &mut pair);
                for i in 0..2 {
                    assert!(same(single[i].mass_matrix.as_slice(), both[i].mass_matrix.as_slice()), "{}: CRBA", models[i].name);
                }
                // The fused pass with the Slotine-Li wrenches, of the models' inertias.
                let qd_r = [rng.vec(n, -2.0, 2.0), rng.vec(n, -2.0, 2.0)];
                let qdd_r = [rng.vec(n, -5.0, 5.0), rng.vec(n, -5.0, 5.0)];
                for i in 0..2 {
                    mass_and_slotine_li_in_link_frames(models[i], &mut single[i], &qd[i], &qd_r[i], &qdd_r[i], Gravity::Included);
                }
                let [b0, b1] = &mut both;
                let rates = |i: usize| [&qd[i][..], &qd_r[i][..], &qdd_r[i][..]];
                mass_and_slotine_li_in_link_frames_pair([b0, b1], [rates(0), rates(1)], [&m0.gravity_base, &m1.gravity_base], &own, &mut pair);
                for i in 0..2 {
                    let what = &models[i].name;
                    assert!(same(single[i].mass_matrix.as_slice(), both[i].mass_matrix.as_slice()), "{what}: Slotine-Li M");
                    assert!(same(single[i].tau.as_slice(), both[i].tau.as_slice()), "{what}: M qdd_r + C qd_r + g");
                }
                // The Slotine-Li wrenches alone (the torques only).
                for i in 0..2 {
                    slotine_li_after_kinematics(models[i], &mut single[i], &qd[i], &qd_r[i], &qdd_r[i], Gravity::Included);
                }
                for b in &mut both {
                    b.tau.fill(f64::NAN); // what the fused pass left is not read
                }
                let [b0, b1] = &mut both;
                slotine_li_in_link_frames_pair([b0, b1], [rates(0), rates(1)], [&m0.gravity_base, &m1.gravity_base], &own, &mut pair);
                for i in 0..2 {
                    let what = &models[i].name;
                    assert!(same(single[i].tau.as_slice(), both[i].tau.as_slice()), "{what}: Slotine-Li alone");
                }
                // With the regressor's transpose, for other inertias (an estimate's).
                let estimate: [Vec<SpatialInertia>; 2] = [0, 1].map(|i| {
                    (0..n).map(|l| SpatialInertia::from_parameters(&rng.vec(10, -1.0, 1.0)).plus(&models[i].inertia[l])).collect()
                });
                let estimate_pairs = pair_inertias([&estimate[0], &estimate[1]]).expect("same joint count");
                let u = [rng.vec(n, -1.0, 1.0), rng.vec(n, -1.0, 1.0)];
                let mut want = [vec![0.0; 10 * n], vec![0.0; 10 * n]];
                for i in 0..2 {
                    slotine_li_and_regressor_transpose_after_kinematics(models[i], &mut single[i], &estimate[i], &qd[i], &qd_r[i], &qdd_r[i], &u[i], &mut want[i]);
                }
                let mut got = [vec![f64::NAN; 10 * n], vec![f64::NAN; 10 * n]];
                for b in &mut both {
                    b.tau.fill(f64::NAN);
                }
                let [b0, b1] = &mut both;
                let [g0, g1] = &mut got;
                let gravity = [&m0.gravity_base, &m1.gravity_base];
                slotine_li_and_regressor_transpose_pair([b0, b1], [rates(0), rates(1)], [&u[0], &u[1]], gravity, &estimate_pairs, &mut pair, [g0, g1]);
                for i in 0..2 {
                    let what = &models[i].name;
                    assert!(same(single[i].tau.as_slice(), both[i].tau.as_slice()), "{what}: Y rho of the estimate");
                    assert!(same(&want[i], &got[i]), "{what}: Y^T u");
                }
            }
        }
        // Pairs only of equal joint counts within the bound.
        let (p5, p6) = (ArmModel::paper(), ArmModel::puma560());
        assert!(pair_inertias([&p5.inertia, &p6.inertia]).is_none());
        let seven: Vec<SpatialInertia> = vec![p6.inertia[0]; PAIR_MAX_DOF + 1];
        assert!(pair_inertias([&seven, &seven]).is_none());
    }
}
