//! The stable serialised form of the models, states and results (pickling, copying,
//! checkpoints). A flat little-endian byte stream: a header (`b"coopctl"`, the format
//! version, the type's tag), then each type's fields in declaration order: `f64` as its
//! IEEE-754 bits (exact, NaN and infinities kept), counts and integers as `u64`, strings
//! as a length and UTF-8 bytes. Derived data (workspaces, scratch buffers) is not
//! stored: it is rebuilt on decoding by the types' own constructors, so a decoded value
//! computes bit for bit what the original would.
//!
//! Decoding never panics: a short, foreign or corrupt stream is an
//! [`Error::InvalidArgument`] naming `state`.

use std::collections::HashSet;
use std::sync::Mutex;

use nalgebra::{DVector, Vector6};

use crate::closed_chain::{DualArmModel, FreeCoordinates};
use crate::disturbance::{Disturbance, DisturbanceTerm, JointValues, MeasurementNoise};
use crate::error::{Error, Result};
use crate::model::{ArmModel, DhJoint, JointLimit, Link};
use crate::payload::Payload;
use crate::plant::{Plant, PlantOptions, PlantState};
use crate::sim::{HoldMetrics, Outcome, Series, SimConfig, SimLog, SimMetrics, SimResult};
use crate::spatial::{Mat3, Pose, SpatialInertia, Vec3};
use crate::trajectory::{Piecewise, PiecewiseKind, Quintic, Trajectory};

/// Version of the byte layout; a stream of another version is refused.
pub const FORMAT_VERSION: u64 = 2;
const MAGIC: &[u8; 7] = b"coopctl";

/// Appends fields to a byte buffer.
#[derive(Debug, Default)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    pub fn new() -> Writer {
        Writer::default()
    }
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn usize(&mut self, v: usize) {
        self.u64(v as u64);
    }
    pub fn bool(&mut self, v: bool) {
        self.u64(u64::from(v));
    }
    pub fn str(&mut self, s: &str) {
        self.usize(s.len());
        self.buf.extend_from_slice(s.as_bytes());
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.usize(v.len());
        for &x in v {
            self.f64(x);
        }
    }
    pub fn usizes(&mut self, v: &[usize]) {
        self.usize(v.len());
        for &x in v {
            self.usize(x);
        }
    }
    pub fn put<T: Codec + ?Sized>(&mut self, v: &T) {
        v.encode(self);
    }
}

/// Reads fields back, refusing a stream that ends early or holds nonsense.
#[derive(Debug)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

/// Entries a decoded count may claim at most per remaining byte (each entry takes at
/// least one byte), so a corrupt count cannot make decoding allocate without bound.
fn corrupt(reason: impl Into<String>) -> Error {
    Error::InvalidArgument {
        what: "state",
        reason: reason.into(),
    }
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Reader<'a> {
        Reader { buf, pos: 0 }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len()).ok_or_else(|| {
            corrupt(format!(
                "the serialised form ends early (needed {n} bytes at offset {} of {})",
                self.pos,
                self.buf.len()
            ))
        })?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn word(&mut self) -> Result<[u8; 8]> {
        let s = self.take(8)?;
        let mut b = [0u8; 8];
        b.copy_from_slice(s);
        Ok(b)
    }
    pub fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_bits(u64::from_le_bytes(self.word()?)))
    }
    pub fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.word()?))
    }
    pub fn usize(&mut self) -> Result<usize> {
        let v = self.u64()?;
        usize::try_from(v).map_err(|_| corrupt(format!("count {v} does not fit this platform")))
    }
    /// A count of entries of at least `min_bytes` bytes each, checked against what is left.
    fn count(&mut self, min_bytes: usize) -> Result<usize> {
        let n = self.usize()?;
        let left = self.buf.len() - self.pos;
        if n.saturating_mul(min_bytes.max(1)) > left {
            return Err(corrupt(format!("a count of {n} entries exceeds the {left} bytes left")));
        }
        Ok(n)
    }
    pub fn bool(&mut self) -> Result<bool> {
        match self.u64()? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(corrupt(format!("expected a bool (0 or 1), got {v}"))),
        }
    }
    pub fn string(&mut self) -> Result<String> {
        let n = self.count(1)?;
        let s = self.take(n)?;
        String::from_utf8(s.to_vec()).map_err(|_| corrupt("a string is not UTF-8"))
    }
    /// A string that must live for the program (names and error fields): interned, so
    /// decoding the same names again does not grow memory.
    pub fn static_str(&mut self) -> Result<&'static str> {
        Ok(intern(self.string()?))
    }
    pub fn f64s(&mut self) -> Result<Vec<f64>> {
        let n = self.count(8)?;
        (0..n).map(|_| self.f64()).collect()
    }
    pub fn f64s_len(&mut self, what: &str, len: usize) -> Result<Vec<f64>> {
        let v = self.f64s()?;
        if v.len() != len {
            return Err(corrupt(format!("{what}: expected {len} values, got {}", v.len())));
        }
        Ok(v)
    }
    pub fn usizes(&mut self) -> Result<Vec<usize>> {
        let n = self.count(8)?;
        (0..n).map(|_| self.usize()).collect()
    }
    pub fn get<T: Codec>(&mut self) -> Result<T> {
        T::decode(self)
    }
    pub fn vec<T: Codec>(&mut self) -> Result<Vec<T>> {
        let n = self.count(8)?;
        (0..n).map(|_| T::decode(self)).collect()
    }
    pub fn expect_tag(&mut self, tag: &str) -> Result<()> {
        let got = self.string()?;
        if got != tag {
            return Err(corrupt(format!("expected a serialised {tag}, got {got:?}")));
        }
        Ok(())
    }
    fn finish(&self) -> Result<()> {
        if self.pos != self.buf.len() {
            return Err(corrupt(format!("{} bytes left over after decoding", self.buf.len() - self.pos)));
        }
        Ok(())
    }
}

