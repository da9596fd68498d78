//! The simulator's configuration (`config/ffsim.toml`): every key has a default and a
//! comment there; unknown keys are refused with their name.

use std::path::{Path, PathBuf};

use serde::Deserialize;

/// Why a configuration, scenario or fault cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}: {what}")]
pub struct ConfigError {
    /// File (or "command line").
    pub source_name: String,
    /// What is wrong, naming the key.
    pub what: String,
}

impl ConfigError {
    pub(crate) fn new(source_name: impl Into<String>, what: impl Into<String>) -> Self {
        Self {
            source_name: source_name.into(),
            what: what.into(),
        }
    }
}

/// How the bus advances.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BusMode {
    /// Paced by the clock, one cycle per period.
    #[default]
    Realtime,
    /// One cycle per command answering the previous feedback: deterministic, for tests.
    Lockstep,
}

/// Which physics the bus runs on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PhysicsKind {
    /// ffsim's own world (`world.rs`): in process, deterministic.
    #[default]
    Ffsim,
    /// MuJoCo, in a Python child process (`[mujoco]`; docs/mujoco.md).
    Mujoco,
}

/// `[mujoco]`: the MuJoCo physics (`physics = "mujoco"`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MujocoConfig {
    /// The Python interpreter with the `mujoco` and `numpy` packages; empty: `$FFHAND_PYTHON`,
    /// else `~/.cache/ffhand/venv/bin/python` where `.ci/run` makes one, else `python3`.
    pub python: String,
    /// MuJoCo's time step, s (a bus cycle is as many steps as fit in it).
    pub timestep_s: f64,
    /// Edge of the grid cells that cut the part's surface into convex patches, mm.
    pub patch_mm: f64,
    /// Thickness of each patch below the surface, mm.
    pub shell_mm: f64,
    /// Contact `solref` of the pads on the part: time constant s, damping ratio.
    pub solref: [f64; 2],
    /// Contact `solimp`.
    pub solimp: [f64; 5],
    /// `solref` of the seat's weld (the fixture holding the part until the lift).
    pub seat_solref: [f64; 2],
    /// `impratio` (elliptic cones): how much stiffer friction is than the normal.
    pub impratio: f64,
    /// `noslip_iterations`: post-solve iterations that stop a sticking contact creeping.
    pub noslip_iterations: u32,
    /// A pad slips while its contact slides faster than this, mm/s.
    pub slip_speed_mm_s: f64,
    /// MuJoCo's arena for constraints, MB (a part that meets the hand at many patches needs
    /// more).
    pub memory_mb: u32,
}

impl Default for MujocoConfig {
    fn default() -> Self {
        Self {
            python: String::new(),
            timestep_s: 0.001,
            patch_mm: 10.0,
            shell_mm: 2.0,
            solref: [0.004, 1.0],
            solimp: [0.95, 0.99, 0.001, 0.5, 2.0],
            seat_solref: [0.01, 1.0],
            impratio: 10.0,
            noslip_iterations: 30,
            slip_speed_mm_s: 1.0,
            memory_mb: 64,
        }
    }
}

impl MujocoConfig {
    fn check(&self) -> Result<(), String> {
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("mujoco.{key} = {v} must be positive"))
            }
        };
        if !(1e-5..=0.01).contains(&self.timestep_s) {
            return Err(format!(
                "mujoco.timestep_s = {} is outside 1e-5..=0.01",
                self.timestep_s
            ));
        }
        positive("patch_mm", self.patch_mm)?;
        positive("shell_mm", self.shell_mm)?;
        positive("impratio", self.impratio)?;
        positive("slip_speed_mm_s", self.slip_speed_mm_s)?;
        if !(1..=4096).contains(&self.memory_mb) {
            return Err(format!(
                "mujoco.memory_mb = {} is outside 1..=4096",
                self.memory_mb
            ));
        }
        for (key, v) in [("solref", &self.solref), ("seat_solref", &self.seat_solref)] {
            positive(&format!("{key}[0]"), v[0])?;
            positive(&format!("{key}[1]"), v[1])?;
        }
        if self.solimp.iter().any(|v| !v.is_finite()) {
            return Err("mujoco.solimp must be finite".into());
        }
        Ok(())
    }
}

