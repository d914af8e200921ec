//! The cooperative system: two arms rigidly holding one payload (paper section 2).
//!
//! Coordinates are those of eq. (10): `x = [q1; q2; x0]`, `x0 = [x y z roll pitch yaw]`
//! of the object frame. The grasps are rigid transforms (tool frame in object frame),
//! never added Euler angles (DESIGN.md §3.2). The paper prints `J_A^{-1}` of 6x5
//! Jacobians; here the feasible object velocities are *computed* as the null space of the
//! system Jacobian (DESIGN.md §3.1), and the free object coordinates are the ones that
//! parametrise it best.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Matrix6xX, Vector6};

use crate::error::{check_vector, Error, Result};
use crate::ik;
use crate::kinematics::{self, ArmData};
use crate::linalg;
use crate::model::ArmModel;
use crate::payload::Payload;
use crate::spatial::{rot_from_rpy, rotation_vector, rpy_from_rot, rpy_rate_matrix, rpy_rate_matrix_dot, skew, Pose, Vec3};

/// Names of the object-pose coordinates, in order.
pub const COORDINATE_NAMES: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

/// What a user gives to build a dual-arm system.
#[derive(Debug, Clone)]
pub struct DualArmSpec {
    pub arms: [ArmModel; 2],
    pub payload: Payload,
    /// Tool frame (DH frame n) of arm i in the object frame: a rigid grasp.
    pub grasps: [Pose; 2],
    /// Reference joint vectors: an IK branch is chosen as the solution nearest to these.
    pub home: [Vec<f64>; 2],
    /// A feasible object pose at which the free coordinates are computed.
    pub reference_pose: [f64; 6],
}

/// Which object coordinates are free (independent) on the constraint manifold.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeCoordinates {
    /// (k) indices into `x0` of the free coordinates, ascending.
    pub free: Vec<usize>,
    /// (6 - k) indices of the dependent ones.
    pub dependent: Vec<usize>,
    /// Whether the dependent coordinates move with the free ones at the reference pose
    /// (their rows of the feasible velocities' orthonormal basis exceed 1e-9, roundoff
    /// where they are truly still). The paper pair's `y` and `yaw` stay 0 by its
    /// symmetry; a paper arm facing a PUMA sways in `y` as it turns in `yaw`, and a path
    /// of it must be completed on the manifold, not solved with `y` held.
    pub dependent_move: bool,
}

impl FreeCoordinates {
    pub fn names(&self) -> Vec<&'static str> {
        self.free.iter().map(|&i| COORDINATE_NAMES[i]).collect()
    }
}

/// A validated dual-arm system. Immutable.
#[derive(Debug, Clone)]
pub struct DualArmModel {
    pub arms: [ArmModel; 2],
    pub payload: Payload,
    pub grasps: [Pose; 2],
    pub home: [Vec<f64>; 2],
    /// Free object coordinates, computed from the system Jacobian at `reference_pose`.
    pub free: FreeCoordinates,
    pub reference_pose: Vector6<f64>,
    /// Both arms' joints at `reference_pose` (the branch nearest `home`).
    pub reference_joints: [Vec<f64>; 2],
}

/// Pose of the object frame in the world for `x0`.
pub fn object_pose(x0: &Vector6<f64>) -> Pose {
    Pose::new(
        rot_from_rpy(&Vec3::new(x0[3], x0[4], x0[5])),
        Vec3::new(x0[0], x0[1], x0[2]),
    )
}

/// `x0` of an object pose (pitch in `[-pi/2, pi/2]`).
pub fn pose_coordinates(p: &Pose) -> Vector6<f64> {
    let rpy = rpy_from_rot(&p.rot);
    Vector6::new(p.pos.x, p.pos.y, p.pos.z, rpy.x, rpy.y, rpy.z)
}

/// `R_{0i}` of eq. (7), made exact: maps `x0_dot` to the world twist of the tool at
/// offset `r` (world-aligned, from the object origin): `[p_dot + omega x r; omega]`
/// with `omega = E(rpy) rpy_dot`.
pub fn rate_map(x0: &Vector6<f64>, r: &Vec3) -> Matrix6<f64> {
    let e = rpy_rate_matrix(&Vec3::new(x0[3], x0[4], x0[5]));
    let mut m = Matrix6::identity();
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(r) * e));
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&e);
    m
}

/// Time derivative of [`rate_map`] along `x0_dot` (the term eq. (12) misses).
pub fn rate_map_dot(x0: &Vector6<f64>, x0_dot: &Vector6<f64>, r: &Vec3) -> Matrix6<f64> {
    let rpy = Vec3::new(x0[3], x0[4], x0[5]);
    let rpy_dot = Vec3::new(x0_dot[3], x0_dot[4], x0_dot[5]);
    let e = rpy_rate_matrix(&rpy);
    let ed = rpy_rate_matrix_dot(&rpy, &rpy_dot);
    let w = e * rpy_dot;
    let rd = w.cross(r);
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-skew(&rd) * e - skew(r) * ed));
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&ed);
    m
}

/// Workspace of a dual-arm system. Built once by [`DualArmData::new`].
#[derive(Debug, Clone)]
pub struct DualArmData {
    /// Each arm's own workspace.
    pub arm: [ArmData; 2],

