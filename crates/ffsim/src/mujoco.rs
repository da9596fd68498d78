//! The MuJoCo physics: the same bus, sensors, faults and scenario as ffsim's own world, with
//! the hand and the part simulated by MuJoCo (DeepMind's engine, which this project did not
//! write) in a Python child process (`python/mujoco_world.py`, embedded in the binary).
//!
//! The child builds the model from the hand URDF and the part's mesh and runs the drives as
//! ffsim's do: a position servo (`drives.position_kp`/`position_kd`) or a torque motor per
//! joint, both bounded by the joint's effort limit through its gear or transmission (§2.1);
//! the drives' reflected inertia as armature, viscous friction as damping, Coulomb friction as
//! `frictionloss`. The part collides through convex patches cut from its surface by a grid
//! (any closed mesh, no plan needed). The seat is a weld to a fixture, released when the arm
//! first lifts the hand. Each bus cycle is one round trip over the child's stdin and stdout.

use std::io::{BufReader, BufWriter, Read, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use ffkin::Vec3;
use nalgebra::{Quaternion, UnitQuaternion};

use crate::config::{DriveConfig, MujocoConfig};
use crate::world::{Body, DriveInput, FingerBody, PadContact};

/// The child's script.
const SCRIPT: &str = include_str!("../python/mujoco_world.py");
/// What `python -c` runs: the script, read from the first line's length of stdin (so that
/// `ps` shows one short line), then the protocol on the same pipe.
const BOOT: &str = "import sys; n = int(sys.stdin.buffer.readline()); \
                    exec(compile(sys.stdin.buffer.read(n), 'ffsim/mujoco_world.py', 'exec'))";
/// f64s in one state block (the layout of `World.state` in the script).
const STATE_LEN: usize = 119;
/// f64s in one cycle message.
const CYCLE_LEN: usize = 85;

/// Why the MuJoCo physics cannot run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MujocoError {
    /// The interpreter could not be started.
    #[error(
        "cannot start {python} for the MuJoCo physics: {kind} (set [mujoco] python or \
         FFHAND_PYTHON to a Python with the mujoco and numpy packages)"
    )]
    Spawn {
        /// The interpreter.
        python: String,
        /// Why.
        kind: std::io::ErrorKind,
    },
    /// The child reported a failure (its own words: a missing package, a model MuJoCo
    /// refuses, a diverged step).
    #[error("MuJoCo physics: {0}")]
    Child(String),
    /// The child ended or the pipe broke.
    #[error("the MuJoCo physics process ended unexpectedly ({0})")]
    Gone(std::io::ErrorKind),
    /// The child answered out of protocol.
    #[error("the MuJoCo physics process answered out of protocol (tag {0:?})")]
    Protocol(u8),
}

/// What the child needs to build its model.
pub struct MujocoModel<'a> {
    /// The hand URDF's text.
    pub urdf: &'a str,
    /// The drives (with the true world's friction).
    pub drives: &'a DriveConfig,
    /// `[mujoco]`.
    pub mujoco: &'a MujocoConfig,
    /// The part as ffsim's world has it (true mass, centre of mass, μ).
    pub body: &'a Body,
    /// Initial joints.
    pub joints: [[f64; 5]; 4],
    /// Gravity in Σh, m/s².
    pub gravity_hand_mps2: Vec3,
}

/// The MuJoCo world: a child process and the state of its last answer.
pub struct MujocoWorld {
    child: Child,
    /// `None` once closed (on drop).
    to_child: Option<BufWriter<ChildStdin>>,
    from_child: BufReader<ChildStdout>,
    /// Finger joint states and the drives' applied efforts.
    pub fingers: [FingerBody; 4],
    /// Pad contacts: active, slipping, force on the part (Σh), slip since contact.
    pub pads: [PadContact; 4],
    /// The part's frame origin in Σh, mm, and Σh ← part.
    pub part: (Vec3, UnitQuaternion<f64>),
    /// The fixture's force on the part, N (0 once lifted).
    pub seat_force_n: f64,
    /// The part is in the hand (seated at a pose).
    pub seated: bool,
    /// Convex patches the part collides through.
    pub patches: usize,
    /// MuJoCo's time, s.
    pub time_s: f64,
    /// Joint effort limits q1..q5 (N, N·mm).
    effort_limit: [f64; 5],
    /// The child's MuJoCo version.
    pub version: String,
}