/// `[bus]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BusConfig {
    /// Bus rate, Hz (250..=4000).
    pub rate_hz: f64,
    /// Realtime or lockstep.
    pub mode: BusMode,
    /// Lockstep: re-publish the last feedback when no command came for this long, s.
    pub resend_s: f64,
    /// Physics steps per bus cycle.
    pub substeps: usize,
    /// Lockstep: bus time runs at most this many times as fast as the wall clock (0: as
    /// fast as the daemon answers). Participants that live on the wall clock — an arm client
    /// streaming the orientation, the daemon's gravity-following re-solves at 50 Hz — fall
    /// behind a bus that runs many times faster than real time.
    pub max_speed: f64,
    /// Lockstep: start held at bus time 0; the bus then runs only as far as RUN_UNTIL
    /// requests on `<prefix>/sim/control` let it (how `ffd demo` paces a lockstep pick so
    /// that the arm's stream and every figure fall on the same cycles each run).
    pub paused: bool,
}

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            mode: BusMode::Realtime,
            resend_s: 0.1,
            substeps: 4,
            max_speed: 0.0,
            paused: false,
        }
    }
}

/// `[drives]`: per joint q1..q5, the same for every finger.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveConfig {
    /// Motor torque limits, N·m (RSF-5A 1.4, RSF-3A 0.3; §2.1).
    pub motor_torque_nm: [f64; 5],
    /// Motors per joint (joint 3 has two).
    pub motors: [f64; 5],
    /// Gear ratio output:motor (q2 1:2, q3 1:4, q4 1:4).
    pub gear_ratio: [f64; 5],
    /// Transmission of the prismatic joints: joint force per motor torque, N per N·m
    /// (q1 ball screw 1 mm pitch: 2π/0.001; q5 rack and pinion 1:4 on a 10 mm pinion: 400).
    pub transmission_n_per_nm: [f64; 5],
    /// Reflected drive inertia at the joint: kg (q1, q5), kg·mm² (q2..q4). Estimates.
    pub reflected_inertia: [f64; 5],
    /// Static friction band: N (q1, q5), N·mm (q2..q4).
    pub static_friction: [f64; 5],
    /// Coulomb (sliding) friction, same units.
    pub coulomb_friction: [f64; 5],
    /// Viscous friction per unit velocity: N·s/mm or N·mm·s/rad.
    pub viscous_friction: [f64; 5],
    /// Below this speed a joint may stick (mm/s or rad/s).
    pub stick_velocity: f64,
    /// Position-mode servo stiffness: N/mm or N·mm/rad.
    pub position_kp: [f64; 5],
    /// Position-mode servo damping: N·s/mm or N·mm·s/rad.
    pub position_kd: [f64; 5],
    /// Encoder resolution: mm or rad per count.
    pub encoder_resolution: [f64; 5],
    /// Measurement noise of the effort (current sensing), standard deviation, N or N·mm.
    pub effort_noise: [f64; 5],
    /// The drives' command watchdog: no command for this long (bus time) and every drive
    /// bounds its torque to `watchdog_effort_fraction` of its limit and reports FAULT until
    /// commands come again, s.
    pub command_timeout_s: f64,
    /// Torque bound of the watchdog's reaction, fraction of each joint's effort limit.
    pub watchdog_effort_fraction: f64,
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            motor_torque_nm: [1.4, 1.4, 1.4, 1.4, 0.3],
            motors: [1.0, 1.0, 2.0, 1.0, 1.0],
            gear_ratio: [1.0, 2.0, 4.0, 4.0, 1.0],
            transmission_n_per_nm: [2.0 * std::f64::consts::PI / 0.001, 0.0, 0.0, 0.0, 400.0],
            reflected_inertia: [10.0, 150.0, 600.0, 300.0, 0.2],
            static_friction: [2.0, 4.0, 8.0, 4.0, 0.15],
            coulomb_friction: [1.5, 3.0, 6.0, 3.0, 0.1],
            viscous_friction: [0.01, 2.0, 4.0, 2.0, 0.001],
            stick_velocity: 1.0e-3,
            position_kp: [2000.0, 2.0e5, 4.0e5, 2.0e5, 50.0],
            position_kd: [9.0, 400.0, 800.0, 400.0, 0.2],
            encoder_resolution: [1.0e-4, 1.0e-5, 1.0e-5, 1.0e-5, 1.0e-4],
            effort_noise: [0.0, 0.2, 0.2, 0.2, 0.01],
            command_timeout_s: 0.1,
            watchdog_effort_fraction: 0.3,
        }
    }
}