    // ---- computed by closed_chain::system_jacobian ----
    /// (6 x n_i) world-frame Jacobian of arm i's tool.
    pub world_jacobian: [Matrix6xX<f64>; 2],
    /// (6 x n_i) its time derivative (by system_jacobian_dot).
    pub world_jacobian_dot: [Matrix6xX<f64>; 2],
    /// (6 x 6) `R_{0i}` of each grasp.
    pub rate_map: [Matrix6<f64>; 2],
    /// (6 x 6) `d/dt R_{0i}` (by system_jacobian_dot).
    pub rate_map_dot: [Matrix6<f64>; 2],
    /// (12 x N), N = n1 + n2 + 6: `J(x)` of eq. (11), `J x_dot = 0`.
    pub system_jacobian: DMatrix<f64>,
    /// (12 x N) its time derivative along the motion (by system_jacobian_dot).
    pub system_jacobian_dot: DMatrix<f64>,

    // ---- computed by closed_chain::complete / tangent_map ----
    /// (6) object pose.
    pub x0: Vector6<f64>,
    /// (n_i) joints of each arm.
    pub q: [DVector<f64>; 2],
    /// (N x k) `Gamma`: `[q1_dot; q2_dot; x0_dot] = Gamma xi_dot` on the manifold.
    pub gamma: DMatrix<f64>,
    /// (N x k) `d/dt Gamma` along the motion.
    pub gamma_dot: DMatrix<f64>,

    // ---- scratch (no meaning between calls) ----
    /// (N x N) square system `[J; S]` and its LU factors.
    pub square: DMatrix<f64>,
    /// (N) row permutation of the LU.
    pub perm: Vec<usize>,
    /// (N) right-hand sides and LU work.
    pub rhs: DVector<f64>,
    pub work: DVector<f64>,
    /// (12 x 12) Newton matrix of `complete`.
    pub newton: DMatrix<f64>,
    pub newton_perm: Vec<usize>,
    pub newton_rhs: DVector<f64>,
    pub newton_work: DVector<f64>,
    /// Last good pose and joints, restored when `complete` fails.
    backup_x0: Vector6<f64>,
    backup_q: [DVector<f64>; 2],
}

impl DualArmData {
    pub fn new(model: &DualArmModel) -> DualArmData {
        let [a1, a2] = &model.arms;
        let (n1, n2) = (a1.dof(), a2.dof());
        let nn = n1 + n2 + 6;
        let k = model.free.free.len();
        DualArmData {
            arm: [ArmData::new(a1), ArmData::new(a2)],
            world_jacobian: [Matrix6xX::zeros(n1), Matrix6xX::zeros(n2)],
            world_jacobian_dot: [Matrix6xX::zeros(n1), Matrix6xX::zeros(n2)],
            rate_map: [Matrix6::identity(); 2],
            rate_map_dot: [Matrix6::zeros(); 2],
            system_jacobian: DMatrix::zeros(12, nn),
            system_jacobian_dot: DMatrix::zeros(12, nn),
            x0: model.reference_pose,
            q: [
                DVector::from_column_slice(&model.reference_joints[0]),
                DVector::from_column_slice(&model.reference_joints[1]),
            ],
            gamma: DMatrix::zeros(nn, k),
            gamma_dot: DMatrix::zeros(nn, k),
            square: DMatrix::zeros(nn, nn),
            perm: vec![0; nn],
            rhs: DVector::zeros(nn),
            work: DVector::zeros(nn),
            newton: DMatrix::zeros(12, 12),
            newton_perm: vec![0; 12],
            newton_rhs: DVector::zeros(12),
            newton_work: DVector::zeros(12),
            backup_x0: model.reference_pose,
            backup_q: [DVector::zeros(n1), DVector::zeros(n2)],
        }
    }
}

impl DualArmModel {
    /// Validates the spec, solves both arms at the reference pose and computes the free
    /// object coordinates there.
    pub fn new(spec: DualArmSpec) -> Result<DualArmModel> {
        let [g1, g2] = [spec.arms[0].gravity, spec.arms[1].gravity];
        if g1.to_bits() != g2.to_bits() {
            return Err(Error::InvalidModel {
                model: "dual arm".into(),
                field: "gravity",
                reason: format!(
                    "both arms must carry the same gravity (one plant, one world): {} has {g1} m/s^2, {} has {g2} m/s^2",
                    spec.arms[0].name, spec.arms[1].name
                ),
            });
        }
        for (i, arm) in spec.arms.iter().enumerate() {
            if spec.home[i].len() != arm.dof() {
                return Err(Error::InvalidModel {
                    model: "dual arm".into(),
                    field: "home",
                    reason: format!(
                        "home of arm {} ({}) has {} entries for {} joints",
                        i + 1,
                        arm.name,
                        spec.home[i].len(),
                        arm.dof()
                    ),
                });
            }
            crate::error::check_finite("home", &spec.home[i])?;
            let g = &spec.grasps[i];
            let ortho = (g.rot.transpose() * g.rot - Matrix3::identity()).abs().max();
            if !ortho.is_finite() || ortho > 1e-9 || g.rot.determinant() < 0.0 || !g.pos.iter().all(|v| v.is_finite()) {
                return Err(Error::InvalidModel {
                    model: "dual arm".into(),
                    field: "grasps",
                    reason: format!("grasp {} is not a rigid transform", i + 1),
                });
            }
        }
        check_vector("reference_pose", &spec.reference_pose, 6)?;
        check_mobility(&spec.arms)?;
        let x0 = Vector6::from_row_slice(&spec.reference_pose);
        let mut model = DualArmModel {
            arms: spec.arms,
            payload: spec.payload,
            grasps: spec.grasps,
            home: spec.home,
            free: FreeCoordinates {
                free: (0..6).collect(),
                dependent: vec![],
                dependent_move: false,
            },
            reference_pose: x0,
            reference_joints: [vec![], vec![]],
        };
        let joints = model.joints(&x0, None)?;
        model.reference_joints = joints;
        model.free = model.compute_free_coordinates()?;
        Ok(model)
    }