impl std::fmt::Debug for MujocoWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MujocoWorld")
            .field("pid", &self.child.id())
            .field("patches", &self.patches)
            .field("time_s", &self.time_s)
            .finish_non_exhaustive()
    }
}

/// The interpreter: `[mujoco] python`, else `$FFHAND_PYTHON`, else the venv `.ci/run` makes
/// (`~/.cache/ffhand/venv`), else `python3`.
pub fn python(configured: &str) -> String {
    if !configured.is_empty() {
        return configured.to_string();
    }
    if let Some(p) = std::env::var_os("FFHAND_PYTHON").filter(|p| !p.is_empty()) {
        return p.to_string_lossy().into_owned();
    }
    if let Some(home) = std::env::var_os("HOME") {
        let venv = PathBuf::from(home).join(".cache/ffhand/venv/bin/python");
        if venv.exists() {
            return venv.to_string_lossy().into_owned();
        }
    }
    "python3".into()
}

impl MujocoWorld {
    /// Starts the child and builds the model, the part parked at `pose` (`seated` false) or
    /// in the hand.
    pub fn start(
        model: &MujocoModel<'_>,
        pose: (Vec3, UnitQuaternion<f64>),
        seated: bool,
    ) -> Result<Self, MujocoError> {
        let python = python(&model.mujoco.python);
        let mut child = Command::new(&python)
            .arg("-c")
            .arg(BOOT)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| MujocoError::Spawn {
                python: python.clone(),
                kind: e.kind(),
            })?;
        let to_child = Some(BufWriter::new(child.stdin.take().expect("piped stdin")));
        let from_child = BufReader::new(child.stdout.take().expect("piped stdout"));
        let mut world = Self {
            child,
            to_child,
            from_child,
            fingers: [FingerBody::default(); 4],
            pads: [PadContact::default(); 4],
            part: pose,
            seat_force_n: 0.0,
            seated,
            patches: 0,
            time_s: 0.0,
            version: String::new(),
            effort_limit: std::array::from_fn(|k| model.drives.effort_limit(k)),
        };
        let init = world.init_json(model, pose, seated);
        let mut msg = Vec::with_capacity(SCRIPT.len() + init.len() + 16);
        msg.extend_from_slice(format!("{}\n", SCRIPT.len()).as_bytes());
        msg.extend_from_slice(SCRIPT.as_bytes());
        msg.push(b'I');
        msg.extend_from_slice(&(init.len() as u32).to_le_bytes());
        msg.extend_from_slice(init.as_bytes());
        world.send(&msg)?;
        let answer = world.read_tagged(b'J')?;
        let answer: serde_json::Value =
            serde_json::from_slice(&answer).map_err(|_| MujocoError::Protocol(b'J'))?;
        world.patches = answer["patches"].as_u64().unwrap_or(0) as usize;
        world.version = answer["mujoco"].as_str().unwrap_or_default().to_string();
        world.read_state()?;
        Ok(world)
    }

    fn init_json(
        &self,
        model: &MujocoModel<'_>,
        pose: (Vec3, UnitQuaternion<f64>),
        seated: bool,
    ) -> String {
        let d = model.drives;
        let m = model.mujoco;
        let b = model.body;
        // The body's mesh is about its true centre of mass; the script's body frame is the
        // part's, with the centre of mass at `com_mm`.
        let c = b.com_offset_mm;
        let vertices: Vec<f64> = b
            .mesh
            .vertices()
            .iter()
            .flat_map(|v| [v.x + c.x, v.y + c.y, v.z + c.z])
            .collect();
        let triangles: Vec<u32> = b.mesh.indices().iter().flatten().copied().collect();
        let (p, q) = pose;
        let limits: Vec<f64> = (0..5).map(|k| d.effort_limit(k)).collect();
        serde_json::json!({
            "urdf": model.urdf,
            "mujoco": {
                "timestep_s": m.timestep_s,
                "patch_mm": m.patch_mm,
                "shell_mm": m.shell_mm,
                "solref": m.solref,
                "solimp": m.solimp,
                "seat_solref": m.seat_solref,
                "impratio": m.impratio,
                "noslip_iterations": m.noslip_iterations,
                "slip_speed_mm_s": m.slip_speed_mm_s,
                "memory_mb": m.memory_mb,
            },
            "drives": {
                "reflected_inertia": d.reflected_inertia,
                "viscous_friction": d.viscous_friction,
                "coulomb_friction": d.coulomb_friction,
                "position_kp": d.position_kp,
                "position_kd": d.position_kd,
                "effort_limit": limits,
            },
            "part": {
                "vertices_mm": vertices,
                "triangles": triangles,
                "mass_kg": b.mass_kg,
                "com_mm": [c.x, c.y, c.z],
                "inertia_kgmm2": b.inertia_kgmm2.transpose().as_slice(),
                "mu": b.mu,
            },
            "initial_joints": model.joints,
            "pose": [p.x, p.y, p.z, q.w, q.i, q.j, q.k],
            "seated": seated,
            "gravity_hand_mps2": model.gravity_hand_mps2.as_slice(),
        })
        .to_string()
    }

    fn send(&mut self, bytes: &[u8]) -> Result<(), MujocoError> {
        let Some(to_child) = self.to_child.as_mut() else {
            return Err(MujocoError::Gone(std::io::ErrorKind::BrokenPipe));
        };
        let sent = to_child.write_all(bytes).and_then(|()| to_child.flush());
        match sent {
            Ok(()) => Ok(()),
            // The child died: its last words (an E message) say why, when it left any.
            Err(e) => Err(self.last_words().unwrap_or(MujocoError::Gone(e.kind()))),
        }
    }

    fn last_words(&mut self) -> Option<MujocoError> {
        let mut tag = [0u8; 1];
        self.from_child.read_exact(&mut tag).ok()?;
        (tag[0] == b'E').then(|| self.read_error())
    }

    fn read_error(&mut self) -> MujocoError {
        match self.read_len_prefixed() {
            Ok(text) => MujocoError::Child(String::from_utf8_lossy(&text).into_owned()),
            Err(e) => e,
        }
    }

    fn read_len_prefixed(&mut self) -> Result<Vec<u8>, MujocoError> {
        let mut len = [0u8; 4];
        self.from_child
            .read_exact(&mut len)
            .map_err(|e| MujocoError::Gone(e.kind()))?;
        let mut buf = vec![0u8; u32::from_le_bytes(len) as usize];
        self.from_child
            .read_exact(&mut buf)
            .map_err(|e| MujocoError::Gone(e.kind()))?;
        Ok(buf)
    }

    fn read_tag(&mut self) -> Result<u8, MujocoError> {
        let mut tag = [0u8; 1];
        self.from_child
            .read_exact(&mut tag)
            .map_err(|e| MujocoError::Gone(e.kind()))?;
        Ok(tag[0])
    }

    fn read_tagged(&mut self, want: u8) -> Result<Vec<u8>, MujocoError> {
        match self.read_tag()? {
            b'E' => Err(self.read_error()),
            t if t == want => self.read_len_prefixed(),
            t => Err(MujocoError::Protocol(t)),
        }
    }

    fn read_state(&mut self) -> Result<(), MujocoError> {
        match self.read_tag()? {
            b'K' => {}
            b'E' => return Err(self.read_error()),
            t => return Err(MujocoError::Protocol(t)),
        }
        let mut raw = [0u8; STATE_LEN * 8];
        self.from_child
            .read_exact(&mut raw)
            .map_err(|e| MujocoError::Gone(e.kind()))?;
        let v: [f64; STATE_LEN] = std::array::from_fn(|k| {
            f64::from_le_bytes(raw[8 * k..8 * k + 8].try_into().expect("8 bytes"))
        });
        for (i, f) in self.fingers.iter_mut().enumerate() {
            for k in 0..5 {
                let n = 5 * i + k;
                f.q[k] = v[n];
                f.qd[k] = v[20 + n];
                f.effort[k] = v[40 + n];
                // MuJoCo clamps the actuator's force at the limit: a drive at it saturated.
                f.saturated[k] = f.effort[k].abs() >= self.effort_limit[k] * (1.0 - 1e-9);
            }
        }
        for (i, pad) in self.pads.iter_mut().enumerate() {
            pad.active = v[60 + i] > 0.5;
            pad.slipping = v[64 + i] > 0.5;
            pad.force_hand = Vec3::new(v[68 + 3 * i], v[69 + 3 * i], v[70 + 3 * i]);
            pad.slip_mm = v[80 + i];
            pad.pressure_centre_hand_mm = Vec3::new(v[95 + 3 * i], v[96 + 3 * i], v[97 + 3 * i]);
            pad.moment_hand_nmm = Vec3::new(v[107 + 3 * i], v[108 + 3 * i], v[109 + 3 * i]);
        }
        self.part = (
            Vec3::new(v[84], v[85], v[86]),
            UnitQuaternion::from_quaternion(Quaternion::new(v[87], v[88], v[89], v[90])),
        );
        self.seat_force_n = v[91];
        self.seated = v[92] > 0.5;
        self.time_s = v[94];
        Ok(())
    }

    /// One bus cycle of `dt` seconds with the drives' set-points under `gravity_hand_mps2`,
    /// the seat `seat_offset_mm` below its rest.
    pub fn cycle(
        &mut self,
        inputs: &[[DriveInput; 5]; 4],
        gravity_hand_mps2: Vec3,
        seat_offset_mm: f64,
        dt: f64,
    ) -> Result<(), MujocoError> {
        let mut v = [0.0f64; CYCLE_LEN];
        v[..3].copy_from_slice(gravity_hand_mps2.as_slice());
        v[3] = seat_offset_mm;
        v[4] = dt;
        for (i, finger) in inputs.iter().enumerate() {
            for (k, d) in finger.iter().enumerate() {
                let n = 5 + 4 * (5 * i + k);
                v[n] = f64::from(d.mode);
                v[n + 1] = d.position;
                v[n + 2] = d.effort;
                v[n + 3] = f64::from(u8::from(d.dead));
            }
        }
        let mut msg = [0u8; 1 + CYCLE_LEN * 8];
        msg[0] = b'S';
        for (k, x) in v.iter().enumerate() {
            msg[1 + 8 * k..9 + 8 * k].copy_from_slice(&x.to_le_bytes());
        }
        self.send(&msg)?;
        self.read_state()
    }

    /// Seats the part at `pose` (in the hand when `seated`, else parked), welded to the seat.
    pub fn seat(
        &mut self,
        pose: (Vec3, UnitQuaternion<f64>),
        seated: bool,
    ) -> Result<(), MujocoError> {
        let (p, q) = pose;
        let v = [
            p.x,
            p.y,
            p.z,
            q.w,
            q.i,
            q.j,
            q.k,
            f64::from(u8::from(seated)),
        ];
        let mut msg = [0u8; 1 + 64];
        msg[0] = b'P';
        for (k, x) in v.iter().enumerate() {
            msg[1 + 8 * k..9 + 8 * k].copy_from_slice(&x.to_le_bytes());
        }
        self.send(&msg)?;
        self.read_state()
    }
}

impl Drop for MujocoWorld {
    fn drop(&mut self) {
        // Closing its stdin ends the child; it is killed if it has not ended within a second
        // (stuck in a step).
        self.to_child = None;
        let start = std::time::Instant::now();
        while start.elapsed() < std::time::Duration::from_secs(1) {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
