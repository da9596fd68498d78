//! The simulator's deterministic core: bus cycles over the [`World`], the drives' sensors
//! (encoder resolution, seeded effort noise), the scenario and the faults. No clock, no I/O:
//! the same configuration, seed and commands give the same feedback stream, bit for bit.

use ffgrasp::ObjectModel;
use ffipc::{
    AxisFeedback, BusCommand, BusFeedback, SimTruth, WIRE_VERSION, axis_mode, axis_status,
    bus_status,
};
use ffkin::HandModel;
use nalgebra::UnitQuaternion;
use parry3d_f64::math::Vector as PVec;

use crate::config::{PhysicsKind, SimConfig};
use crate::edge::{self, PerJoint};
use crate::faults::{Fault, Faults};
use crate::mujoco::{MujocoError, MujocoModel, MujocoWorld};
use crate::physics::Physics;
use crate::scenario::Scenario;
use crate::world::{Body, DriveInput, PARKED_MM, World};

/// SplitMix64: a small, seedable, portable generator (the noise must not depend on a crate's
/// version).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// Seeded.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// Next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// What happens to this cycle's feedback frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fate {
    /// Published (after `delay_ms`).
    Publish {
        /// Extra latency, ms.
        delay_ms: f64,
    },
    /// Dropped (counted in the sequence).
    Dropped,
    /// The bus is stalled.
    Stalled,
}

/// Why a simulator cannot be built from its configuration and part.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The part has a point cloud: the pads need a surface to touch.
    #[error("{path}: the simulator needs a mesh, not a point cloud")]
    NoMesh {
        /// The part's file.
        path: String,
    },
    /// The mesh does not make a rigid body (mass properties).
    #[error("{path}: {what}")]
    Body {
        /// The part's file.
        path: String,
        /// What is wrong.
        what: String,
    },
    /// A configured fault is malformed.
    #[error("{0}")]
    Fault(String),
    /// The MuJoCo physics cannot start or failed.
    #[error(transparent)]
    Mujoco(#[from] MujocoError),
    /// The hand URDF has no pad box on a finger, so there is no surface to press the part with.
    #[error(
        "the hand URDF has no pad box on finger {finger}: add \
         <collision name=\"finger{finger}_pad_box\"> (a box whose outer face is Z5 = 0) to \
         finger{finger}_pad, as config/hand.urdf has"
    )]
    NoPad {
        /// The finger 0..3.
        finger: usize,
    },
}

/// The simulator.
#[derive(Debug)]
pub struct Simulator {
    world: Physics,
    /// Joint effort limits q1..q5 (N, N·mm): the motors through their gears (§2.1).
    effort_limit: [f64; 5],
    /// Gravity minus the hand's acceleration, Σh, m/s² (the scenario's, at the last cycle).
    gravity_hand_mps2: ffkin::Vec3,
    faults: Faults,
    scenario: Scenario,
    scenario_start_ns: Option<u64>,
    rng: SplitMix64,
    period_ns: u64,
    substeps: usize,
    time_ns: u64,
    sequence: u64,
    inputs: [[DriveInput; 5]; 4],
    resolution: [f64; 5],
    effort_noise: [f64; 5],
    frozen: PerJoint<Option<f64>>,
    last_position: PerJoint<f64>,
    lockstep: bool,
    command_missed: bool,
    /// Bus time of the last command applied, ns (`None` before the first).
    last_command_ns: Option<u64>,
    /// The command watchdog tripped (no command for `drives.command_timeout_s`).
    watchdog: bool,
    command_timeout_ns: u64,
    watchdog_effort_fraction: f64,
    last_feedback: BusFeedback,
    /// Lockstep: the bus holds once its time reaches this, ns (RUN_UNTIL).
    hold_at_ns: Option<u64>,
    /// The seat error: Σh offset, mm, and rotation about the planned origin.
    seat_error: (ffkin::Vec3, UnitQuaternion<f64>),
}

