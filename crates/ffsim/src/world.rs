//! The simulated world: four fingers in joint space driven by their motors, the object as a
//! rigid body, urethane pads against the object's mesh, the seat. Everything is expressed in
//! the hand frame Σh, which the arm moves: gravity in Σh is the scenario's.
//!
//! Units: mm, rad, kg, N, N·mm, s. Generalised forces Q (N or N·mm) and inertias M (kg or
//! kg·mm²) give accelerations q̈ = 1000·M⁻¹Q (mm/s², rad/s²).
//!
//! Model (one explicit semi-implicit Euler step per substep):
//! * fingers: M(q) q̈ = τ_drive + τ_friction − τ_g(q) + Σ J_cᵀ f_c, with M(q) the URDF links as
//!   point masses plus the drives' reflected inertia (Coriolis terms neglected: the fingers
//!   move slowly); friction has a static band (stick below `stick_velocity`), Coulomb and
//!   viscous parts; mechanical stops at the URDF limits;
//! * pads: a rectangle at the 5th frame sampled on a grid; each sample inside the object
//!   pushes along the surface normal with k·depth + c·(depth rate); one stick–slip spring per
//!   pad at the pressure centre carries the friction (|f_t| ≤ μ f_n, re-anchored on slip);
//! * object: Newton–Euler with its mass and the mesh's inertia; the seat is a one-sided
//!   support along the initial gravity direction that also holds the part laterally (a
//!   fixture) while pressed, and moves away along gravity as the arm lifts the hand.

use ffkin::{FingerJoints, HandModel, Mat3, Vec3};
use nalgebra::UnitQuaternion;
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{TriMesh, TriMeshFlags};

use crate::config::{ContactConfig, DriveConfig};
use crate::sim::SimError;
use crate::surface::NearSurface;

/// Where an unseated part waits: on a seat this far below the palm along gravity, mm, out of
/// every finger's reach.
pub const PARKED_MM: f64 = 2000.0;

/// How far beyond the surface a pad sample is looked up, mm (a sample farther away touches
/// nothing and costs only the bounding-volume test).
const SEARCH_DISTANCE_MM: f64 = 5.0;

/// One drive's set-point for a step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DriveInput {
    /// `ffipc::axis_mode`.
    pub mode: u32,
    /// Position set-point.
    pub position: f64,
    /// Effort set-point.
    pub effort: f64,
    /// The motor gives nothing (dead).
    pub dead: bool,
}

/// The object as the simulator needs it.
#[derive(Clone, Debug)]
pub struct Body {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Inertia about the centre of mass, object frame, kg·mm².
    pub inertia_kgmm2: Mat3,
    /// Surface, object frame (origin at the centre of mass), with pseudo-normals.
    pub mesh: TriMesh,
    /// Friction coefficient of the pads on it.
    pub mu: f64,
    /// Least principal inertia over the mass, mm².
    pub gyration_radius2_mm2: f64,
    /// The true centre of mass in the part's frame (the object file's frame, whose origin is
    /// its nominal centre of mass), mm: the body's own frame is the part's shifted by it.
    pub com_offset_mm: Vec3,
    /// The farthest surface point from the centre of mass, mm (the longest lever a pad or the
    /// seat can turn the part with).
    pub radius_mm: f64,
}