impl DriveConfig {
    /// Joint effort limit k (0-based): N (prismatic) or N·mm (revolute).
    pub fn effort_limit(&self, k: usize) -> f64 {
        let motor = self.motor_torque_nm[k] * self.motors[k];
        if k == 0 || k == 4 {
            motor * self.transmission_n_per_nm[k]
        } else {
            motor * self.gear_ratio[k] * 1000.0
        }
    }
}

/// `[contact]`: the urethane pads and the seat.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    /// Sample points of the pad along X5 and Y5 (the pressure is integrated over them).
    pub pad_samples: [usize; 2],
    /// Normal stiffness of a whole pad, N/mm.
    pub normal_stiffness_n_per_mm: f64,
    /// Normal damping of a whole pad, N·s/mm.
    pub normal_damping_ns_per_mm: f64,
    /// Tangential (stick) stiffness of a pad, N/mm.
    pub tangential_stiffness_n_per_mm: f64,
    /// Tangential damping of a pad, N·s/mm.
    pub tangential_damping_ns_per_mm: f64,
    /// Friction coefficient; 0: the object model's μ.
    pub mu: f64,
    /// Seat stiffness, N/mm (its rotational hold is as stiff at the part's radius of gyration).
    pub seat_stiffness_n_per_mm: f64,
    /// Seat damping, N·s/mm.
    pub seat_damping_ns_per_mm: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            pad_samples: [3, 3],
            normal_stiffness_n_per_mm: 20.0,
            normal_damping_ns_per_mm: 0.05,
            tangential_stiffness_n_per_mm: 20.0,
            tangential_damping_ns_per_mm: 0.05,
            mu: 0.0,
            seat_stiffness_n_per_mm: 200.0,
            seat_damping_ns_per_mm: 0.5,
        }
    }
}

/// `[world]`: where the part really lies and what it and the drives really are. The planner
/// and the controller see only the nominal values (the object file's, the drives' of
/// `[drives]`); these are the true world's deviations from them.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldConfig {
    /// The part's planned origin in Σh, mm (where the arm brought the hand to, eq. 51).
    /// None: the part waits on a seat out of the hand's reach until a SEAT request gives
    /// the planned pose.
    pub seat_position_mm: Option<[f64; 3]>,
    /// Its planned rotation Σh ← object (w, x, y, z), with `seat_position_mm`.
    pub seat_rotation_wxyz: [f64; 4],
    /// The part's true origin less its planned one, Σh, mm.
    pub seat_error_mm: [f64; 3],
    /// The part's true rotation relative to the planned one, about its planned origin: RX
    /// about Σh's X, then RY about Y, then RZ about Z, degrees.
    pub seat_error_deg: [f64; 3],
    /// The true μ is the nominal one (the object file's, or `contact.mu`) × this.
    pub mu_scale: f64,
    /// Every joint's static, Coulomb and viscous friction × this.
    pub friction_scale: f64,
    /// The true mass is the object file's × this (the inertia scales with it).
    pub mass_scale: f64,
    /// The true centre of mass less the object file's, in the part's frame, mm.
    pub com_error_mm: [f64; 3],
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            seat_position_mm: None,
            seat_rotation_wxyz: [1.0, 0.0, 0.0, 0.0],
            seat_error_mm: [0.0; 3],
            seat_error_deg: [0.0; 3],
            mu_scale: 1.0,
            friction_scale: 1.0,
            mass_scale: 1.0,
            com_error_mm: [0.0; 3],
        }
    }
}

impl WorldConfig {
    /// The seat error as a pose: (Σh offset mm, rotation about the planned origin).
    pub fn seat_error(&self) -> (ffkin::Vec3, nalgebra::UnitQuaternion<f64>) {
        let [rx, ry, rz] = self.seat_error_deg.map(f64::to_radians);
        (
            ffkin::Vec3::from(self.seat_error_mm),
            // from_euler_angles(roll, pitch, yaw) = Rz(yaw)·Ry(pitch)·Rx(roll): X first.
            nalgebra::UnitQuaternion::from_euler_angles(rx, ry, rz),
        )
    }