/// Why a SEAT or RUN_UNTIL request is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RequestRefused {
    /// A pad touches the part: moving it would put it inside a finger.
    #[error("a pad touches the part: seat it before the approach")]
    PadTouches,
    /// The arm is moving the hand.
    #[error("the scenario's motion has started: the part is seated before it")]
    ScenarioRunning,
    /// RUN_UNTIL on a real-time bus.
    #[error("RUN_UNTIL needs a lockstep bus (ffsim --lockstep)")]
    NotLockstep,
    /// The physics failed to seat it (MuJoCo's process).
    #[error(transparent)]
    Physics(MujocoError),
}

impl Simulator {
    /// A simulator of `hand` and `object`, the drives holding the configured initial joints
    /// until the first command. The part lies at `config.world`'s planned pose composed with
    /// its seat error, or (no pose configured) waits out of reach for [`Simulator::seat`].
    /// The true world is `config.world`'s: μ, joint friction, mass and centre of mass
    /// deviate from the nominal values the daemon plans and controls with. The physics is
    /// `config.physics`: MuJoCo's needs the hand's URDF text (`urdf`; `None`: the embedded
    /// `config/hand.urdf`).
    pub fn new(
        config: &SimConfig,
        hand: HandModel,
        object: &ObjectModel,
        scenario: Scenario,
    ) -> Result<Self, SimError> {
        Self::with_urdf(config, hand, None, object, scenario)
    }