impl Body {
    /// A body from a closed, outward-oriented mesh (object frame at its nominal centre of
    /// mass), a mass and where the true centre of mass lies in that frame (`com_offset_mm`,
    /// zero for the nominal part): the inertia is the mesh's (uniform density) scaled to the
    /// mass, about the true centre of mass.
    pub fn from_mesh(
        vertices: &[PVec],
        indices: &[[u32; 3]],
        mass_kg: f64,
        mu: f64,
        com_offset_mm: Vec3,
    ) -> Result<Self, String> {
        let shift = PVec::new(com_offset_mm.x, com_offset_mm.y, com_offset_mm.z);
        let vertices: Vec<PVec> = vertices.iter().map(|v| *v - shift).collect();
        let mesh = TriMesh::with_flags(vertices.clone(), indices.to_vec(), TriMeshFlags::ORIENTED)
            .map_err(|e| format!("object mesh: {e:?}"))?;
        let props =
            parry3d_f64::mass_properties::MassProperties::from_trimesh(1.0, &vertices, indices);
        let volume = props.mass();
        if !(volume.is_finite() && volume > 0.0) {
            return Err(format!(
                "object mesh: volume {volume} mm³ — the mesh must be closed and its triangles face outward"
            ));
        }
        let i = props.reconstruct_inertia_matrix();
        let c = props.local_com;
        // Inertia about the mesh's centroid (the model says the origin is the centre of mass;
        // a small offset is shifted by the parallel-axis theorem).
        let i = Mat3::new(
            i.x_axis.x, i.y_axis.x, i.z_axis.x, i.x_axis.y, i.y_axis.y, i.z_axis.y, i.x_axis.z,
            i.y_axis.z, i.z_axis.z,
        ) * (mass_kg / volume);
        let d = Vec3::new(c.x, c.y, c.z);
        let shifted = i + (Mat3::identity() * d.norm_squared() - d * d.transpose()) * mass_kg;
        let least = shifted.symmetric_eigenvalues().min();
        Ok(Self {
            mass_kg,
            inertia_kgmm2: shifted,
            mesh,
            mu,
            gyration_radius2_mm2: least / mass_kg,
            com_offset_mm,
            radius_mm: vertices
                .iter()
                .map(|v| (v.x * v.x + v.y * v.y + v.z * v.z).sqrt())
                .fold(0.0, f64::max),
        })
    }
}

/// The simulated body of one finger: its joints' state and what its drives apply (ffctl's
/// `FingerState` is the controller's state of a finger).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FingerBody {
    /// q1..q5.
    pub q: [f64; 5],
    /// Velocities.
    pub qd: [f64; 5],
    /// Applied drive effort (after saturation), what the drive measures.
    pub effort: [f64; 5],
    /// The drive saturated at this step.
    pub saturated: [bool; 5],
}

/// Rigid-body state of the object in Σh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectState {
    /// Centre of mass, mm.
    pub position_mm: Vec3,
    /// Velocity, mm/s.
    pub velocity: Vec3,
    /// Σh ← object.
    pub rotation: UnitQuaternion<f64>,
    /// Angular velocity in Σh, rad/s.
    pub angular_velocity: Vec3,
}

/// The stick–slip state of one pad.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PadContact {
    /// In contact (some sample pressed).
    pub active: bool,
    /// Anchor on the object, object frame, mm.
    pub anchor_object: Vec3,
    /// Anchor on the pad, pad frame, mm.
    pub anchor_pad: Vec3,
    /// Sliding distance since the contact was made, mm.
    pub slip_mm: f64,
    /// Slid at the last step.
    pub slipping: bool,
    /// Force of the pad on the object at the last step, Σh, N.
    pub force_hand: Vec3,
    /// Where the pad pushes at the last step: the centre of its samples' normal forces, Σh,
    /// mm (its friction acts there too).
    pub pressure_centre_hand_mm: Vec3,
    /// The moment of the pad's forces on the object about the part's frame origin
    /// ([`World::part_pose`]), Σh, N·mm.
    pub moment_hand_nmm: Vec3,
}

/// The seat (a fixture holding the part until the arm lifts it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Seat {
    /// Where the part's centre of mass rests unloaded, Σh, mm.
    pub rest_position_mm: Vec3,
    /// Its orientation there.
    pub rest_rotation: UnitQuaternion<f64>,
    /// The seat's "down" (initial gravity direction), Σh.
    pub down: Vec3,
    /// How far the arm has lifted the hand off it, mm (the seat moves along `down`).
    pub offset_mm: f64,
}

/// Per-step results of the contact model (forces and the stick–slip state to commit).
#[derive(Clone, Copy, Debug, Default)]
struct ContactEval {
    /// Generalised contact forces on each finger's joints.
    joint_forces: [[f64; 5]; 4],
    /// Force on the object, Σh, N, and its moment about the centre of mass, N·mm.
    object_force: Vec3,
    object_moment: Vec3,
    pads: [PadContact; 4],
    /// Elastic energy stored in the pads, N·mm.
    energy: f64,
}