    /// Whether the dependent object coordinates move with the free ones (see
    /// [`FreeCoordinates::dependent_move`]).
    pub fn dependent_coordinates_move(&self) -> bool {
        self.free.dependent_move
    }

    /// Checks full object poses (each 6) against the manifold: their free coordinates
    /// are completed one after another from the reference state (each from the last, so
    /// a path stays on one branch), and their dependent coordinates must be what the
    /// closed chain gives there, to 1e-9 (m or rad). `what` names the poses in errors.
    /// Allocates (set-up).
    pub fn check_poses_on_manifold(&self, poses: &[&[f64]], what: &str) -> Result<()> {
        // A new workspace starts at the reference pose and joints.
        let mut data = DualArmData::new(self);
        for (r, pose) in poses.iter().enumerate() {
            check_vector("object pose", pose, 6)?;
            let xi: Vec<f64> = self.free.free.iter().map(|&i| pose[i]).collect();
            complete(self, &mut data, &xi).map_err(|e| Error::Infeasible {
                what: "trajectory",
                detail: format!("{what}[{r}]: the plate cannot take its free coordinates ({}): {e}", self.free.names().join(", ")),
            })?;
            for &i in &self.free.dependent {
                if !((pose[i] - data.x0[i]).abs() <= 1e-9) {
                    return Err(Error::Infeasible {
                        what: "trajectory",
                        detail: format!(
                            "{what}[{r}]: {} is {}, but at its free coordinates ({}) the closed chain puts it at {} (dependent coordinates follow from the free ones)",
                            COORDINATE_NAMES[i],
                            crate::error::Num(pose[i]),
                            self.free.names().join(", "),
                            crate::error::Num(data.x0[i])
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// The same system under gravity `g` m/s^2 along world -z (0 switches it off).
    pub fn with_gravity(&self, g: f64) -> Result<DualArmModel> {
        let rename = |e: Error| match e {
            // One world, one gravity: the system is at fault, not robot 1.
            Error::InvalidModel { field, reason, .. } => Error::InvalidModel {
                model: "dual arm".into(),
                field,
                reason,
            },
            other => other,
        };
        let mut m = self.clone();
        m.arms = [self.arms[0].with_gravity(g).map_err(rename)?, self.arms[1].with_gravity(g).map_err(rename)?];
        Ok(m)
    }

    /// Gravity along world -z, m/s^2 (9.81 by default; 0 for passive energy checks):
    /// the arms' value, which [`DualArmModel::new`] requires them to share.
    #[inline]
    pub fn gravity(&self) -> f64 {
        self.arms[0].gravity
    }

    /// Number of joints of both arms, `n1 + n2`.
    pub fn joint_count(&self) -> usize {
        self.arms[0].dof() + self.arms[1].dof()
    }

    /// Tool pose of arm i in its own base frame when the object is at `x0`.
    pub fn tool_target(&self, i: usize, x0: &Vector6<f64>) -> Pose {
        let world = object_pose(x0).compose(&self.grasps[i]);
        self.arms[i].base.inverse().compose(&world)
    }

    /// Both arms' joint vectors for the object pose `x0`. The IK branch of arm i is the
    /// solution nearest (wrapped angles) to `seeds[i]`, or to `home[i]` without seeds, so a
    /// path solved pose after pose with the previous joints as seeds stays continuous.
    /// Arms with a closed form use it; others use the numeric solver from the seed.
    pub fn joints(&self, x0: &Vector6<f64>, seeds: Option<[&[f64]; 2]>) -> Result<[Vec<f64>; 2]> {
        check_vector("x0", x0.as_slice(), 6)?;
        let mut out: [Vec<f64>; 2] = [vec![], vec![]];
        for i in 0..2 {
            let arm = &self.arms[i];
            let seed: &[f64] = match seeds {
                Some(s) => s[i],
                None => &self.home[i],
            };
            check_vector("seed", seed, arm.dof())?;
            let target = self.tool_target(i, x0);
            out[i] = if ik::supports_closed_form(arm) {
                let sols = ik::closed_form(arm, &target, &ik::IkOptions::default())?;
                let best = ik::nearest_solution(&sols.solutions, seed).ok_or_else(|| Error::Infeasible {
                    what: "object pose",
                    detail: format!("{} has no inverse-kinematics solution", arm.name),
                })?;
                sols.solutions[best].clone()
            } else {
                let mut data = ArmData::new(arm);
                ik::numeric(arm, &mut data, &target, seed, &ik::NumericIkOptions::default()).map_err(|e| match e {
                    // Say which arm could not be placed (the solver's message does not).
                    Error::NoConvergence { .. } => Error::Infeasible {
                        what: "object pose",
                        detail: format!("{}: the tool pose was not reached from the seed ({e})", arm.name),
                    },
                    other => other,
                })?
            };
        }
        Ok(out)
    }

    /// Free coordinates: the null space of the system Jacobian (eq. 10) at the reference
    /// pose gives the feasible object velocities; the k coordinates whose rows of that
    /// basis are best conditioned (largest smallest singular value) are free.
    fn compute_free_coordinates(&self) -> Result<FreeCoordinates> {
        // A new workspace starts at the reference pose and joints.
        let mut data = DualArmData::new(self);
        system_jacobian(self, &mut data);
        let basis = feasible_object_velocities(&data)?;
        let k = basis.ncols();
        if k == 0 {
            return Err(Error::Infeasible {
                what: "object motion",
                detail: "the closed chain is rigid: no feasible object velocity at the reference pose".into(),
            });
        }
        let by_count = self.joint_count() - 6;
        if k > by_count {
            // Both arms move their tools without self-motion (else the basis would have
            // failed above), yet the plate has more freedom than the count: the 12 grasp
            // constraints are dependent, as for arms that cannot leave a plane.
            return Err(Error::Unsupported {
                what: "the closed chain",
                model: "these arms".into(),
                reason: format!(
                    "the 12 grasp constraints are dependent at the reference pose: the plate has {k} feasible directions where {} + {} joints give {by_count} by count (arms whose tools cannot leave a plane?), and the closed-chain solvers need independent constraints",
                    self.arms[0].dof(),
                    self.arms[1].dof()
                ),
            });
        }
        let mut best: Option<(f64, Vec<usize>)> = None;
        for mask in 0u32..64 {
            if mask.count_ones() as usize != k {
                continue;
            }
            let idx: Vec<usize> = (0..6).filter(|i| mask & (1 << i) != 0).collect();
            let sub = DMatrix::from_fn(k, k, |r, c| basis[(idx[r], c)]);
            let smin = sub.singular_values().min();
            let better = match &best {
                None => true,
                Some((b, bidx)) => smin > b * (1.0 + 1e-9) || (smin > b * (1.0 - 1e-9) && idx < *bidx),
            };
            if better {
                best = Some((smin, idx));
            }
        }
        let (smin, free) = best.ok_or_else(|| Error::Singular {
            during: "free coordinates",
            detail: "no coordinate subset".into(),
        })?;
        if smin < 1e-6 {
            return Err(Error::Singular {
                during: "free coordinates",
                detail: format!("no subset of object coordinates parametrises the {k} feasible directions (best sigma_min {smin:.3e})"),
            });
        }
        let dependent: Vec<usize> = (0..6).filter(|i| !free.contains(i)).collect();
        let dependent_move = dependent.iter().any(|&i| basis.row(i).amax() > 1e-9);
        Ok(FreeCoordinates { free, dependent, dependent_move })
    }
}

/// The closed chain's mobility by count is `n1 + n2 - 6` (the plate's 6 coordinates and
/// both arms' joints under 12 grasp constraints); the closed-chain solvers take exactly
/// 12 independent constraints, so each arm has at most 6 joints (more move with the tool
/// held: self-motion) and both together at least 7 (the plate keeps a free coordinate).
fn check_mobility(arms: &[ArmModel; 2]) -> Result<()> {
    let unsupported = |reason: String| Error::Unsupported {
        what: "the closed chain",
        model: "these arms".into(),
        reason,
    };
    for (i, arm) in arms.iter().enumerate() {
        if arm.dof() > 6 {
            return Err(unsupported(format!(
                "robot {} ({}) has {} joints: an arm of more than 6 moves with its tool held (self-motion), and redundant arms are not supported",
                i + 1,
                arm.name,
                arm.dof()
            )));
        }
    }
    let (n1, n2) = (arms[0].dof(), arms[1].dof());
    if n1 + n2 < 7 {
        return Err(unsupported(format!(
            "robot 1 ({n1} joints) and robot 2 ({n2} joints) hold the plate rigidly: {n1} + {n2} - 6 = {} degrees of freedom by count, and the plate needs at least one (7 to 12 joints in all)",
            n1 as i64 + n2 as i64 - 6
        )));
    }
    Ok(())
}

/// Fills the world Jacobians, the rate maps and `data.system_jacobian` (eq. 11) at
/// `data.q`, `data.x0` (also runs forward kinematics of both arms).
pub fn system_jacobian(model: &DualArmModel, data: &mut DualArmData) {
    let n1 = model.arms[0].dof();
    let offsets = [0, n1];
    let nq = model.joint_count();
    let po = object_pose(&data.x0);
    for i in 0..2 {
        let arm = &model.arms[i];
        let ad = &mut data.arm[i];
        kinematics::forward_kinematics(arm, ad, data.q[i].as_slice());
        kinematics::jacobian(arm, ad);
        ad.world_jacobian(arm, &mut data.world_jacobian[i]);
        let r = po.rot * model.grasps[i].pos;
        data.rate_map[i] = rate_map(&data.x0, &r);
        fill_block_rows(&mut data.system_jacobian, i, offsets[i], nq, &data.world_jacobian[i], &data.rate_map[i]);
    }
}

/// Rows `6i..6i+6` of eq. (11)'s layout: `[.. J_i at column offset .. | -R_0i]`.
fn fill_block_rows(out: &mut DMatrix<f64>, i: usize, offset: usize, nq: usize, j: &Matrix6xX<f64>, r0: &Matrix6<f64>) {
    for r6 in 0..6 {
        for c in 0..out.ncols() {
            out[(6 * i + r6, c)] = 0.0;
        }
        for c in 0..j.ncols() {
            out[(6 * i + r6, offset + c)] = j[(r6, c)];
        }
        for c in 0..6 {
            out[(6 * i + r6, nq + c)] = -r0[(r6, c)];
        }
    }
}

/// Fills `data.world_jacobian_dot`, `data.rate_map_dot` and `data.system_jacobian_dot`
/// for the joint rates `qd` (n1 + n2) and `x0_dot`; call after [`system_jacobian`].
pub fn system_jacobian_dot(model: &DualArmModel, data: &mut DualArmData, qd: &[f64], x0_dot: &Vector6<f64>) {
    let n1 = model.arms[0].dof();
    let offsets = [0, n1];
    let nq = model.joint_count();
    let po = object_pose(&data.x0);
    for i in 0..2 {
        let arm = &model.arms[i];
        let qdi = &qd[offsets[i]..offsets[i] + arm.dof()];
        let ad = &mut data.arm[i];
        kinematics::jacobian_dot(arm, ad, qdi);
        ad.world_jacobian_dot(arm, &mut data.world_jacobian_dot[i]);
        let r = po.rot * model.grasps[i].pos;
        data.rate_map_dot[i] = rate_map_dot(&data.x0, x0_dot, &r);
        fill_block_rows(&mut data.system_jacobian_dot, i, offsets[i], nq, &data.world_jacobian_dot[i], &data.rate_map_dot[i]);
    }
}

/// Orthonormal basis (6 x k) of the feasible object velocities `x0_dot` at the state of
/// `data.system_jacobian`: the `x0_dot` block of its null space. Allocates (model set-up
/// and analysis, not the loop).
pub fn feasible_object_velocities(data: &DualArmData) -> Result<DMatrix<f64>> {
    let j = &data.system_jacobian;
    let nn = j.ncols();
    // The SVD of J itself (not the eigenvectors of J^T J, which square its condition),
    // padded with zero rows to a square matrix so that V is complete.
    let mut square = DMatrix::zeros(nn.max(j.nrows()), nn);
    square.view_mut((0, 0), (j.nrows(), nn)).copy_from(j);
    let svd = square.svd(false, true);
    let v_t = svd.v_t.as_ref().ok_or_else(|| Error::Singular {
        during: "feasible object velocities",
        detail: "SVD failed".into(),
    })?;
    let smax = svd.singular_values.max().max(f64::MIN_POSITIVE);
    let null: Vec<usize> = (0..nn).filter(|&i| svd.singular_values[i] < 1e-9 * smax).collect();
    if null.is_empty() {
        return Ok(DMatrix::zeros(6, 0));
    }
    let nx = DMatrix::from_fn(6, null.len(), |r, c| v_t[(null[c], nn - 6 + r)]);
    // Orthonormalise the x0 block (its rank is k when both Jacobians have full column rank).
    let svd = nx.svd(true, false);
    let u = svd.u.ok_or_else(|| Error::Singular {
        during: "feasible object velocities",
        detail: "SVD failed".into(),
    })?;
    let smax = svd.singular_values.max();
    let rank = svd.singular_values.iter().filter(|s| **s > 1e-8 * smax.max(1e-300)).count();
    if rank < null.len() {
        return Err(Error::Singular {
            during: "feasible object velocities",
            detail: format!(
                "{} self-motions of the arms leave the object still (an arm Jacobian is rank deficient)",
                null.len() - rank
            ),
        });
    }
    Ok(u.columns(0, rank).into_owned())
}

/// Puts the system on the manifold at the free coordinates `xi` (k): solves the
/// dependent object coordinates and both arms' joints by Newton's method on the grasp
/// constraints, from `data.x0`, `data.q` as the initial guess (so a path stays on one
/// branch). Writes `data.x0`, `data.q` and leaves `data.system_jacobian` (and the world
/// Jacobians, rate maps and arm kinematics) evaluated there; on failure `x0` and `q` keep
/// their previous values.
pub fn complete(model: &DualArmModel, data: &mut DualArmData, xi: &[f64]) -> Result<()> {
    let k = model.free.free.len();
    check_vector("xi", xi, k)?;
    data.backup_x0 = data.x0;
    for i in 0..2 {
        data.backup_q[i].copy_from(&data.q[i]);
    }
    for (j, &i) in model.free.free.iter().enumerate() {
        data.x0[i] = xi[j];
    }
    let result = newton_on_manifold(model, data);
    if result.is_err() {
        restore(data);
    }
    result
}

/// Puts back the pose and joints from before the last [`complete`] (for callers whose
/// later stages fail, so that nothing is left half-updated).
pub fn restore(data: &mut DualArmData) {
    data.x0 = data.backup_x0;
    for i in 0..2 {
        let (q, b) = (&mut data.q[i], &data.backup_q[i]);
        q.copy_from(b);
    }
}

pub(crate) const NEWTON_TOL: f64 = 1e-13;
/// Relative LU pivot below which the tangent map is reported singular.
const TANGENT_PIVOT_TOLERANCE: f64 = 1e-6;
pub(crate) const NEWTON_ITERATIONS: usize = 30;

fn grasp_residual(model: &DualArmModel, data: &DualArmData, out: &mut DVector<f64>) -> f64 {
    let po = object_pose(&data.x0);
    let mut norm2: f64 = 0.0;
    for i in 0..2 {
        let tool = data.arm[i].tool_world(&model.arms[i]);
        let target = po.compose(&model.grasps[i]);
        let dp = tool.pos - target.pos;
        let dr = rotation_vector(&(tool.rot * target.rot.transpose()));
        for k in 0..3 {
            out[6 * i + k] = dp[k];
            out[6 * i + 3 + k] = dr[k];
        }
        norm2 += dp.norm_squared() + dr.norm_squared();
    }
    norm2.sqrt()
}

fn newton_on_manifold(model: &DualArmModel, data: &mut DualArmData) -> Result<()> {
    let nq = model.joint_count();
    let n1 = model.arms[0].dof();
    let unknowns = nq + model.free.dependent.len();
    if unknowns != 12 {
        return Err(Error::Unsupported {
            what: "completing the object pose",
            model: "dual arm".into(),
            reason: format!("{unknowns} unknowns for 12 grasp constraints (redundant arms are not supported)"),
        });
    }
    let mut residual = f64::INFINITY;
    for _ in 0..NEWTON_ITERATIONS {
        system_jacobian(model, data);
        let mut rhs = std::mem::take(&mut data.newton_rhs);
        residual = grasp_residual(model, data, &mut rhs);
        if !residual.is_finite() {
            data.newton_rhs = rhs;
            break;
        }
        if residual < NEWTON_TOL {
            data.newton_rhs = rhs;
            return Ok(());
        }
        for r in 0..12 {
            for c in 0..nq {
                data.newton[(r, c)] = data.system_jacobian[(r, c)];
            }
            for (j, &d) in model.free.dependent.iter().enumerate() {
                data.newton[(r, nq + j)] = data.system_jacobian[(r, nq + d)];
            }
        }
        if linalg::lu_in_place(&mut data.newton, &mut data.newton_perm, 1e-13).is_err() {
            data.newton_rhs = rhs;
            return Err(Error::Singular {
                during: "closed-chain Newton solve",
                detail: "the grasp constraints are singular at this configuration".into(),
            });
        }
        linalg::lu_solve_in_place(&data.newton, &data.newton_perm, rhs.as_mut_slice(), data.newton_work.as_mut_slice());
        for c in 0..n1 {
            data.q[0][c] -= rhs[c];
        }
        for c in n1..nq {
            data.q[1][c - n1] -= rhs[c];
        }
        for (j, &d) in model.free.dependent.iter().enumerate() {
            data.x0[d] -= rhs[nq + j];
        }
        data.newton_rhs = rhs;
    }
    Err(Error::NoConvergence {
        solver: "closed-chain Newton solve",
        iterations: NEWTON_ITERATIONS,
        residual,
        tolerance: NEWTON_TOL,
    })
}

/// Fills `data.gamma` (N x k): the velocity map from `xi_dot` to `[q1_dot; q2_dot;
/// x0_dot]`, the unique solution of `J Gamma = 0`, `S Gamma = I` (`S` selects the free
/// coordinates). Call after [`system_jacobian`].
pub fn tangent_map(model: &DualArmModel, data: &mut DualArmData) -> Result<()> {
    factor_square(model, data)?;
    let nn = data.square.nrows();
    for j in 0..model.free.free.len() {
        data.rhs.fill(0.0);
        data.rhs[12 + j] = 1.0;
        linalg::lu_solve_in_place(&data.square, &data.perm, data.rhs.as_mut_slice(), data.work.as_mut_slice());
        for r in 0..nn {
            data.gamma[(r, j)] = data.rhs[r];
        }
    }
    Ok(())
}

/// Fills `data.gamma_dot` (N x k) `= d/dt Gamma` along the motion `xi_dot`:
/// `J Gamma_dot = -J_dot Gamma`, `S Gamma_dot = 0`. Call after [`tangent_map`] and
/// [`system_jacobian_dot`] (whose rates must be `Gamma xi_dot`).
pub fn tangent_map_dot(model: &DualArmModel, data: &mut DualArmData) {
    let nn = data.square.nrows();
    let k = model.free.free.len();
    for j in 0..k {
        for r in 0..12 {
            let mut s = 0.0;
            for c in 0..nn {
                s -= data.system_jacobian_dot[(r, c)] * data.gamma[(c, j)];
            }
            data.rhs[r] = s;
        }
        for r in 12..nn {
            data.rhs[r] = 0.0;
        }
        linalg::lu_solve_in_place(&data.square, &data.perm, data.rhs.as_mut_slice(), data.work.as_mut_slice());
        for r in 0..nn {
            data.gamma_dot[(r, j)] = data.rhs[r];
        }
    }
}

/// LU-factors `[J; S]` into `data.square`.
fn factor_square(model: &DualArmModel, data: &mut DualArmData) -> Result<()> {
    let nn = data.square.nrows();
    let nq = model.joint_count();
    let k = model.free.free.len();
    if 12 + k != nn {
        return Err(Error::Singular {
            during: "tangent map",
            detail: format!("{} constraints and {k} free coordinates for {nn} coordinates: the grasp constraints are dependent", 12),
        });
    }
    for r in 0..12 {
        for c in 0..nn {
            data.square[(r, c)] = data.system_jacobian[(r, c)];
        }
    }
    for (j, &fi) in model.free.free.iter().enumerate() {
        for c in 0..nn {
            data.square[(12 + j, c)] = 0.0;
        }
        data.square[(12 + j, nq + fi)] = 1.0;
    }
    // A pivot below 1e-6 of the largest entry means an arm within about 1e-6 rad of a
    // singularity: Gamma (and M_bar) would be dominated by round-off, so say so.
    linalg::lu_in_place(&mut data.square, &mut data.perm, TANGENT_PIVOT_TOLERANCE).map_err(|_| Error::Singular {
        during: "tangent map",
        detail: "the closed chain is at a singular configuration (the free coordinates do not parametrise it here)".into(),
    })
}

/// Joint rates and object velocity for free-coordinate rates `xi_dot`: writes `out`
/// (N) `= Gamma xi_dot`. Call after [`tangent_map`].
pub fn velocities(data: &DualArmData, xi_dot: &[f64], out: &mut DVector<f64>) {
    data.gamma.mul_to(&DVector::from_column_slice(xi_dot), out);
}

impl DualArmModel {
    /// The paper's set-up (section 5, DESIGN.md §3.2): robot 1 at the world origin,
    /// robot 2 at (0.5, 0, 0) rotated by pi about z; the 0.16 x 0.10 m, 0.25 kg plate;
    /// grasps at (-+0.08, 0, 0) of the plate with each approach axis (DH z_5) along the
    /// plate's x axis pointing at its centre, and each tool x axis along the plate's z
    /// axis (the paper leaves the rotation about the approach axis open; with this choice
    /// robot 1's joint 5 equals the plate roll, robot 2's its negative, on the default branches). The reference pose
    /// is the paper's initial pose `[0.12, 0, 0.2, 0.15, 0, 0]`.
    pub fn paper() -> Result<DualArmModel> {
        use crate::model::presets::paper_arm_spec;
        let base2 = Pose::new(
            Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0),
            Vec3::new(0.5, 0.0, 0.0),
        );
        let arm1 = ArmModel::new(paper_arm_spec("robot1", Pose::identity()))?;
        let arm2 = ArmModel::new(paper_arm_spec("robot2", base2))?;
        // Columns: tool x, y, z in object coordinates.
        let g1 = Pose::new(
            Matrix3::new(0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 1.0, 0.0, 0.0),
            Vec3::new(-0.08, 0.0, 0.0),
        );
        let g2 = Pose::new(
            Matrix3::new(0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0),
            Vec3::new(0.08, 0.0, 0.0),
        );
        DualArmModel::new(DualArmSpec {
            arms: [arm1, arm2],
            payload: Payload::paper(),
            grasps: [g1, g2],
            home: [PAPER_HOME_1.to_vec(), PAPER_HOME_2.to_vec()],
            reference_pose: PAPER_INITIAL_POSE,
        })
    }
}

/// The paper's initial object pose, section 5.
pub const PAPER_INITIAL_POSE: [f64; 6] = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0];
/// The paper's final object pose, section 5.
pub const PAPER_FINAL_POSE: [f64; 6] = [0.15, 0.0, 0.1, 0.3, 0.1, 0.0];
/// Branch reference of robot 1 in the paper set-up: base not flipped (joint 1 = 0, so
/// joint 5 = +roll), elbow up (above the shoulder-wrist line). Robot 1's wrist centre
/// lies behind its own base axis (DESIGN.md §3.2), hence the folded-back shoulder.
pub const PAPER_HOME_1: [f64; 5] = [0.0, -1.3, -2.5, 2.2, 0.0];
/// Branch reference of robot 2: base not flipped, elbow up (joint 5 = -roll).
pub const PAPER_HOME_2: [f64; 5] = [0.0, -1.6, 2.3, -2.2, 0.0];

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn lerp(a: &[f64; 6], b: &[f64; 6], s: f64) -> Vector6<f64> {
        Vector6::from_fn(|i, _| a[i] + s * (b[i] - a[i]))
    }

    #[test]
    fn gravity_is_one_value_that_every_copy_keeps_and_the_dynamics_read() {
        let m = DualArmModel::paper().unwrap().with_gravity(3.7).unwrap();
        assert_eq!(m.gravity(), 3.7);
        let arm = &m.arms[1];
        // The copies that used to rebuild the arm from its spec (and reset g to 9.81).
        let lighter = arm.with_links(arm.links.clone()).unwrap();
        let moved = arm.with_base(arm.base).unwrap();
        for a in [&lighter, &moved] {
            assert_eq!(a.gravity(), 3.7);
            assert_eq!(a.gravity_base, arm.gravity_base);
        }
        // Gravity torques are linear in g: at rest the RNEA under 3.7 is 3.7/9.81 of
        // the one under standard gravity (robot 2's base is turned, so its base-frame
        // gravity vector is not the world's).
        let standard = DualArmModel::paper().unwrap();
        let q = &m.reference_joints[1];
        let mut d = crate::kinematics::ArmData::new(arm);
        crate::dynamics::gravity(arm, &mut d, q);
        let g37 = d.gravity.clone();
        crate::dynamics::gravity(&standard.arms[1], &mut d, q);
        let scaled = &d.gravity * (3.7 / crate::spatial::GRAVITY);
        assert!((g37 - scaled).norm() < 1e-12 * (1.0 + d.gravity.norm()));
        // One plant, one world: arms under different gravity are refused.
        let err = DualArmModel::new(DualArmSpec {
            arms: [standard.arms[0].clone(), arm.clone()],
            payload: standard.payload,
            grasps: standard.grasps,
            home: standard.home.clone(),
            reference_pose: PAPER_INITIAL_POSE,
        })
        .unwrap_err();
        assert!(matches!(err, Error::InvalidModel { field: "gravity", .. }), "{err}");
    }

    #[test]
    fn paper_free_coordinates_are_x_z_roll_pitch() {
        let m = DualArmModel::paper().unwrap();
        assert_eq!(m.free.names(), vec!["x", "z", "roll", "pitch"]);
        assert_eq!(m.free.dependent, vec![1, 5]);
    }

    #[test]
    fn paper_arms_reach_the_whole_plate_path_and_hold_the_grasps_exactly() {
        let m = DualArmModel::paper().unwrap();
        let mut prev = m.reference_joints.clone();
        for k in 0..=200 {
            let x0 = lerp(&PAPER_INITIAL_POSE, &PAPER_FINAL_POSE, k as f64 / 200.0);
            let j = m.joints(&x0, Some([&prev[0], &prev[1]])).unwrap();
            for i in 0..2 {
                // continuity along the path: the branch does not jump
                let jump = j[i].iter().zip(&prev[i]).map(|(a, b)| ik::wrap(a - b).abs()).fold(0.0, f64::max);
                assert!(jump < 0.05, "arm {i} jumps by {jump} at sample {k}");
                let mut ad = ArmData::new(&m.arms[i]);
                kinematics::forward_kinematics(&m.arms[i], &mut ad, &j[i]);
                let want = object_pose(&x0).compose(&m.grasps[i]);
                let got = ad.tool_world(&m.arms[i]);
                assert!((got.pos - want.pos).norm() < 1e-12);
                assert!((got.rot - want.rot).abs().max() < 1e-12);
            }
            // The first joints stay fixed (the arm planes face each other).
            assert!(ik::wrap(j[0][0] - m.reference_joints[0][0]).abs() < 1e-12);
            assert!(ik::wrap(j[1][0] - m.reference_joints[1][0]).abs() < 1e-12);
            prev = j;
        }
    }

    #[test]
    fn out_of_plane_object_pose_is_refused_naming_the_arm() {
        let m = DualArmModel::paper().unwrap();
        let mut x0 = Vector6::from_row_slice(&PAPER_INITIAL_POSE);
        x0[1] = 0.01;
        let e = m.joints(&x0, None).unwrap_err();
        assert!(e.to_string().contains("robot1"), "{e}");
    }

    #[test]
    fn feasible_velocities_span_x_z_roll_pitch_exactly() {
        let m = DualArmModel::paper().unwrap();
        let mut d = DualArmData::new(&m);
        let x0 = lerp(&PAPER_INITIAL_POSE, &PAPER_FINAL_POSE, 0.37);
        let j = m.joints(&x0, None).unwrap();
        d.x0 = x0;
        d.q = [DVector::from_column_slice(&j[0]), DVector::from_column_slice(&j[1])];
        system_jacobian(&m, &mut d);
        let basis = feasible_object_velocities(&d).unwrap();
        assert_eq!(basis.ncols(), 4);
        // y and yaw rows vanish: projection of e_y, e_yaw on the basis is zero.
        for r in [1usize, 5] {
            assert!(basis.row(r).norm() < 1e-9, "row {r}: {}", basis.row(r).norm());
        }
    }

    /// Joints of [`puma_pair`]'s arms at its reference pose.
    pub(crate) const PUMA_PAIR_JOINTS: [[f64; 6]; 2] = [[0.3, -0.6, 0.4, 0.5, -0.7, 0.2], [-0.4, -0.5, 0.6, -0.3, 0.8, -0.1]];

    /// Two PUMA-560 arms holding the paper's plate: arm 1 at the origin in a generic pose,
    /// the object held 0.3 m ahead of its tool, arm 2's base placed so that a generic joint
    /// vector of it reaches grasp 2 (all six object coordinates free).
    pub(crate) fn puma_pair() -> DualArmModel {
        let [q1, q2] = PUMA_PAIR_JOINTS;
        let arm1 = ArmModel::puma560();
        let g1 = Pose::new(rot_from_rpy(&Vec3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0)), Vec3::new(-0.15, 0.0, 0.0));
        let g2 = Pose::new(rot_from_rpy(&Vec3::new(0.0, -std::f64::consts::FRAC_PI_2, 0.0)), Vec3::new(0.15, 0.0, 0.0));
        let mut d1 = ArmData::new(&arm1);
        kinematics::forward_kinematics(&arm1, &mut d1, &q1);
        let obj = d1.tool_world(&arm1).compose(&g1.inverse());
        let arm2_local = ArmModel::puma560();
        let mut d2 = ArmData::new(&arm2_local);
        kinematics::forward_kinematics(&arm2_local, &mut d2, &q2);
        let base2 = obj.compose(&g2).compose(&d2.tool().inverse());
        let arm2 = arm2_local.with_base(base2).unwrap();
        let x0 = pose_coordinates(&obj);
        DualArmModel::new(DualArmSpec {
            arms: [arm1, arm2],
            payload: Payload::paper(),
            grasps: [g1, g2],
            home: [q1.to_vec(), q2.to_vec()],
            reference_pose: [x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]],
        })
        .unwrap()
    }

    #[test]
    fn two_puma_arms_give_the_object_all_six_freedoms() {
        let m = puma_pair();
        let [q1, q2] = PUMA_PAIR_JOINTS;
        assert_eq!(m.free.free, vec![0, 1, 2, 3, 4, 5]);
        for i in 0..6 {
            assert!((m.reference_joints[0][i] - q1[i]).abs() < 1e-9);
            assert!((m.reference_joints[1][i] - q2[i]).abs() < 1e-9);
        }
    }

    #[test]
    fn tangent_map_satisfies_the_constraints_and_its_derivative_matches_finite_differences() {
        let m = DualArmModel::paper().unwrap();
        let mut d = DualArmData::new(&m);
        let xi = [0.13, 0.17, 0.2, 0.04];
        let xid = [0.05, -0.08, 0.3, -0.2];
        complete(&m, &mut d, &xi).unwrap();
        system_jacobian(&m, &mut d);
        tangent_map(&m, &mut d).unwrap();
        assert!((&d.system_jacobian * &d.gamma).abs().max() < 1e-12);
        let nq = m.joint_count();
        let v = &d.gamma * DVector::from_column_slice(&xid);
        let x0d = Vector6::from_fn(|r, _| v[nq + r]);
        system_jacobian_dot(&m, &mut d, &v.as_slice()[..nq], &x0d);
        tangent_map_dot(&m, &mut d);
        let h = 1e-6;
        let mut gam = [DMatrix::zeros(0, 0), DMatrix::zeros(0, 0)];
        for (s, sign) in [(0usize, 1.0), (1, -1.0)] {
            let mut ds = d.clone();
            let xs: Vec<f64> = xi.iter().zip(&xid).map(|(a, b)| a + sign * h * b).collect();
            complete(&m, &mut ds, &xs).unwrap();
            system_jacobian(&m, &mut ds);
            tangent_map(&m, &mut ds).unwrap();
            gam[s] = ds.gamma.clone();
        }
        let fd = (&gam[0] - &gam[1]) / (2.0 * h);
        assert!((fd - &d.gamma_dot).abs().max() < 1e-6, "{}", d.gamma_dot.abs().max());
    }
}