    /// Checks ranges: the scales positive, everything finite, the pose's rotation unit.
    pub fn check(&self) -> Result<(), String> {
        for (key, v) in [
            ("world.mu_scale", self.mu_scale),
            ("world.mass_scale", self.mass_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{key} = {v} must be positive"));
            }
        }
        if !(self.friction_scale.is_finite() && self.friction_scale >= 0.0) {
            return Err(format!(
                "world.friction_scale = {} must be finite and ≥ 0",
                self.friction_scale
            ));
        }
        for (key, v) in [
            ("world.seat_error_mm", &self.seat_error_mm),
            ("world.seat_error_deg", &self.seat_error_deg),
            ("world.com_error_mm", &self.com_error_mm),
        ] {
            if let Some(k) = v.iter().position(|x| !(x.is_finite() && x.abs() <= 1000.0)) {
                return Err(format!(
                    "{key}[{k}] = {} must be finite, within ±1000",
                    v[k]
                ));
            }
        }
        if let Some(p) = self.seat_position_mm {
            if p.iter().any(|x| !(x.is_finite() && x.abs() <= 1.0e4)) {
                return Err(format!(
                    "world.seat_position_mm = {p:?} must be finite, within ±10 m"
                ));
            }
        }
        let q = self.seat_rotation_wxyz;
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm.is_nan() || (norm - 1.0).abs() > 1e-6 {
            return Err(format!(
                "world.seat_rotation_wxyz = {q:?} must be a unit quaternion (norm {norm})"
            ));
        }
        Ok(())
    }
}

/// One fault (`[[fault]]`, or `--fault kind,at=S,...`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultConfig {
    /// drop_feedback, latency_spike, frozen_encoder, dead_motor, stalled_bus.
    pub kind: String,
    /// Bus time when it starts, s.
    #[serde(default)]
    pub at_s: f64,
    /// How long, s (0: forever).
    #[serde(default)]
    pub duration_s: f64,
    /// Axis 0..18 (frozen_encoder, dead_motor).
    #[serde(default)]
    pub axis: u32,
    /// Probability (drop_feedback) or delay in ms (latency_spike).
    #[serde(default)]
    pub value: f64,
}

/// The whole configuration.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Service prefix.
    pub prefix: String,
    /// Seed of the measurement noise and the dropped frames.
    pub seed: u64,
    /// Hand URDF; empty: the embedded `config/hand.urdf`.
    pub hand: PathBuf,
    /// Object model: a name from the shipped library (embedded in the binary) or the path of
    /// a TOML file, as `ffd plan` reads.
    pub object: PathBuf,
    /// Scenario file; empty: the built-in §5 motion.
    pub scenario: PathBuf,
    /// Start the scenario at bus time 0 instead of on request.
    pub start_scenario: bool,
    /// Initial joints per finger q1..q5 (mm, rad); the default opens the hand.
    pub initial_joints: [[f64; 5]; 4],
    /// Stop after this much bus time, s (0: run until SIGINT/SIGTERM).
    pub duration_s: f64,
    /// `[bus]`.
    pub bus: BusConfig,
    /// `[drives]`.
    pub drives: DriveConfig,
    /// `[contact]`.
    pub contact: ContactConfig,
    /// `[world]`.
    pub world: WorldConfig,
    /// `[[fault]]`.
    pub fault: Vec<FaultConfig>,
    /// The physics: "ffsim" (its own) or "mujoco".
    pub physics: PhysicsKind,
    /// `[mujoco]`.
    pub mujoco: MujocoConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            prefix: "ffhand".into(),
            seed: 1,
            hand: PathBuf::new(),
            object: PathBuf::from("door_mirror"),
            scenario: PathBuf::new(),
            start_scenario: false,
            initial_joints: [
                [0.0, -0.2, 0.3, 0.3, 0.0],
                [0.0, 0.2, -0.3, -0.3, 0.0],
                [0.0, -0.2, 0.3, 0.3, 0.0],
                [0.0, 0.2, -0.3, -0.3, 0.0],
            ],
            duration_s: 0.0,
            bus: BusConfig::default(),
            drives: DriveConfig::default(),
            contact: ContactConfig::default(),
            world: WorldConfig::default(),
            fault: Vec::new(),
            physics: PhysicsKind::Ffsim,
            mujoco: MujocoConfig::default(),
        }
    }
}