/// The world.
#[derive(Clone, Debug)]
pub struct World {
    hand: HandModel,
    drives: DriveConfig,
    contact: ContactConfig,
    body: Body,
    /// Finger joint states.
    pub fingers: [FingerBody; 4],
    /// The object.
    pub object: ObjectState,
    /// Pad contacts.
    pub pads: [PadContact; 4],
    /// The seat.
    pub seat: Seat,
    /// Seat force on the object at the last step, N (0: lifted off).
    pub seat_force_n: f64,
    /// Gravity minus the hand's acceleration, Σh, m/s².
    pub gravity_hand_mps2: Vec3,
    /// The part is in the hand (seated at a pose); false: it waits on a seat out of reach.
    pub seated: bool,
    /// Pressure sample points of each pad, in its 5th frame (mm, on Z5 = 0).
    samples: [Vec<Vec3>; 4],
    /// The triangles near each sample ([`NearSurface`]), sample for sample.
    near: [Vec<NearSurface>; 4],
    effort_limit: [f64; 5],
}

impl World {
    /// A world with the fingers at `joints` and the part resting on its seat at `pose` (its
    /// frame's origin and Σh ← part; `None`: on a seat [`PARKED_MM`] below the palm, out of
    /// the hand's reach, until [`World::seat_part`]) under `gravity_hand_mps2`. The pads are
    /// the hand's pad boxes ([`ffkin::PadBox`]); a hand without them is [`SimError::NoPad`].
    pub fn new(
        hand: HandModel,
        drives: DriveConfig,
        contact: ContactConfig,
        body: Body,
        joints: [[f64; 5]; 4],
        pose: Option<(Vec3, UnitQuaternion<f64>)>,
        gravity_hand_mps2: Vec3,
    ) -> Result<Self, SimError> {
        let [nx, ny] = contact.pad_samples;
        let grid = |n: usize, h: f64, i: usize| {
            if n == 1 {
                0.0
            } else {
                -h + 2.0 * h * i as f64 / (n - 1) as f64
            }
        };
        // The pad face of the URDF (`<collision name="finger<i>_pad_box">`, its outer face Z5 = 0).
        let mut samples: [Vec<Vec3>; 4] = Default::default();
        for (i, s) in samples.iter_mut().enumerate() {
            let [hx, hy] = hand
                .finger(i)
                .pad
                .ok_or(SimError::NoPad { finger: i })?
                .half_size_mm;
            *s = (0..nx)
                .flat_map(|i| {
                    (0..ny).map(move |j| Vec3::new(grid(nx, hx, i), grid(ny, hy, j), 0.0))
                })
                .collect();
        }
        let down = gravity_hand_mps2.try_normalize(1e-12).unwrap_or(Vec3::y());
        let effort_limit = std::array::from_fn(|k| drives.effort_limit(k));
        let mut fingers = [FingerBody::default(); 4];
        for (i, f) in fingers.iter_mut().enumerate() {
            f.q = joints[i];
            if !hand.finger(i).has_base_joint {
                f.q[0] = 0.0;
            }
        }
        let mut world = Self {
            hand,
            drives,
            contact,
            fingers,
            object: ObjectState {
                position_mm: Vec3::zeros(),
                velocity: Vec3::zeros(),
                rotation: UnitQuaternion::identity(),
                angular_velocity: Vec3::zeros(),
            },
            pads: [PadContact::default(); 4],
            seat: Seat {
                rest_position_mm: Vec3::zeros(),
                rest_rotation: UnitQuaternion::identity(),
                down,
                offset_mm: 0.0,
            },
            seat_force_n: 0.0,
            gravity_hand_mps2,
            seated: false,
            body,
            near: samples
                .each_ref()
                .map(|s| vec![NearSurface::default(); s.len()]),
            samples,
            effort_limit,
        };
        match pose {
            Some(p) => world.seat_part(p),
            None => {
                world.seat_part((down * PARKED_MM, UnitQuaternion::identity()));
                world.seated = false;
            }
        }
        Ok(world)
    }

    /// Puts the part at rest on its seat at `pose` (its frame's origin in Σh and Σh ← part):
    /// the seat's rest is set below it by its static sag, so that the part lies exactly at
    /// `pose` and nothing moves. The pads' contacts start afresh.
    pub fn seat_part(&mut self, pose: (Vec3, UnitQuaternion<f64>)) {
        let (p, r) = pose;
        let body_origin = p + r * self.body.com_offset_mm;
        let sag = self.body.mass_kg * self.gravity_hand_mps2.norm()
            / self.contact.seat_stiffness_n_per_mm;
        self.object = ObjectState {
            position_mm: body_origin,
            velocity: Vec3::zeros(),
            rotation: r,
            angular_velocity: Vec3::zeros(),
        };
        self.seat.rest_position_mm = body_origin - self.seat.down * sag;
        self.seat.rest_rotation = r;
        self.seat.offset_mm = 0.0;
        self.pads = [PadContact::default(); 4];
        self.seated = true;
    }