fn intern(s: String) -> &'static str {
    static NAMES: Mutex<Option<HashSet<&'static str>>> = Mutex::new(None);
    let mut guard = match NAMES.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    };
    let set = guard.get_or_insert_with(HashSet::new);
    if let Some(&known) = set.get(s.as_str()) {
        return known;
    }
    let leaked: &'static str = Box::leak(s.into_boxed_str());
    set.insert(leaked);
    leaked
}

/// A type with a serialised form.
pub trait Codec: Sized {
    /// The type's tag in the header, e.g. "DualArm".
    const TAG: &'static str;
    fn encode(&self, w: &mut Writer);
    fn decode(r: &mut Reader<'_>) -> Result<Self>;
}

/// The serialised form of `v`: header and fields.
pub fn to_bytes<T: Codec>(v: &T) -> Vec<u8> {
    let mut w = Writer::new();
    w.buf.extend_from_slice(MAGIC);
    w.u64(FORMAT_VERSION);
    w.str(T::TAG);
    v.encode(&mut w);
    w.into_bytes()
}

/// Reads a header and returns the tag, leaving the reader at the fields.
pub fn read_header<'a>(bytes: &'a [u8]) -> Result<(String, Reader<'a>)> {
    let mut r = Reader::new(bytes);
    let magic = r.take(MAGIC.len()).map_err(|_| corrupt("not a coopctl serialised form (too short)"))?;
    if magic != MAGIC {
        return Err(corrupt("not a coopctl serialised form (bad magic)"));
    }
    let v = r.u64()?;
    if v != FORMAT_VERSION {
        return Err(corrupt(format!(
            "serialised by format version {v}; this coopctl reads version {FORMAT_VERSION}"
        )));
    }
    let tag = r.string()?;
    Ok((tag, r))
}

/// Decodes a `T` from its serialised form (the whole stream).
pub fn from_bytes<T: Codec>(bytes: &[u8]) -> Result<T> {
    let (tag, mut r) = read_header(bytes)?;
    if tag != T::TAG {
        return Err(corrupt(format!("expected a serialised {}, got a {tag}", T::TAG)));
    }
    let v = T::decode(&mut r)?;
    r.finish()?;
    Ok(v)
}

/// Decodes fields after the header with `f`, then checks the stream is used up.
pub fn decode_rest<T>(mut r: Reader<'_>, f: impl FnOnce(&mut Reader<'_>) -> Result<T>) -> Result<T> {
    let v = f(&mut r)?;
    r.finish()?;
    Ok(v)
}

// --- building blocks -----------------------------------------------------------------

impl Codec for f64 {
    const TAG: &'static str = "f64";
    fn encode(&self, w: &mut Writer) {
        w.f64(*self);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        r.f64()
    }
}

impl Codec for Vec3 {
    const TAG: &'static str = "Vec3";
    fn encode(&self, w: &mut Writer) {
        for &x in self.iter() {
            w.f64(x);
        }
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Vec3::new(r.f64()?, r.f64()?, r.f64()?))
    }
}

impl Codec for Mat3 {
    const TAG: &'static str = "Mat3";
    fn encode(&self, w: &mut Writer) {
        // Column-major, as nalgebra stores it.
        for &x in self.iter() {
            w.f64(x);
        }
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        let mut v = [0.0; 9];
        for x in v.iter_mut() {
            *x = r.f64()?;
        }
        Ok(Mat3::from_column_slice(&v))
    }
}

impl Codec for Pose {
    const TAG: &'static str = "Pose";
    fn encode(&self, w: &mut Writer) {
        w.put(&self.rot);
        w.put(&self.pos);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Pose {
            rot: r.get()?,
            pos: r.get()?,
        })
    }
}