    /// [`Simulator::new`] with the hand URDF's text for the MuJoCo physics.
    pub fn with_urdf(
        config: &SimConfig,
        hand: HandModel,
        urdf: Option<&str>,
        object: &ObjectModel,
        scenario: Scenario,
    ) -> Result<Self, SimError> {
        let path = || object.path.display().to_string();
        let mesh = object
            .mesh
            .as_ref()
            .ok_or_else(|| SimError::NoMesh { path: path() })?;
        let w = &config.world;
        let vertices: Vec<PVec> = mesh.vertices().to_vec();
        let body = Body::from_mesh(
            &vertices,
            mesh.indices(),
            object.mass_kg * w.mass_scale,
            object.mu * w.mu_scale,
            ffkin::Vec3::from(w.com_error_mm),
        )
        .map_err(|e| SimError::Body {
            path: path(),
            what: e.to_string(),
        })?;
        let mut drives = config.drives.clone();
        for k in 0..5 {
            drives.static_friction[k] *= w.friction_scale;
            drives.coulomb_friction[k] *= w.friction_scale;
            drives.viscous_friction[k] *= w.friction_scale;
        }
        let mut contact = config.contact.clone();
        contact.mu *= w.mu_scale;
        let seat_error = w.seat_error();
        let planned = w.seat_position_mm.map(|p| {
            let q = w.seat_rotation_wxyz;
            (
                ffkin::Vec3::from(p),
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3])),
            )
        });
        let motion = scenario.at(0.0);
        let effort_limit = std::array::from_fn(|k| drives.effort_limit(k));
        let pose = planned.map(|p| compose(p, seat_error));
        let world = match config.physics {
            PhysicsKind::Ffsim => Physics::Ffsim(Box::new(World::new(
                hand,
                drives,
                contact,
                body,
                config.initial_joints,
                pose,
                motion.gravity_hand_mps2,
            )?)),
            PhysicsKind::Mujoco => {
                let mut body = body;
                if contact.mu > 0.0 {
                    body.mu = contact.mu;
                }
                let down = motion
                    .gravity_hand_mps2
                    .try_normalize(1e-12)
                    .unwrap_or(ffkin::Vec3::y());
                let parked = (down * PARKED_MM, UnitQuaternion::identity());
                let model = MujocoModel {
                    urdf: urdf.unwrap_or(ffkin::DEFAULT_URDF),
                    drives: &drives,
                    mujoco: &config.mujoco,
                    body: &body,
                    joints: config.initial_joints,
                    gravity_hand_mps2: motion.gravity_hand_mps2,
                };
                Physics::Mujoco(Box::new(MujocoWorld::start(
                    &model,
                    pose.unwrap_or(parked),
                    pose.is_some(),
                )?))
            }
        };
        let mut inputs = [[DriveInput::default(); 5]; 4];
        for (i, finger) in inputs.iter_mut().enumerate() {
            for (k, d) in finger.iter_mut().enumerate() {
                *d = DriveInput {
                    mode: axis_mode::POSITION,
                    position: world.fingers()[i].q[k],
                    effort: 0.0,
                    dead: false,
                };
            }
        }
        let faults = config
            .fault
            .iter()
            .map(Fault::from_config)
            .collect::<Result<Vec<_>, _>>()
            .map_err(SimError::Fault)?;
        let period_ns = (1e9 / config.bus.rate_hz).round() as u64;
        let mut sim = Self {
            world,
            effort_limit,
            gravity_hand_mps2: motion.gravity_hand_mps2,
            faults: Faults::new(faults),
            scenario,
            scenario_start_ns: config.start_scenario.then_some(0),
            rng: SplitMix64::new(config.seed),
            period_ns,
            substeps: config.bus.substeps,
            time_ns: 0,
            sequence: 0,
            inputs,
            resolution: config.drives.encoder_resolution,
            effort_noise: config.drives.effort_noise,
            frozen: [[None; 5]; 4],
            last_position: [[0.0; 5]; 4],
            lockstep: config.bus.mode == crate::config::BusMode::Lockstep,
            command_missed: false,
            last_command_ns: None,
            watchdog: false,
            command_timeout_ns: (config.drives.command_timeout_s * 1e9) as u64,
            watchdog_effort_fraction: config.drives.watchdog_effort_fraction,
            last_feedback: BusFeedback::default(),
            hold_at_ns: (config.bus.paused && config.bus.mode == crate::config::BusMode::Lockstep)
                .then_some(0),
            seat_error,
        };
        for (i, joint) in edge::drives() {
            sim.last_position[i][joint - 1] = sim.encoder(i, joint);
        }
        Ok(sim)
    }

    /// ffsim's own world (`None` on MuJoCo's physics), for tests.
    pub fn world(&self) -> Option<&World> {
        match &self.world {
            Physics::Ffsim(w) => Some(w),
            Physics::Mujoco(_) => None,
        }
    }

    /// The physics.
    pub fn physics(&self) -> &Physics {
        &self.world
    }

    /// Joint effort limits q1..q5 (N, N·mm).
    pub fn effort_limits(&self) -> [f64; 5] {
        self.effort_limit
    }

    /// Bus period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Bus time, s.
    pub fn time_s(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }

    /// Time since the scenario started, s (`None` before).
    pub fn scenario_time_s(&self) -> Option<f64> {
        self.scenario_start_ns
            .map(|t0| (self.time_ns.saturating_sub(t0)) as f64 * 1e-9)
    }

    /// The scenario's length, s.
    pub fn scenario_length_s(&self) -> f64 {
        self.scenario.length_s()
    }

    /// Starts the scenario's motion now (a second start is ignored).
    pub fn start_scenario(&mut self) {
        self.scenario_start_ns.get_or_insert(self.time_ns);
    }

    /// Seats the part at its planned pose (origin in Σh, mm; Σh ← part) composed with the
    /// world's seat error. Refused while a pad touches it or once the scenario runs.
    pub fn seat(
        &mut self,
        planned: (ffkin::Vec3, UnitQuaternion<f64>),
    ) -> Result<(), RequestRefused> {
        if self.scenario_start_ns.is_some() {
            return Err(RequestRefused::ScenarioRunning);
        }
        if self.world.pads().iter().any(|p| p.active) {
            return Err(RequestRefused::PadTouches);
        }
        self.world
            .seat_part(compose(planned, self.seat_error))
            .map_err(RequestRefused::Physics)
    }

    /// True once the part is in the hand.
    pub fn seated(&self) -> bool {
        self.world.seated()
    }

    /// Lockstep: the bus may run up to bus time `until_s` and holds there.
    pub fn run_until(&mut self, until_s: f64) -> Result<(), RequestRefused> {
        if !self.lockstep {
            return Err(RequestRefused::NotLockstep);
        }
        self.hold_at_ns = Some((until_s * 1e9).round() as u64);
        Ok(())
    }

    /// True while a lockstep bus holds at its RUN_UNTIL time (no cycle may run).
    pub fn held(&self) -> bool {
        self.hold_at_ns.is_some_and(|t| self.time_ns >= t)
    }

    /// Adds a fault starting now.
    pub fn inject(
        &mut self,
        kind: u32,
        axis: u32,
        duration_s: f64,
        value: f64,
    ) -> Result<(), String> {
        let f = Fault::new(kind, self.time_s(), duration_s, axis, value)?;
        self.faults.push(f);
        Ok(())
    }

    /// Removes every fault (a frozen encoder reads again).
    pub fn clear_faults(&mut self) {
        self.faults.clear();
        self.frozen = [[None; 5]; 4];
    }

    /// Takes a validated command as the drives' set-points.
    pub fn apply(&mut self, command: &BusCommand) {
        edge::take_set_points(command, &mut self.inputs);
        self.command_missed = false;
        self.last_command_ns = Some(self.time_ns);
        self.watchdog = false;
    }

    /// True while the drives' command watchdog holds them (no command for
    /// `drives.command_timeout_s`, after a first command).
    pub fn watchdog_tripped(&self) -> bool {
        self.watchdog
    }

    /// Notes that no command came for the last feedback (the drives keep the last one).
    pub fn command_missed(&mut self) {
        self.command_missed = true;
    }

    /// One bus cycle of physics under the scenario's motion and the faults (an error only
    /// from MuJoCo's process: it ended, or its step diverged).
    pub fn advance(&mut self) -> Result<(), MujocoError> {
        let t = self.time_s();
        for (i, joint) in edge::drives() {
            self.inputs[i][joint - 1].dead = self.faults.motor_dead(t, edge::axis(i, joint));
        }
        // The command watchdog: a commanded bus that goes quiet bounds every torque (a drive
        // that was never commanded holds its initial posture in position mode).
        if self
            .last_command_ns
            .is_some_and(|t| self.time_ns.saturating_sub(t) >= self.command_timeout_ns)
        {
            self.watchdog = true;
        }
        let mut inputs = self.inputs;
        if self.watchdog {
            let limits = self.effort_limit;
            for finger in inputs.iter_mut() {
                for (k, d) in finger.iter_mut().enumerate() {
                    if d.mode == axis_mode::TORQUE {
                        let bound = limits[k] * self.watchdog_effort_fraction;
                        d.effort = d.effort.clamp(-bound, bound);
                    }
                }
            }
        }
        let motion = self.scenario.at(self.scenario_time_s().unwrap_or(0.0));
        self.gravity_hand_mps2 = motion.gravity_hand_mps2;
        self.world.cycle(
            &inputs,
            motion.gravity_hand_mps2,
            motion.seat_offset_mm,
            self.period_ns as f64 * 1e-9,
            self.substeps,
        )?;
        self.time_ns += self.period_ns;
        Ok(())
    }

    /// The fate of the next feedback frame (draws from the seeded generator only when a drop
    /// fault is active).
    pub fn fate(&mut self) -> Fate {
        let t = self.time_s();
        if self.faults.stalled(t) {
            return Fate::Stalled;
        }
        let p = self.faults.drop_probability(t);
        if p > 0.0 && self.rng.uniform() < p {
            return Fate::Dropped;
        }
        Fate::Publish {
            delay_ms: self.faults.delay_ms(t),
        }
    }

    fn encoder(&self, i: usize, joint: usize) -> f64 {
        let q = self.frozen[i][joint - 1].unwrap_or(self.world.fingers()[i].q[joint - 1]);
        let r = self.resolution[joint - 1];
        (q / r).round() * r
    }

    /// Measures the drives and returns the next feedback frame (every call takes a new
    /// sequence number, published or not).
    pub fn feedback(&mut self) -> BusFeedback {
        let t = self.time_s();
        self.sequence += 1;
        let period_s = self.period_ns as f64 * 1e-9;
        let mut fb = BusFeedback {
            version: WIRE_VERSION,
            bus_status: bus_status::SIMULATED
                | if self.lockstep {
                    bus_status::LOCKSTEP
                } else {
                    0
                }
                | if self.command_missed {
                    bus_status::COMMAND_MISSED
                } else {
                    0
                },
            sequence: self.sequence,
            stamp_ns: self.time_ns,
            axes: [AxisFeedback::default(); ffipc::AXES],
        };
        // In bus axis order: the effort noise draws from one seeded stream.
        let mut readings: PerJoint<AxisFeedback> = [[AxisFeedback::default(); 5]; 4];
        for (i, joint) in edge::drives() {
            let k = joint - 1;
            if self.faults.encoder_frozen(t, edge::axis(i, joint)) {
                if self.frozen[i][k].is_none() {
                    self.frozen[i][k] = Some(self.world.fingers()[i].q[k]);
                }
            } else {
                self.frozen[i][k] = None;
            }
            let position = self.encoder(i, joint);
            let velocity = (position - self.last_position[i][k]) / period_s;
            self.last_position[i][k] = position;
            let dead = self.inputs[i][k].dead;
            let noise = self.effort_noise[k] * self.rng.normal();
            let f = &self.world.fingers()[i];
            readings[i][k] = AxisFeedback {
                position,
                velocity,
                effort: if dead { 0.0 } else { f.effort[k] + noise },
                status: if dead || self.watchdog {
                    axis_status::FAULT
                } else {
                    axis_status::ENABLED
                        | if f.saturated[k] {
                            axis_status::SATURATED
                        } else {
                            0
                        }
                },
                reserved: 0,
            };
        }
        fb.axes = edge::frame_axes(&readings);
        self.last_feedback = fb;
        fb
    }

    /// The last feedback frame made (for a lockstep re-send).
    pub fn last_feedback(&self) -> BusFeedback {
        self.last_feedback
    }

    /// The last feedback frame's sequence number.
    pub fn sequence(&self) -> u64 {
        self.sequence
    }

    /// The ground truth of the current state, tagged with the last feedback's sequence.
    pub fn truth(&self) -> SimTruth {
        let w = &self.world;
        let (position, q) = w.part_pose();
        let mut truth = SimTruth {
            version: WIRE_VERSION,
            sequence: self.sequence,
            stamp_ns: self.time_ns,
            on_seat: u32::from(w.seat_force_n() > 0.0),
            object_position_mm: position.into(),
            object_rotation_wxyz: [q.w, q.i, q.j, q.k],
            gravity_hand_mps2: self.gravity_hand_mps2.into(),
            ..SimTruth::default()
        };
        for (i, pad) in w.pads().iter().enumerate() {
            if pad.active {
                truth.contact_mask |= 1 << i;
            }
            if pad.slipping {
                truth.slip_mask |= 1 << i;
            }
            truth.contact_force_hand[i] = pad.force_hand.into();
            truth.pressure_centre_hand_mm[i] = pad.pressure_centre_hand_mm.into();
            truth.contact_moment_hand_nmm[i] = pad.moment_hand_nmm.into();
            truth.slip_mm[i] = pad.slip_mm;
        }
        truth.applied_effort = edge::per_axis(&w.fingers().each_ref().map(|f| f.effort));
        truth
    }
}

/// The true pose of a part planned at `planned` (origin, Σh ← part) with the seat error
/// `(offset, rotation)` in Σh: rotated about its planned origin, then offset.
pub fn compose(
    planned: (ffkin::Vec3, UnitQuaternion<f64>),
    error: (ffkin::Vec3, UnitQuaternion<f64>),
) -> (ffkin::Vec3, UnitQuaternion<f64>) {
    (planned.0 + error.0, error.1 * planned.1)
}