    /// The part's pose: its frame's origin (the nominal centre of mass) in Σh, mm, and
    /// Σh ← part.
    pub fn part_pose(&self) -> (Vec3, UnitQuaternion<f64>) {
        let o = &self.object;
        (
            o.position_mm - o.rotation * self.body.com_offset_mm,
            o.rotation,
        )
    }

    /// The hand model.
    pub fn hand(&self) -> &HandModel {
        &self.hand
    }

    /// The object body.
    pub fn body(&self) -> &Body {
        &self.body
    }

    /// Joint effort limits q1..q5 (N, N·mm): the motors through their gears (§2.1).
    pub fn effort_limits(&self) -> [f64; 5] {
        self.effort_limit
    }

    fn joints(&self, i: usize) -> FingerJoints {
        FingerJoints::from_array(self.fingers[i].q)
    }

    /// The pad contact model at the current state: sample pressures, stick–slip friction
    /// (the new anchors are returned, committed by [`World::step`]). For a step of `dt`, each
    /// of the four pads' normal and tangential damping is bounded by an eighth of what the
    /// part's mass integrates stably (c ≤ m / dt in all, as the seat's): a light part (the
    /// 33 g clip) held by four pads at the shipped damping diverged in Squeeze. `None`: the
    /// configured damping (the energy, which does not depend on it). `near`: the samples'
    /// lists of nearby triangles, kept up to date; `None`: the whole mesh for every sample.
    fn contacts(
        &self,
        dt: Option<f64>,
        mut near: Option<&mut [Vec<NearSurface>; 4]>,
    ) -> ContactEval {
        let mut out = ContactEval {
            pads: self.pads,
            ..ContactEval::default()
        };
        let c = &self.contact;
        let bound = dt.map_or(f64::INFINITY, |dt| self.body.mass_kg / (8.0 * 1000.0 * dt));
        let n_samples = (c.pad_samples[0] * c.pad_samples[1]) as f64;
        let (k_s, d_s) = (
            c.normal_stiffness_n_per_mm / n_samples,
            c.normal_damping_ns_per_mm.min(bound) / n_samples,
        );
        let d_t = c.tangential_damping_ns_per_mm.min(bound);
        let mu = if c.mu > 0.0 { c.mu } else { self.body.mu };
        let o = &self.object;
        let r_obj = o.rotation.to_rotation_matrix();
        for i in 0..4 {
            let finger = self.hand.finger(i);
            let q = self.joints(i);
            let qd = nalgebra::SVector::<f64, 5>::from(self.fingers[i].qd);
            let r_bh = finger.base_rotation();
            let mut f_n_total = 0.0;
            let mut centre = Vec3::zeros();
            let mut normal = Vec3::zeros();
            let mut forces = [0.0; 5];
            let mut pad_force = Vec3::zeros();
            let mut pad_moment = Vec3::zeros();
            // The link frames once per pad, not once per sample.
            let pad_kin = finger.pad_jacobians(&q);
            for (k, s) in self.samples[i].iter().enumerate() {
                let (c_base, j) = pad_kin.point_and_jacobian(s);
                let c_hand = finger.point_to_hand(&c_base);
                let c_obj = r_obj.inverse() * (c_hand - o.position_mm);
                let mesh = &self.body.mesh;
                let surface = match near.as_deref_mut() {
                    Some(near) => near[i][k].inside(mesh, c_obj, SEARCH_DISTANCE_MM),
                    None => mesh
                        .project_local_point_with_max_dist(
                            PVec::new(c_obj.x, c_obj.y, c_obj.z),
                            false,
                            SEARCH_DISTANCE_MM,
                        )
                        .filter(|p| p.is_inside)
                        .map(|p| Vec3::new(p.point.x, p.point.y, p.point.z)),
                };
                let Some(surface) = surface else {
                    continue;
                };
                let to_surface = surface - c_obj;
                let depth = to_surface.norm();
                if depth < 1e-12 {
                    continue;
                }
                let inward = -(r_obj * (to_surface / depth)); // pushing direction, Σh
                let v_pad = r_bh * (j * qd);
                let v_obj = o.velocity + o.angular_velocity.cross(&(c_hand - o.position_mm));
                let rate = (v_pad - v_obj).dot(&inward);
                let f_n = (k_s * depth + d_s * rate).max(0.0);
                out.energy += 0.5 * k_s * depth * depth;
                if f_n == 0.0 {
                    continue;
                }
                let f = inward * f_n;
                pad_force += f;
                out.object_force += f;
                pad_moment += (c_hand - o.position_mm).cross(&f);
                let q_c = j.transpose() * (finger.base_rotation().transpose() * (-f));
                for k in 0..5 {
                    forces[k] += q_c[k];
                }
                f_n_total += f_n;
                centre += c_hand * f_n;
                normal += inward * f_n;
            }
            let pad = &mut out.pads[i];
            if f_n_total <= 0.0 {
                *pad = PadContact::default();
                out.joint_forces[i] = forces;
                continue;
            }
            let centre = centre / f_n_total;
            let n = normal.try_normalize(1e-12).unwrap_or(Vec3::z());
            // The pad frame: Σi0 ← pad is (p, R5).
            let pose = finger.fk(&q);
            let r5 = Mat3::from_columns(&[pose.x5, pose.y5, pose.z5]);
            let pad_point =
                |x_hand: &Vec3| r5.transpose() * (finger.point_to_base(x_hand) - pose.p);
            if !pad.active {
                *pad = PadContact {
                    active: true,
                    anchor_object: r_obj.inverse() * (centre - o.position_mm),
                    anchor_pad: pad_point(&centre),
                    slip_mm: 0.0,
                    slipping: false,
                    force_hand: Vec3::zeros(),
                    pressure_centre_hand_mm: centre,
                    moment_hand_nmm: Vec3::zeros(),
                };
            }
            let a_pad = finger.point_to_hand(&(pose.p + r5 * pad.anchor_pad));
            let a_obj = o.position_mm + r_obj * pad.anchor_object;
            let delta = a_pad - a_obj;
            let delta_t = delta - n * delta.dot(&n);
            let (_, j) = pad_kin.point_and_jacobian(&pad_point(&centre));
            let v_pad = r_bh * (j * qd);
            let v_obj = o.velocity + o.angular_velocity.cross(&(centre - o.position_mm));
            let v_rel = v_pad - v_obj;
            let v_t = v_rel - n * v_rel.dot(&n);
            let k_t = c.tangential_stiffness_n_per_mm;
            let mut f_t = delta_t * k_t + v_t * d_t;
            let limit = mu * f_n_total;
            pad.slipping = false;
            if f_t.norm() > limit {
                // Slip: the friction force is at the cone, the object anchor follows the pad.
                f_t *= limit / f_t.norm();
                let stretch = (limit / k_t).min(delta_t.norm());
                let new_delta_t = delta_t.try_normalize(1e-15).unwrap_or(Vec3::zeros()) * stretch;
                let moved = delta_t - new_delta_t;
                pad.slip_mm += moved.norm();
                pad.anchor_object += r_obj.inverse() * moved;
                pad.slipping = true;
                out.energy += 0.5 * k_t * stretch * stretch;
            } else {
                out.energy += 0.5 * k_t * delta_t.norm_squared();
            }
            out.object_force += f_t;
            pad_moment += (centre - o.position_mm).cross(&f_t);
            out.object_moment += pad_moment;
            let q_t = j.transpose() * (finger.base_rotation().transpose() * (-f_t));
            for k in 0..5 {
                forces[k] += q_t[k];
            }
            pad.force_hand = pad_force + f_t;
            pad.pressure_centre_hand_mm = centre;
            // About the part's origin, from its centre of mass: + (c − o) × F.
            pad.moment_hand_nmm =
                pad_moment + (r_obj * self.body.com_offset_mm).cross(&pad.force_hand);
            out.joint_forces[i] = forces;
        }
        out
    }