impl Codec for SpatialInertia {
    const TAG: &'static str = "SpatialInertia";
    fn encode(&self, w: &mut Writer) {
        w.f64(self.mass);
        w.put(&self.h);
        w.put(&self.i_o);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        Ok(SpatialInertia {
            mass: r.f64()?,
            h: r.get()?,
            i_o: r.get()?,
        })
    }
}

impl Codec for DhJoint {
    const TAG: &'static str = "DH";
    fn encode(&self, w: &mut Writer) {
        for v in [self.offset, self.d, self.a, self.alpha] {
            w.f64(v);
        }
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        Ok(DhJoint {
            offset: r.f64()?,
            d: r.f64()?,
            a: r.f64()?,
            alpha: r.f64()?,
        })
    }
}

impl Codec for Link {
    const TAG: &'static str = "Link";
    fn encode(&self, w: &mut Writer) {
        w.f64(self.mass);
        w.put(&self.com);
        w.put(&self.inertia);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        Ok(Link {
            mass: r.f64()?,
            com: r.get()?,
            inertia: r.get()?,
        })
    }
}

impl Codec for JointLimit {
    const TAG: &'static str = "JointLimit";
    fn encode(&self, w: &mut Writer) {
        w.f64(self.lower);
        w.f64(self.upper);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        Ok(JointLimit {
            lower: r.f64()?,
            upper: r.f64()?,
        })
    }
}

/// Every field, derived ones included, so a model changed after validation (a scaled
/// copy, another gravity) comes back exactly.
impl Codec for ArmModel {
    const TAG: &'static str = "Arm";
    fn encode(&self, w: &mut Writer) {
        w.str(&self.name);
        w.usize(self.joints.len());
        for j in &self.joints {
            w.put(j);
        }
        for l in &self.links {
            w.put(l);
        }
        match &self.limits {
            None => w.bool(false),
            Some(l) => {
                w.bool(true);
                for j in l {
                    w.put(j);
                }
            }
        }
        w.put(&self.base);
        for s in &self.inertia {
            w.put(s);
        }
        w.f64(self.gravity);
        w.put(&self.gravity_base);
        for &(s, c) in &self.alpha_sin_cos {
            w.f64(s);
            w.f64(c);
        }
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        let name = r.string()?;
        let n = r.count(32)?;
        let joints = (0..n).map(|_| r.get()).collect::<Result<Vec<DhJoint>>>()?;
        let links = (0..n).map(|_| r.get()).collect::<Result<Vec<Link>>>()?;
        let limits = if r.bool()? {
            Some((0..n).map(|_| r.get()).collect::<Result<Vec<JointLimit>>>()?)
        } else {
            None
        };
        let base = r.get()?;
        let inertia = (0..n).map(|_| r.get()).collect::<Result<Vec<SpatialInertia>>>()?;
        let gravity = r.f64()?;
        let gravity_base: Vec3 = r.get()?;
        let alpha_sin_cos = (0..n).map(|_| Ok((r.f64()?, r.f64()?))).collect::<Result<Vec<_>>>()?;
        // The constructor's checks on what it was built from (a corrupt stream must not
        // make a NaN model, whose solvers may never return), and the derived fields finite.
        let spec = crate::model::ArmSpec { name: name.clone(), joints: joints.clone(), links: links.clone(), limits: limits.clone(), base };
        crate::model::ArmModel::new(spec)
            .and_then(|m| m.with_gravity(gravity))
            .map_err(|e| corrupt(format!("arm {name:?}: {e}")))?;
        let derived = inertia.iter().flat_map(|s: &SpatialInertia| std::iter::once(s.mass).chain(s.h.iter().copied()).chain(s.i_o.iter().copied()));
        let mut derived = derived.chain(gravity_base.iter().copied()).chain(alpha_sin_cos.iter().flat_map(|&(s, c)| [s, c]));
        if derived.any(|v| !v.is_finite()) {
            return Err(corrupt(format!("arm {name:?}: a derived inertia, gravity or DH factor is not finite")));
        }
        Ok(ArmModel {
            name,
            joints,
            links,
            limits,
            base,
            inertia,
            gravity,
            gravity_base,
            alpha_sin_cos,
        })
    }
}

impl Codec for Payload {
    const TAG: &'static str = "Payload";
    fn encode(&self, w: &mut Writer) {
        w.f64(self.mass);
        w.put(&self.com);
        w.put(&self.inertia);
        w.put(&self.spatial);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        let p = Payload {
            mass: r.f64()?,
            com: r.get()?,
            inertia: r.get()?,
            spatial: r.get()?,
        };
        Payload::new(p.mass, p.com, p.inertia).map_err(|e| corrupt(format!("payload: {e}")))?;
        let s = &p.spatial;
        if !(s.mass.is_finite() && s.h.iter().chain(s.i_o.iter()).all(|v| v.is_finite())) {
            return Err(corrupt("payload: its spatial inertia is not finite"));
        }
        Ok(p)
    }
}