impl SimConfig {
    /// Reads a configuration file; relative paths in it are relative to the working directory.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(&name, format!("cannot read: {e}")))?;
        let cfg: SimConfig = toml::from_str(&text).map_err(|e| {
            let mut what = e.to_string().replace('\n', " ");
            if what.contains("pad_half_size_mm") {
                what.push_str(
                    " (the pad's size moved to the hand URDF: the box \
                     <collision name=\"finger<i>_pad_box\"> on finger<i>_pad)",
                );
            }
            ConfigError::new(&name, what)
        })?;
        cfg.check(&name)?;
        Ok(cfg)
    }

    /// Checks ranges (also after command-line overrides).
    pub fn check(&self, name: &str) -> Result<(), ConfigError> {
        let err = |what: String| Err(ConfigError::new(name, what));
        if !(250.0..=4000.0).contains(&self.bus.rate_hz) {
            return err(format!(
                "bus.rate_hz = {} is outside 250..=4000",
                self.bus.rate_hz
            ));
        }
        if !(1..=32).contains(&self.bus.substeps) {
            return err(format!(
                "bus.substeps = {} is outside 1..=32",
                self.bus.substeps
            ));
        }
        if !(self.bus.max_speed.is_finite() && self.bus.max_speed >= 0.0) {
            return err(format!(
                "bus.max_speed = {} must be finite and ≥ 0",
                self.bus.max_speed
            ));
        }
        if self.bus.resend_s.is_nan() || self.bus.resend_s <= 0.0 {
            return err("bus.resend_s must be positive".into());
        }
        let d = &self.drives;
        for (key, v) in [
            ("drives.motor_torque_nm", &d.motor_torque_nm),
            ("drives.motors", &d.motors),
            ("drives.reflected_inertia", &d.reflected_inertia),
            ("drives.encoder_resolution", &d.encoder_resolution),
        ] {
            if let Some(k) = v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
                return err(format!("{key}[{k}] = {} must be positive", v[k]));
            }
        }
        for (key, v) in [
            ("drives.gear_ratio", &d.gear_ratio),
            ("drives.transmission_n_per_nm", &d.transmission_n_per_nm),
            ("drives.static_friction", &d.static_friction),
            ("drives.coulomb_friction", &d.coulomb_friction),
            ("drives.viscous_friction", &d.viscous_friction),
            ("drives.position_kp", &d.position_kp),
            ("drives.position_kd", &d.position_kd),
            ("drives.effort_noise", &d.effort_noise),
        ] {
            if let Some(k) = v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
                return err(format!("{key}[{k}] = {} must be finite and ≥ 0", v[k]));
            }
        }
        if !(d.command_timeout_s.is_finite() && d.command_timeout_s > 0.0) {
            return err(format!(
                "drives.command_timeout_s = {} must be positive",
                d.command_timeout_s
            ));
        }
        if !(0.0..=1.0).contains(&d.watchdog_effort_fraction) {
            return err(format!(
                "drives.watchdog_effort_fraction = {} is outside 0..=1",
                d.watchdog_effort_fraction
            ));
        }
        for k in 0..5 {
            if d.coulomb_friction[k] > d.static_friction[k] {
                return err(format!(
                    "drives.coulomb_friction[{k}] exceeds drives.static_friction[{k}]"
                ));
            }
            if d.effort_limit(k).is_nan() || d.effort_limit(k) <= 0.0 {
                return err(format!("drives: joint q{} has no effort limit", k + 1));
            }
        }
        let c = &self.contact;
        if c.pad_samples.iter().any(|&n| !(1..=9).contains(&n)) {
            return err("contact.pad_samples must be 1..=9 each".into());
        }
        for (key, v) in [
            (
                "contact.normal_stiffness_n_per_mm",
                c.normal_stiffness_n_per_mm,
            ),
            (
                "contact.tangential_stiffness_n_per_mm",
                c.tangential_stiffness_n_per_mm,
            ),
            ("contact.seat_stiffness_n_per_mm", c.seat_stiffness_n_per_mm),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return err(format!("{key} must be positive"));
            }
        }
        for (key, v) in [
            (
                "contact.normal_damping_ns_per_mm",
                c.normal_damping_ns_per_mm,
            ),
            (
                "contact.tangential_damping_ns_per_mm",
                c.tangential_damping_ns_per_mm,
            ),
            ("contact.seat_damping_ns_per_mm", c.seat_damping_ns_per_mm),
            ("contact.mu", c.mu),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return err(format!("{key} must be finite and ≥ 0"));
            }
        }
        if !(self.duration_s.is_finite() && self.duration_s >= 0.0) {
            return err("duration_s must be finite and ≥ 0".into());
        }
        if self
            .initial_joints
            .as_flattened()
            .iter()
            .any(|v| !v.is_finite())
        {
            return err("initial_joints must be finite".into());
        }
        self.world
            .check()
            .map_err(|what| ConfigError::new(name, what))?;
        self.mujoco
            .check()
            .map_err(|what| ConfigError::new(name, what))?;
        for f in &self.fault {
            crate::faults::Fault::from_config(f).map_err(|what| ConfigError::new(name, what))?;
        }
        Ok(())
    }
}