    /// Seat force and moment on the object, and whether it touches. The seat's damping is
    /// bounded by what a step of `dt` integrates stably for the part's mass (c ≤ m / dt, in
    /// the units of [`World::step`]): explicit damping past 2 m / dt grows instead of decays,
    /// and the 33 g clip at the shipped 0.5 N·s/mm was kicked off its seat within 40 ms.
    fn seat_force(&self, dt: f64) -> (Vec3, Vec3, f64) {
        let s = &self.seat;
        let c = &self.contact;
        let o = &self.object;
        let rest = s.rest_position_mm + s.down * s.offset_mm;
        let d = o.position_mm - rest;
        let h = d.dot(&s.down);
        if h <= 0.0 {
            return (Vec3::zeros(), Vec3::zeros(), 0.0);
        }
        let k = c.seat_stiffness_n_per_mm;
        let damping = c
            .seat_damping_ns_per_mm
            .min(self.body.mass_kg / (1000.0 * dt));
        let f_up = (k * h + damping * o.velocity.dot(&s.down)).max(0.0);
        let lateral = d - s.down * h;
        let v_lat = o.velocity - s.down * o.velocity.dot(&s.down);
        let force = -s.down * f_up - lateral * k - v_lat * damping;
        // Rotational hold of the fixture: the seat's stiffness at the body's least radius of
        // gyration, so that its rotational and translational modes are equally fast.
        let lever2 = self.body.gyration_radius2_mm2;
        let err = (o.rotation * s.rest_rotation.inverse()).scaled_axis();
        let moment = -err * (k * lever2) - o.angular_velocity * (damping * lever2);
        (force, moment, f_up)
    }