impl Codec for DualArmModel {
    const TAG: &'static str = "DualArm";
    fn encode(&self, w: &mut Writer) {
        for a in &self.arms {
            w.put(a);
        }
        w.put(&self.payload);
        for g in &self.grasps {
            w.put(g);
        }
        for h in &self.home {
            w.f64s(h);
        }
        w.usizes(&self.free.free);
        w.usizes(&self.free.dependent);
        w.usize(self.free.dependent_move as usize);
        w.f64s(self.reference_pose.as_slice());
        for q in &self.reference_joints {
            w.f64s(q);
        }
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        let arms = [r.get::<ArmModel>()?, r.get::<ArmModel>()?];
        if arms[0].gravity.to_bits() != arms[1].gravity.to_bits() {
            return Err(corrupt("the two arms carry different gravity"));
        }
        let payload = r.get()?;
        let grasps = [r.get()?, r.get()?];
        let home = [r.f64s_len("home[0]", arms[0].dof())?, r.f64s_len("home[1]", arms[1].dof())?];
        let free = FreeCoordinates {
            free: r.usizes()?,
            dependent: r.usizes()?,
            dependent_move: match r.usize()? {
                0 => false,
                1 => true,
                _ => return Err(corrupt("free coordinates: dependent_move is not a bool")),
            },
        };
        if free.free.iter().chain(&free.dependent).any(|&i| i >= 6) || free.free.len() + free.dependent.len() != 6 {
            return Err(corrupt("free coordinates: not a partition of the 6 pose coordinates"));
        }
        let reference_pose = Vector6::from_row_slice(&r.f64s_len("reference_pose", 6)?);
        let reference_joints = [
            r.f64s_len("reference_joints[0]", arms[0].dof())?,
            r.f64s_len("reference_joints[1]", arms[1].dof())?,
        ];
        for (what, g) in [("grasps[0]", &grasps[0]), ("grasps[1]", &grasps[1])] {
            let g: &Pose = g;
            crate::ik::check_pose(what, g).map_err(|e| corrupt(format!("dual arm: {e}")))?;
        }
        if home.iter().chain(&reference_joints).flatten().chain(reference_pose.iter()).any(|v| !v.is_finite()) {
            return Err(corrupt("dual arm: a home, reference pose or reference joint is not finite"));
        }
        Ok(DualArmModel {
            arms,
            payload,
            grasps,
            home,
            free,
            reference_pose,
            reference_joints,
        })
    }
}

/// The plant: model, options, state, step count, held torques and the integrator's
/// name; the workspaces are rebuilt (they carry nothing from one step to the next).
impl Codec for Plant {
    const TAG: &'static str = "Plant";
    fn encode(&self, w: &mut Writer) {
        w.put(&self.model);
        w.f64(self.options.projection_tolerance);
        w.usize(self.options.projection_iterations);
        w.f64(self.state.t);
        w.f64s(self.state.q.as_slice());
        w.f64s(self.state.qd.as_slice());
        w.usize(self.steps);
        w.f64s(self.last_tau.as_slice());
        w.str(self.integrator.name());
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        let model: DualArmModel = r.get()?;
        let options = PlantOptions {
            projection_tolerance: r.f64()?,
            projection_iterations: r.usize()?,
        };
        let n = model.joint_count();
        let t = r.f64()?;
        let q = r.f64s_len("plant q", n)?;
        let qd = r.f64s_len("plant qd", n)?;
        let steps = r.usize()?;
        let last_tau = r.f64s_len("plant last_tau", n)?;
        let integrator: Box<dyn crate::integrator::Integrator> = match r.string()?.as_str() {
            "rk4" => Box::new(crate::integrator::Rk4::new(n)),
            "semi_implicit_euler" => Box::new(crate::integrator::SemiImplicitEuler),
            o => return Err(corrupt(format!("plant integrator: unknown {o:?}"))),
        };
        // A plant at the model's reference pose (feasible by construction), then the state.
        let x0: Vec<f64> = model.reference_pose.iter().copied().collect();
        let seeds = model.reference_joints.clone();
        // At most a thousand iterations: a corrupt count (2^63) with a tolerance no
        // projection meets would loop for ever in the first step.
        if !(options.projection_tolerance.is_finite() && options.projection_tolerance > 0.0 && (1..=1000).contains(&options.projection_iterations)) {
            return Err(corrupt("plant: projection options out of range"));
        }
        if !(t.is_finite() && q.iter().chain(&qd).chain(&last_tau).all(|v| v.is_finite())) {
            return Err(corrupt("plant: a time, joint, rate or torque of the state is not finite"));
        }
        let mut plant = Plant::new(model, &x0, &[0.0; 6], Some([&seeds[0], &seeds[1]]))
            .map_err(|e| corrupt(format!("plant: its model has no plant at its reference pose: {e}")))?
            .with_integrator(integrator);
        plant.options = options;
        plant.state = PlantState {
            t,
            q: DVector::from_vec(q),
            qd: DVector::from_vec(qd),
        };
        plant.steps = steps;
        plant.last_tau = DVector::from_vec(last_tau);
        Ok(plant)
    }
}

impl Codec for Trajectory {
    const TAG: &'static str = "Trajectory";
    fn encode(&self, w: &mut Writer) {
        match self {
            Trajectory::Quintic(q) => {
                w.str("quintic");
                w.f64s(q.start());
                w.f64s(q.end());
                w.f64(q.duration());
            }
            Trajectory::Hold(x) => {
                w.str("hold");
                w.f64s(x);
            }
            Trajectory::Piecewise(p) => {
                w.str("piecewise");
                w.str(match p.kind {
                    PiecewiseKind::Via => "via",
                    PiecewiseKind::Sampled => "sampled",
                    PiecewiseKind::Hermite => "hermite",
                });
                let (times, k, coeffs) = p.parts();
                w.f64s(times);
                w.usize(k);
                w.usize(coeffs.len());
                for c in coeffs {
                    for &x in c {
                        w.f64(x);
                    }
                }
            }
        }
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        match r.string()?.as_str() {
            "quintic" => {
                let a = r.f64s()?;
                let b = r.f64s()?;
                Ok(Trajectory::Quintic(Quintic::new(&a, &b, r.f64()?)?))
            }
            "hold" => Trajectory::hold(&r.f64s()?),
            "piecewise" => {
                let kind = match r.string()?.as_str() {
                    "via" => PiecewiseKind::Via,
                    "sampled" => PiecewiseKind::Sampled,
                    "hermite" => PiecewiseKind::Hermite,
                    o => return Err(corrupt(format!("trajectory kind: unknown {o:?}"))),
                };
                let times = r.f64s()?;
                let k = r.usize()?;
                let n = r.count(48)?;
                let mut coeffs = Vec::with_capacity(n);
                for _ in 0..n {
                    let mut c = [0.0; 6];
                    for x in c.iter_mut() {
                        *x = r.f64()?;
                    }
                    coeffs.push(c);
                }
                Ok(Trajectory::Piecewise(Piecewise::from_parts(kind, times, k, coeffs)?))
            }
            o => Err(corrupt(format!("trajectory: unknown kind {o:?}"))),
        }
    }
}

fn put_joint_values(w: &mut Writer, v: &JointValues) {
    match v {
        JointValues::All(x) => {
            w.bool(false);
            w.f64(*x);
        }
        JointValues::Each(x) => {
            w.bool(true);
            w.f64s(x);
        }
    }
}

fn get_joint_values(r: &mut Reader<'_>) -> Result<JointValues> {
    Ok(if r.bool()? { JointValues::Each(r.f64s()?) } else { JointValues::All(r.f64()?) })
}

impl Codec for Disturbance {
    const TAG: &'static str = "Disturbance";
    fn encode(&self, w: &mut Writer) {
        w.usize(self.terms().len());
        for t in self.terms() {
            match t {
                DisturbanceTerm::Paper { amplitude } => {
                    w.str("paper");
                    w.f64(*amplitude);
                }
                DisturbanceTerm::Sinusoid { amplitude, frequency, phase } => {
                    w.str("sinusoid");
                    put_joint_values(w, amplitude);
                    w.f64(*frequency);
                    w.f64(*phase);
                }
                DisturbanceTerm::Step { amplitude, at } => {
                    w.str("step");
                    put_joint_values(w, amplitude);
                    w.f64(*at);
                }
                DisturbanceTerm::Noise { std, bandwidth, seed } => {
                    w.str("noise");
                    put_joint_values(w, std);
                    w.f64(*bandwidth);
                    w.u64(*seed);
                }
            }
        }
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        let n = r.count(8)?;
        let mut terms = Vec::with_capacity(n);
        for _ in 0..n {
            terms.push(match r.string()?.as_str() {
                "paper" => DisturbanceTerm::Paper { amplitude: r.f64()? },
                "sinusoid" => DisturbanceTerm::Sinusoid {
                    amplitude: get_joint_values(r)?,
                    frequency: r.f64()?,
                    phase: r.f64()?,
                },
                "step" => DisturbanceTerm::Step {
                    amplitude: get_joint_values(r)?,
                    at: r.f64()?,
                },
                "noise" => DisturbanceTerm::Noise {
                    std: get_joint_values(r)?,
                    bandwidth: r.f64()?,
                    seed: r.u64()?,
                },
                o => return Err(corrupt(format!("disturbance term: unknown {o:?}"))),
            });
        }
        if terms.is_empty() {
            return Ok(Disturbance::None);
        }
        Disturbance::new(terms)
    }
}