    /// The longest step the part's springs integrate stably, s: half a radian of the fastest
    /// mode its pads and seat can give it, ω² = k·(1000 / m)·max(1, r² / r_g²) with k the
    /// four pads' normal and tangential stiffness and the seat's, r its radius and r_g its
    /// least radius of gyration (a turn about the least axis through the longest lever). A
    /// light, small part (the 33 g clip) needs several steps where the door mirror needs one.
    pub fn stable_step_s(&self) -> f64 {
        let c = &self.contact;
        let k = 4.0 * (c.normal_stiffness_n_per_mm + c.tangential_stiffness_n_per_mm)
            + c.seat_stiffness_n_per_mm;
        let b = &self.body;
        let lever2 = (b.radius_mm * b.radius_mm / b.gyration_radius2_mm2).max(1.0);
        0.5 / (k * 1000.0 / b.mass_kg * lever2).sqrt()
    }

    /// Advances the world by `dt` seconds with the drives' set-points, in as many equal steps
    /// as [`World::stable_step_s`] needs.
    pub fn step(&mut self, inputs: &[[DriveInput; 5]; 4], dt: f64) {
        let n = (dt / self.stable_step_s()).ceil().max(1.0) as usize;
        for _ in 0..n {
            self.step_once(inputs, dt / n as f64);
        }
    }