impl Codec for MeasurementNoise {
    const TAG: &'static str = "MeasurementNoise";
    fn encode(&self, w: &mut Writer) {
        w.f64(self.position);
        w.f64(self.velocity);
        w.u64(self.seed);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        let m = MeasurementNoise {
            position: r.f64()?,
            velocity: r.f64()?,
            seed: r.u64()?,
        };
        m.validate()?;
        Ok(m)
    }
}

impl Codec for Error {
    const TAG: &'static str = "Error";
    fn encode(&self, w: &mut Writer) {
        match self {
            Error::InvalidLink { model, link, field, reason } => {
                w.str("InvalidLink");
                w.str(model);
                w.usize(*link);
                w.str(field);
                w.str(reason);
            }
            Error::InvalidModel { model, field, reason } => {
                w.str("InvalidModel");
                w.str(model);
                w.str(field);
                w.str(reason);
            }
            Error::Shape { what, expected, got } => {
                w.str("Shape");
                w.str(what);
                w.str(expected);
                w.str(got);
            }
            Error::NonFinite { what, index, value } => {
                w.str("NonFinite");
                w.str(what);
                w.usize(*index);
                w.f64(*value);
            }
            Error::InvalidArgument { what, reason } => {
                w.str("InvalidArgument");
                w.str(what);
                w.str(reason);
            }
            Error::Unreachable { arm, distance, min_reach, max_reach, excess } => {
                w.str("Unreachable");
                w.str(arm);
                for v in [distance, min_reach, max_reach, excess] {
                    w.f64(*v);
                }
            }
            Error::BeyondReach { arm, distance, max_reach, excess } => {
                w.str("BeyondReach");
                w.str(arm);
                for v in [distance, max_reach, excess] {
                    w.f64(*v);
                }
            }
            Error::OrientationUnattainable { arm, angle } => {
                w.str("OrientationUnattainable");
                w.str(arm);
                w.f64(*angle);
            }
            Error::JointLimits { arm, solutions } => {
                w.str("JointLimits");
                w.str(arm);
                w.usize(*solutions);
            }
            Error::NoConvergence { solver, iterations, residual, tolerance } => {
                w.str("NoConvergence");
                w.str(solver);
                w.usize(*iterations);
                w.f64(*residual);
                w.f64(*tolerance);
            }
            Error::Singular { during, detail } => {
                w.str("Singular");
                w.str(during);
                w.str(detail);
            }
            Error::Infeasible { what, detail } => {
                w.str("Infeasible");
                w.str(what);
                w.str(detail);
            }
            Error::Unsupported { what, model, reason } => {
                w.str("Unsupported");
                w.str(what);
                w.str(model);
                w.str(reason);
            }
            Error::Diverged { t, step, detail } => {
                w.str("Diverged");
                w.f64(*t);
                w.usize(*step);
                w.str(detail);
            }
            Error::ControllerFailed { t, step, detail } => {
                w.str("ControllerFailed");
                w.f64(*t);
                w.usize(*step);
                w.str(detail);
            }
            Error::ResourceLimit { what, reason } => {
                w.str("ResourceLimit");
                w.str(what);
                w.str(reason);
            }
            Error::Busy { what } => {
                w.str("Busy");
                w.str(what);
            }
            Error::Internal { during, detail } => {
                w.str("Internal");
                w.str(during);
                w.str(detail);
            }
        }
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        Ok(match r.string()?.as_str() {
            "InvalidLink" => Error::InvalidLink {
                model: r.string()?,
                link: r.usize()?,
                field: r.static_str()?,
                reason: r.string()?,
            },
            "InvalidModel" => Error::InvalidModel {
                model: r.string()?,
                field: r.static_str()?,
                reason: r.string()?,
            },
            "Shape" => Error::Shape {
                what: r.static_str()?,
                expected: r.string()?,
                got: r.string()?,
            },
            "NonFinite" => Error::NonFinite {
                what: r.static_str()?,
                index: r.usize()?,
                value: r.f64()?,
            },
            "InvalidArgument" => Error::InvalidArgument {
                what: r.static_str()?,
                reason: r.string()?,
            },
            "Unreachable" => Error::Unreachable {
                arm: r.string()?,
                distance: r.f64()?,
                min_reach: r.f64()?,
                max_reach: r.f64()?,
                excess: r.f64()?,
            },
            "BeyondReach" => Error::BeyondReach {
                arm: r.string()?,
                distance: r.f64()?,
                max_reach: r.f64()?,
                excess: r.f64()?,
            },
            "OrientationUnattainable" => Error::OrientationUnattainable {
                arm: r.string()?,
                angle: r.f64()?,
            },
            "JointLimits" => Error::JointLimits {
                arm: r.string()?,
                solutions: r.usize()?,
            },
            "NoConvergence" => Error::NoConvergence {
                solver: r.static_str()?,
                iterations: r.usize()?,
                residual: r.f64()?,
                tolerance: r.f64()?,
            },
            "Singular" => Error::Singular {
                during: r.static_str()?,
                detail: r.string()?,
            },
            "Infeasible" => Error::Infeasible {
                what: r.static_str()?,
                detail: r.string()?,
            },
            "Unsupported" => Error::Unsupported {
                what: r.static_str()?,
                model: r.string()?,
                reason: r.string()?,
            },
            "Diverged" => Error::Diverged {
                t: r.f64()?,
                step: r.usize()?,
                detail: r.string()?,
            },
            "ControllerFailed" => Error::ControllerFailed {
                t: r.f64()?,
                step: r.usize()?,
                detail: r.string()?,
            },
            "ResourceLimit" => Error::ResourceLimit {
                what: r.static_str()?,
                reason: r.string()?,
            },
            "Busy" => Error::Busy { what: r.static_str()? },
            "Internal" => Error::Internal {
                during: r.static_str()?,
                detail: r.string()?,
            },
            o => return Err(corrupt(format!("error: unknown variant {o:?}"))),
        })
    }
}

impl Codec for Series {
    const TAG: &'static str = "Series";
    fn encode(&self, w: &mut Writer) {
        w.usize(self.width());
        w.f64s(self.as_slice());
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        let width = r.usize()?;
        Series::from_parts(width, r.f64s()?)
    }
}

impl Codec for SimConfig {
    const TAG: &'static str = "SimConfig";
    fn encode(&self, w: &mut Writer) {
        w.f64(self.duration);
        w.f64(self.plant_step);
        w.f64(self.control_period);
        w.put(&self.disturbance);
        w.put(&self.measurement_noise);
        w.f64(self.log_period);
        w.f64(self.max_joint_speed);
        w.f64(self.settling_tolerance);
        w.usize(self.max_log_bytes);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        Ok(SimConfig {
            duration: r.f64()?,
            plant_step: r.f64()?,
            control_period: r.f64()?,
            disturbance: r.get()?,
            measurement_noise: r.get()?,
            log_period: r.f64()?,
            max_joint_speed: r.f64()?,
            settling_tolerance: r.f64()?,
            max_log_bytes: r.usize()?,
        })
    }
}

impl Codec for SimLog {
    const TAG: &'static str = "SimLog";
    fn encode(&self, w: &mut Writer) {
        w.f64s(&self.t);
        for s in [
            &self.x0,
            &self.x0_dot,
            &self.q,
            &self.qd,
            &self.xi_d,
            &self.tau,
            &self.tau_applied,
            &self.tau_bar,
            &self.estimates,
            &self.diagnostics,
        ] {
            w.put(s);
        }
        for v in [&self.squeeze, &self.violation, &self.kinetic, &self.potential] {
            w.f64s(v);
        }
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        Ok(SimLog {
            t: r.f64s()?,
            x0: r.get()?,
            x0_dot: r.get()?,
            q: r.get()?,
            qd: r.get()?,
            xi_d: r.get()?,
            tau: r.get()?,
            tau_applied: r.get()?,
            tau_bar: r.get()?,
            estimates: r.get()?,
            diagnostics: r.get()?,
            squeeze: r.f64s()?,
            violation: r.f64s()?,
            kinetic: r.f64s()?,
            potential: r.f64s()?,
        })
    }
}

impl Codec for SimMetrics {
    const TAG: &'static str = "SimMetrics";
    fn encode(&self, w: &mut Writer) {
        w.f64s(&self.rms_error);
        w.f64s(&self.max_error);
        w.f64s(&self.final_error);
        w.f64s(&self.peak_tau);
        w.f64(self.peak_squeeze);
        w.f64(self.max_violation);
        w.usize(self.samples);
        w.f64s(&self.torque_variation);
        w.f64s(&self.torque_chatter);
        w.f64s(&self.settling_time);
        let h = &self.hold;
        w.f64(h.start);
        w.f64s(&h.rms_error);
        w.f64s(&h.max_error);
        w.f64s(&h.torque_variation);
        w.f64s(&h.torque_chatter);
        w.usize(h.samples);
        w.f64(self.control_time);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        Ok(SimMetrics {
            rms_error: r.f64s()?,
            max_error: r.f64s()?,
            final_error: r.f64s()?,
            peak_tau: r.f64s()?,
            peak_squeeze: r.f64()?,
            max_violation: r.f64()?,
            samples: r.usize()?,
            torque_variation: r.f64s()?,
            torque_chatter: r.f64s()?,
            settling_time: r.f64s()?,
            hold: HoldMetrics {
                start: r.f64()?,
                rms_error: r.f64s()?,
                max_error: r.f64s()?,
                torque_variation: r.f64s()?,
                torque_chatter: r.f64s()?,
                samples: r.usize()?,
            },
            control_time: r.f64()?,
        })
    }
}