    fn step_once(&mut self, inputs: &[[DriveInput; 5]; 4], dt: f64) {
        let mut near = std::mem::take(&mut self.near);
        let eval = self.contacts(Some(dt), Some(&mut near));
        self.near = near;
        let d = &self.drives;
        for (i, finger_inputs) in inputs.iter().enumerate() {
            let finger = self.hand.finger(i);
            let q = self.joints(i);
            let has_q1 = finger.has_base_joint;
            let st = &mut self.fingers[i];
            let tau_g = finger.gravity_torques_hand(&q, &self.gravity_hand_mps2);
            let mut drive = [0.0; 5];
            let mut total = [0.0; 5];
            let mut stuck = [false; 5];
            let mut holding = [0.0; 5];
            for k in 0..5 {
                if k == 0 && !has_q1 {
                    continue;
                }
                let input = finger_inputs[k];
                let raw = if input.dead {
                    0.0
                } else {
                    match input.mode {
                        ffipc::axis_mode::POSITION => {
                            d.position_kp[k] * (input.position - st.q[k])
                                - d.position_kd[k] * st.qd[k]
                        }
                        ffipc::axis_mode::TORQUE => input.effort,
                        _ => 0.0,
                    }
                };
                let lim = self.effort_limit[k];
                drive[k] = raw.clamp(-lim, lim);
                st.saturated[k] = raw.abs() > lim;
                let gravity = if k == 0 { 0.0 } else { tau_g[k - 1] };
                let non_friction = drive[k] + eval.joint_forces[i][k] - gravity;
                holding[k] = non_friction;
                let friction = if st.qd[k].abs() < d.stick_velocity
                    && non_friction.abs() <= d.static_friction[k]
                {
                    stuck[k] = true;
                    -non_friction
                } else {
                    let dir = if st.qd[k].abs() >= d.stick_velocity {
                        st.qd[k].signum()
                    } else {
                        non_friction.signum()
                    };
                    -d.coulomb_friction[k] * dir - d.viscous_friction[k] * st.qd[k]
                };
                total[k] = non_friction + friction;
            }
            st.effort = drive;
            let mut m = finger.link_mass_matrix(&q);
            for k in 0..5 {
                m[(k, k)] += d.reflected_inertia[k];
            }
            if !has_q1 {
                for k in 0..5 {
                    m[(0, k)] = 0.0;
                    m[(k, 0)] = 0.0;
                }
                m[(0, 0)] = 1.0;
            }
            let qdd = m
                .cholesky()
                .map(|c| c.solve(&nalgebra::SVector::<f64, 5>::from(total)) * 1000.0)
                .unwrap_or_else(nalgebra::SVector::<f64, 5>::zeros);
            for k in 0..5 {
                if k == 0 && !has_q1 {
                    st.qd[0] = 0.0;
                    continue;
                }
                let before = st.qd[k];
                st.qd[k] += qdd[k] * dt;
                // A stuck joint stays; a joint whose velocity crosses zero sticks if it can.
                let reversed = before != 0.0 && before.signum() != st.qd[k].signum();
                if stuck[k] || (reversed && holding[k].abs() <= d.static_friction[k]) {
                    st.qd[k] = 0.0;
                }
                st.q[k] += st.qd[k] * dt;
                let lim = finger.limits.joints[k];
                if st.q[k] < lim.lower {
                    st.q[k] = lim.lower;
                    st.qd[k] = st.qd[k].max(0.0);
                } else if st.q[k] > lim.upper {
                    st.q[k] = lim.upper;
                    st.qd[k] = st.qd[k].min(0.0);
                }
            }
        }
        // The object.
        let (f_seat, m_seat, seat_n) = self.seat_force(dt);
        let o = &mut self.object;
        let b = &self.body;
        let force = self.gravity_hand_mps2 * b.mass_kg + eval.object_force + f_seat;
        let moment = eval.object_moment + m_seat;
        o.velocity += force / b.mass_kg * 1000.0 * dt;
        o.position_mm += o.velocity * dt;
        let r = o.rotation.to_rotation_matrix();
        let i_w = r.matrix() * b.inertia_kgmm2 * r.matrix().transpose();
        let w = o.angular_velocity;
        let alpha = i_w
            .try_inverse()
            .map(|inv| inv * (moment * 1000.0 - w.cross(&(i_w * w))))
            .unwrap_or_else(Vec3::zeros);
        o.angular_velocity += alpha * dt;
        o.rotation = UnitQuaternion::from_scaled_axis(o.angular_velocity * dt) * o.rotation;
        o.rotation.renormalize();
        self.pads = eval.pads;
        self.seat_force_n = seat_n;
    }

    /// Total mechanical energy, N·mm: kinetic (fingers, object), gravity (links, object), pad
    /// and seat springs. Drives, friction and damping only take energy out of it.
    pub fn energy(&self) -> f64 {
        let mut e = 0.0;
        for i in 0..4 {
            let finger = self.hand.finger(i);
            let q = self.joints(i);
            let mut m = finger.link_mass_matrix(&q);
            for k in 0..5 {
                m[(k, k)] += if k == 0 && !finger.has_base_joint {
                    0.0
                } else {
                    self.drives.reflected_inertia[k]
                };
            }
            let qd = nalgebra::SVector::<f64, 5>::from(self.fingers[i].qd);
            e += 0.5 * (qd.transpose() * m * qd)[0] / 1000.0;
            e += finger.link_potential_energy(&q, &finger.vector_to_base(&self.gravity_hand_mps2));
        }
        let o = &self.object;
        let b = &self.body;
        let r = o.rotation.to_rotation_matrix();
        let i_w = r.matrix() * b.inertia_kgmm2 * r.matrix().transpose();
        e += 0.5 * b.mass_kg * o.velocity.norm_squared() / 1000.0;
        e += 0.5 * (o.angular_velocity.transpose() * i_w * o.angular_velocity)[0] / 1000.0;
        e -= b.mass_kg * self.gravity_hand_mps2.dot(&o.position_mm);
        e += self.contacts(None, None).energy;
        let s = &self.seat;
        let d = o.position_mm - (s.rest_position_mm + s.down * s.offset_mm);
        let h = d.dot(&s.down);
        if h > 0.0 {
            let k = self.contact.seat_stiffness_n_per_mm;
            let err = (o.rotation * s.rest_rotation.inverse()).scaled_axis();
            e += 0.5 * k * d.norm_squared() + 0.5 * k * b.gyration_radius2_mm2 * err.norm_squared();
        }
        e
    }
}