impl Codec for SimResult {
    const TAG: &'static str = "SimResult";
    fn encode(&self, w: &mut Writer) {
        w.str(self.controller);
        w.usizes(&self.free);
        w.put(&self.config);
        w.put(&self.log);
        w.put(&self.metrics);
        // Outcome: 0 completed, 1 failed (t, step, error), 2 interrupted (t, step).
        match &self.outcome {
            Outcome::Completed => w.usize(0),
            Outcome::Failed { t, step, error } => {
                w.usize(1);
                w.f64(*t);
                w.usize(*step);
                w.put(error);
            }
            Outcome::Interrupted { t, step } => {
                w.usize(2);
                w.f64(*t);
                w.usize(*step);
            }
        }
        w.usize(self.steps);
        w.f64(self.elapsed);
        w.usize(self.diagnostic_names.len());
        for n in &self.diagnostic_names {
            w.str(n);
        }
        w.f64(self.t0);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self> {
        let controller = r.static_str()?;
        let free = r.usizes()?;
        let config = r.get()?;
        let log = r.get()?;
        let metrics = r.get()?;
        let outcome = match r.usize()? {
            0 => Outcome::Completed,
            1 => Outcome::Failed {
                t: r.f64()?,
                step: r.usize()?,
                error: r.get()?,
            },
            2 => Outcome::Interrupted {
                t: r.f64()?,
                step: r.usize()?,
            },
            o => return Err(corrupt(format!("result outcome: unknown {o}"))),
        };
        let steps = r.usize()?;
        let elapsed = r.f64()?;
        let n = r.count(8)?;
        let diagnostic_names = (0..n).map(|_| r.string()).collect::<Result<Vec<_>>>()?;
        let t0 = r.f64()?;
        Ok(SimResult {
            controller,
            free,
            config,
            log,
            metrics,
            outcome,
            steps,
            elapsed,
            diagnostic_names,
            t0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip<T: Codec>(v: &T) -> T {
        match from_bytes::<T>(&to_bytes(v)) {
            Ok(x) => x,
            Err(e) => panic!("round trip failed: {e}"),
        }
    }

    #[test]
    fn models_round_trip_exactly() {
        let m = DualArmModel::paper().expect("paper");
        let m2 = m.with_gravity(3.7).expect("gravity");
        let back = round_trip(&m2);
        assert_eq!(back.arms, m2.arms);
        assert_eq!(back.payload, m2.payload);
        assert_eq!(back.grasps, m2.grasps);
        assert_eq!(back.free, m2.free);
        assert_eq!(back.reference_pose, m2.reference_pose);
        assert_eq!(back.reference_joints, m2.reference_joints);
        assert_eq!(back.gravity().to_bits(), 3.7f64.to_bits());
    }

    #[test]
    fn plant_round_trip_steps_identically() {
        let m = DualArmModel::paper().expect("paper");
        let x0: Vec<f64> = m.reference_pose.iter().copied().collect();
        let mut p = Plant::new(m, &x0, &[0.0; 6], None).expect("plant");
        let tau = vec![0.3; p.joint_count()];
        for _ in 0..20 {
            p.step(&tau, 1e-3).expect("step");
        }
        let mut q = round_trip(&p);
        for _ in 0..50 {
            p.step(&tau, 1e-3).expect("step");
            q.step(&tau, 1e-3).expect("step");
        }
        assert_eq!(p.state, q.state);
        assert_eq!(p.steps, q.steps);
    }

    #[test]
    fn nan_and_errors_survive() {
        let e = Error::NonFinite {
            what: "tau",
            index: 3,
            value: f64::NAN,
        };
        match round_trip(&e) {
            Error::NonFinite { what, index, value } => {
                assert_eq!(what, "tau");
                assert_eq!(index, 3);
                assert!(value.is_nan());
            }
            other => panic!("wrong variant {other:?}"),
        }
    }

    #[test]
    fn corrupt_streams_are_refused() {
        let m = DualArmModel::paper().expect("paper");
        let b = to_bytes(&m);
        for cut in [0, 5, 20, b.len() / 2, b.len() - 1] {
            assert!(from_bytes::<DualArmModel>(&b[..cut]).is_err(), "cut at {cut}");
        }
        assert!(from_bytes::<Payload>(&b).is_err(), "wrong tag accepted");
        let mut long = b.clone();
        long.push(0);
        assert!(from_bytes::<DualArmModel>(&long).is_err());
    }
}
