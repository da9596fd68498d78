//! MCAP recording: the RT thread hands each tick to a recorder thread through a bounded
//! lock-free ring (a full ring drops and counts, never blocks); the recorder writes chunked,
//! zstd-compressed MCAP.
//!
//! Channels (message encoding, schema):
//!
//! | topic | encoding | content |
//! |---|---|---|
//! | `/bus/feedback` | `ffhand-wire-v1` | every `BusFeedback` frame as received (raw bytes, docs/wire.md) |
//! | `/bus/command` | `ffhand-wire-v1` | every `BusCommand` frame as sent |
//! | `/ffd/inputs` | `ffhand-inputs-v1` | what the tick got besides the feedback: gravity and the applied request ([`encode_inputs`]) |
//! | `/hand/joint_states` | `json` | positions and efforts (every `decimation`-th cycle) |
//! | `/hand/forces` | `json` | estimated forces, bounds and references per finger |
//! | `/hand/margins` | `json` | live margins d, their least, ξ |
//! | `/hand/phase` | `json` | phase changes with reason |
//! | `/hand/plan` | `json` | plans made |
//! | `/tf`, `/hand/scene`, `/part/scene`, `/robot_description` | `json` | Foxglove's well-known schemas for its 3D panel ([`crate::foxglove`]; every [`FOXGLOVE_EVERY_DECIMATED`] · `decimation`-th cycle) |
//!
//! The hand URDF is also an attachment (`hand.urdf`). The metadata record `ffd` holds the daemon's configuration, the hand URDF, the revision
//! of the built-in joint PID gains (`joint_pid_revision`; absent in older files: revision 1)
//! and that of the force estimate (`estimator_revision`; absent: revision 1, the pads read at
//! their origin), so that `ffd replay` builds the same controller. The raw channels are what replay uses;
//! the JSON ones are for people (Foxglove opens them).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use ffctl::{GraspTarget, MAX_MARGIN_ROWS, MarginRows, Request};
use ffipc::{BusCommand, BusFeedback, Frame, HandState};
use ffkin::FingerJoints;
use ffkin::Vec3;

/// The Foxglove channels get every this many of the JSON channels' ticks.
pub const FOXGLOVE_EVERY_DECIMATED: u64 = 4;

/// The metadata key naming the revision of the built-in joint PID gains
/// ([`ffctl::Gains::JOINT_PID_REVISION`]) a recording ran under.
pub const JOINT_PID_REVISION_KEY: &str = "joint_pid_revision";

/// The metadata key naming the revision of the force estimate
/// ([`ffctl::ControllerConfig::ESTIMATOR_REVISION`]) a recording ran under.
pub const ESTIMATOR_REVISION_KEY: &str = "estimator_revision";

/// One tick as the RT thread hands it over.
#[derive(Clone, Copy, Debug)]
pub struct TickRecord {
    /// The feedback the tick ran on (as received; on a silent bus the last one received).
    pub feedback: BusFeedback,
    /// The command it produced.
    pub command: BusCommand,
    /// The state published.
    pub state: HandState,
    /// Gravity of the tick's inputs, m/s².
    pub gravity: [f64; 3],
    /// Request applied at this tick (`Request::None` mostly), by index into the request ring
    /// order: the request itself travels in [`RequestRecord`].
    pub has_request: bool,
    /// How the tick ran: after a restart, on a silent bus.
    pub flags: TickFlags,
    /// Wall time, ns since the Unix epoch.
    pub wall_ns: u64,
    /// The RT cycle of this tick, from 0 (orders ticks against [`StateSnapshot`]s).
    pub cycle: u64,
}

/// The controller's state at a file boundary, from the RT thread: the state before the tick
/// numbered `before_cycle`, and the start-up state a bus restart returns to. A file starts
/// with it, so that it replays on its own.
#[derive(Clone, Copy, Debug)]
pub struct StateSnapshot {
    /// The RT cycle (from 0) of the tick this state precedes.
    pub before_cycle: u64,
    /// The command sequence of the tick before it (the daemon numbers commands from 1).
    pub command_sequence: u64,
    /// The state a restarted bus session returns to.
    pub initial: ffctl::ControllerState,
    /// The state before that tick.
    pub current: ffctl::ControllerState,
}

/// Bytes of a [`StateSnapshot`] on `/ffd/state`: `u64 before_cycle, u64 command_sequence,
/// u32 n, n bytes of the initial state, u32 m, m bytes of the current state` (each
/// [`ffctl::encode_state`], versioned).
pub fn encode_snapshot(s: &StateSnapshot) -> Vec<u8> {
    let mut out = Vec::with_capacity(40_000);
    out.extend_from_slice(&s.before_cycle.to_le_bytes());
    out.extend_from_slice(&s.command_sequence.to_le_bytes());
    for state in [&s.initial, &s.current] {
        let mut bytes = Vec::new();
        ffctl::encode_state(state, &mut bytes);
        out.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
        out.extend_from_slice(&bytes);
    }
    out
}

/// The inverse of [`encode_snapshot`].
pub fn decode_snapshot(bytes: &[u8]) -> Result<StateSnapshot, String> {
    let mut r = Reader(bytes);
    let before_cycle = r.u64()?;
    let command_sequence = r.u64()?;
    let mut states = [ffctl::ControllerState::default(); 2];
    for state in states.iter_mut() {
        let n = r.u32()? as usize;
        if r.0.len() < n {
            return Err("state record too short".into());
        }
        let (head, rest) = r.0.split_at(n);
        *state = ffctl::decode_state(head).map_err(|e| e.to_string())?;
        r.0 = rest;
    }
    if !r.0.is_empty() {
        return Err("state record has trailing bytes".into());
    }
    Ok(StateSnapshot {
        before_cycle,
        command_sequence,
        initial: states[0],
        current: states[1],
    })
}

/// A request applied at a tick (rare, large: a grasp target).
#[derive(Clone, Copy, Debug)]
pub struct RequestRecord {
    /// The feedback sequence of the tick.
    pub sequence: u64,
    /// The request.
    pub request: Request,
}

const KIND_NONE: u32 = 0;
const KIND_GRASP: u32 = 1;
const KIND_UPDATE: u32 = 2;
const KIND_RELEASE: u32 = 3;
const KIND_ABORT: u32 = 4;
const KIND_RESET: u32 = 5;
/// Flag bit of [`encode_inputs`]: the controller restarted before this tick.
const FLAG_RESTART: u32 = 1;
/// Flag bit of [`encode_inputs`]: the tick ran on a silent bus (no frame within the bus
/// timeout by the daemon's clock; the feedback is the last one received).
const FLAG_BUS_SILENT: u32 = 2;
/// Grasp flag bit of [`encode_inputs`]: the plan's contact joints follow the polyhedra.
const GRASP_CONTACT_JOINTS: u32 = 1;

/// How a tick ran, besides its feedback and request.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TickFlags {
    /// The controller was reset to its initial state before this tick (a new bus session).
    pub restarted: bool,
    /// The bus was silent ([`ffctl::Inputs::bus_silent`]).
    pub bus_silent: bool,
}

impl TickFlags {
    fn bits(self) -> u32 {
        (if self.restarted { FLAG_RESTART } else { 0 })
            | if self.bus_silent { FLAG_BUS_SILENT } else { 0 }
    }
}

fn put_f64s(out: &mut Vec<u8>, v: &[f64]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn put_vecs(out: &mut Vec<u8>, v: &[Vec3]) {
    for x in v {
        put_f64s(out, x.as_slice());
    }
}

/// Bytes of one tick's inputs: `u64 sequence, f64[3] gravity, u32 kind, u32 flags` (bit 0 the
/// controller restarted, bit 1 the bus was silent), then the
/// request's payload (little endian): GRASP `u32 plan_id, u32 grasp flags, f64[2] q_s,
/// f64[4][3] contacts, normals, forces, then per contact u64 rows, f64[62][3] a, f64[62] b`,
/// then with grasp flag bit 0 the plan's contact joints `f64[4][5]` (q1..q5 per finger; a
/// recording made before them has flags 0 and none); UPDATE `f64[4][3]` forces.
pub fn encode_inputs(
    sequence: u64,
    gravity: &[f64; 3],
    request: &Request,
    flags: TickFlags,
) -> Vec<u8> {
    let mut out = Vec::with_capacity(40);
    out.extend_from_slice(&sequence.to_le_bytes());
    put_f64s(&mut out, gravity);
    let kind = match request {
        Request::None => KIND_NONE,
        Request::Grasp(_) => KIND_GRASP,
        Request::UpdateForces(_) => KIND_UPDATE,
        Request::Release => KIND_RELEASE,
        Request::Abort => KIND_ABORT,
        Request::ResetFault => KIND_RESET,
    };
    out.extend_from_slice(&kind.to_le_bytes());
    out.extend_from_slice(&flags.bits().to_le_bytes());
    match request {
        Request::Grasp(t) => {
            out.extend_from_slice(&t.plan_id.to_le_bytes());
            let grasp_flags = if t.contact_joints.is_some() {
                GRASP_CONTACT_JOINTS
            } else {
                0
            };
            out.extend_from_slice(&grasp_flags.to_le_bytes());
            put_f64s(&mut out, &t.q_s_mm);
            put_vecs(&mut out, &t.contacts_hand);
            put_vecs(&mut out, &t.normals_hand);
            put_vecs(&mut out, &t.forces_hand);
            for p in &t.polyhedra {
                out.extend_from_slice(&(p.len as u64).to_le_bytes());
                put_vecs(&mut out, &p.a);
                put_f64s(&mut out, &p.b);
            }
            for q in t.contact_joints.iter().flatten() {
                put_f64s(&mut out, &[q.q1, q.q2, q.q3, q.q4, q.q5]);
            }
        }
        Request::UpdateForces(f) => put_vecs(&mut out, f),
        _ => {}
    }
    out
}

struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], String> {
        if self.0.len() < N {
            return Err("inputs record too short".into());
        }
        let (a, b) = self.0.split_at(N);
        self.0 = b;
        Ok(a.try_into().unwrap_or([0; N]))
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.take()?))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take()?))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(self.take()?))
    }
    fn vec3(&mut self) -> Result<Vec3, String> {
        Ok(Vec3::new(self.f64()?, self.f64()?, self.f64()?))
    }
    fn vecs<const N: usize>(&mut self) -> Result<[Vec3; N], String> {
        let mut v = [Vec3::zeros(); N];
        for x in v.iter_mut() {
            *x = self.vec3()?;
        }
        Ok(v)
    }
}

/// One tick's decoded inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecodedInputs {
    /// Feedback sequence of the tick.
    pub sequence: u64,
    /// Gravity, m/s².
    pub gravity: [f64; 3],
    /// The request.
    pub request: Request,
    /// How the tick ran.
    pub flags: TickFlags,
}

/// The inverse of [`encode_inputs`].
pub fn decode_inputs(bytes: &[u8]) -> Result<DecodedInputs, String> {
    let mut r = Reader(bytes);
    let sequence = r.u64()?;
    let gravity = [r.f64()?, r.f64()?, r.f64()?];
    let kind = r.u32()?;
    let flags = r.u32()?;
    if flags & !(FLAG_RESTART | FLAG_BUS_SILENT) != 0 {
        return Err(format!("unknown flags {flags:#x} in an inputs record"));
    }
    let request = match kind {
        KIND_NONE => Request::None,
        KIND_GRASP => {
            let plan_id = r.u32()?;
            let grasp_flags = r.u32()?;
            if grasp_flags & !GRASP_CONTACT_JOINTS != 0 {
                return Err(format!(
                    "unknown grasp flags {grasp_flags:#x} in an inputs record"
                ));
            }
            let q_s = [r.f64()?, r.f64()?];
            let contacts_hand = r.vecs::<4>()?;
            let normals_hand = r.vecs::<4>()?;
            let forces_hand = r.vecs::<4>()?;
            let mut polyhedra = [MarginRows::NONE; 4];
            for p in polyhedra.iter_mut() {
                p.len = (r.u64()? as usize).min(MAX_MARGIN_ROWS);
                p.a = r.vecs::<MAX_MARGIN_ROWS>()?;
                for b in p.b.iter_mut() {
                    *b = r.f64()?;
                }
            }
            let contact_joints = if grasp_flags & GRASP_CONTACT_JOINTS != 0 {
                let mut q = [FingerJoints::default(); 4];
                for qi in q.iter_mut() {
                    *qi = FingerJoints {
                        q1: r.f64()?,
                        q2: r.f64()?,
                        q3: r.f64()?,
                        q4: r.f64()?,
                        q5: r.f64()?,
                    };
                }
                Some(q)
            } else {
                None
            };
            Request::Grasp(GraspTarget {
                plan_id,
                q_s_mm: q_s,
                contacts_hand,
                normals_hand,
                forces_hand,
                polyhedra,
                contact_joints,
            })
        }
        KIND_UPDATE => Request::UpdateForces(r.vecs::<4>()?),
        KIND_RELEASE => Request::Release,
        KIND_ABORT => Request::Abort,
        KIND_RESET => Request::ResetFault,
        k => return Err(format!("unknown request kind {k} in an inputs record")),
    };
    if !r.0.is_empty() {
        return Err("inputs record has trailing bytes".into());
    }
    Ok(DecodedInputs {
        sequence,
        gravity,
        request,
        flags: TickFlags {
            restarted: flags & FLAG_RESTART != 0,
            bus_silent: flags & FLAG_BUS_SILENT != 0,
        },
    })
}

/// Channel ids of an open recording.
struct Channels {
    feedback: u16,
    command: u16,
    inputs: u16,
    joints: u16,
    forces: u16,
    margins: u16,
    phase: u16,
    plan: u16,
    state: u16,
    /// The channels of [`crate::foxglove::CHANNELS`], in order.
    foxglove: Vec<u16>,
}

/// An MCAP recording being written.
pub struct Recording {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    ch: Channels,
    seq: u32,
    decimation: u32,
    ticks: u64,
    last_phase: Option<(u32, u32)>,
    /// Ticks written.
    pub written: u64,
}

/// Why a recording cannot be created or written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file cannot be created.
    #[error("recording {}: cannot create: {source}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Writing the MCAP failed (a full disk, an I/O error).
    #[error("recording {}: {}", path.display(), with_causes(source))]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: mcap::McapError,
    },
}

/// An error and what caused it, "a: b: c" (mcap's own text hides "No space left on device").
fn with_causes(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

fn schema(
    w: &mut mcap::Writer<BufWriter<File>>,
    name: &str,
    props: serde_json::Value,
) -> Result<u16, mcap::McapError> {
    let s = serde_json::json!({"type": "object", "title": name, "properties": props});
    w.add_schema(name, "jsonschema", s.to_string().as_bytes())
}

fn array(items: &str) -> serde_json::Value {
    serde_json::json!({"type": "array", "items": {"type": items}})
}

/// How a file is written.
#[derive(Clone, Copy, Debug)]
pub struct FileFormat {
    /// MCAP chunk size, bytes (uncompressed).
    pub chunk_bytes: u64,
    /// The JSON channels get every N-th tick.
    pub decimation: u32,
    /// zstd level of the chunks (1..=19).
    pub zstd_level: u32,
}

impl Recording {
    /// Creates `path` and writes the header, schemas, channels and the metadata.
    pub fn create(
        path: &Path,
        format: &FileFormat,
        config_text: &str,
        hand_urdf: &str,
    ) -> Result<Self, RecordError> {
        let FileFormat {
            chunk_bytes,
            decimation,
            zstd_level,
        } = *format;
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let opts = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(zstd_level)
            .chunk_size(Some(chunk_bytes))
            .profile("")
            .library(concat!("ffd ", env!("CARGO_PKG_VERSION")));
        let mcap_err = |source| RecordError::Write {
            path: path.to_path_buf(),
            source,
        };
        let mut w = opts.create(BufWriter::new(file)).map_err(mcap_err)?;
        let none = BTreeMap::new();
        let raw_fb = w
            .add_schema("ffhand.BusFeedback", "", b"")
            .map_err(mcap_err)?;
        let raw_cmd = w
            .add_schema("ffhand.BusCommand", "", b"")
            .map_err(mcap_err)?;
        let raw_in = w
            .add_schema("ffhand.TickInputs", "", b"")
            .map_err(mcap_err)?;
        let raw_state = w
            .add_schema("ffhand.ControllerSnapshot", "", b"")
            .map_err(mcap_err)?;
        let j = schema(&mut w, "ffhand.JointStates", serde_json::json!({"stamp_ns": {"type": "integer"}, "position": array("number"), "effort": array("number")})).map_err(mcap_err)?;
        let f = schema(&mut w, "ffhand.Forces", serde_json::json!({"stamp_ns": {"type": "integer"}, "fingers": {"type": "array", "items": {"type": "object", "properties": {"estimate": array("number"), "lower": array("number"), "upper": array("number"), "reference": array("number")}}}})).map_err(mcap_err)?;
        let m = schema(&mut w, "ffhand.Margins", serde_json::json!({"stamp_ns": {"type": "integer"}, "margin": {"type": "array", "items": {"type": ["number", "null"]}}, "margin_min": {"type": ["number", "null"]}, "xi": {"type": "number"}})).map_err(mcap_err)?;
        let p = schema(&mut w, "ffhand.Phase", serde_json::json!({"stamp_ns": {"type": "integer"}, "phase": {"type": "string"}, "reason": {"type": "string"}, "plan_id": {"type": "integer"}})).map_err(mcap_err)?;
        let pl = schema(&mut w, "ffhand.Plan", serde_json::json!({"plan_id": {"type": "integer"}, "object": {"type": "string"}, "d_min": {"type": "number"}, "xi": {"type": "number"}, "xi_eq": {"type": "number"}})).map_err(mcap_err)?;
        let mut ch = Channels {
            feedback: w
                .add_channel(raw_fb, "/bus/feedback", "ffhand-wire-v1", &none)
                .map_err(mcap_err)?,
            command: w
                .add_channel(raw_cmd, "/bus/command", "ffhand-wire-v1", &none)
                .map_err(mcap_err)?,
            inputs: w
                .add_channel(raw_in, "/ffd/inputs", "ffhand-inputs-v1", &none)
                .map_err(mcap_err)?,
            joints: w
                .add_channel(j, "/hand/joint_states", "json", &none)
                .map_err(mcap_err)?,
            forces: w
                .add_channel(f, "/hand/forces", "json", &none)
                .map_err(mcap_err)?,
            margins: w
                .add_channel(m, "/hand/margins", "json", &none)
                .map_err(mcap_err)?,
            phase: w
                .add_channel(p, "/hand/phase", "json", &none)
                .map_err(mcap_err)?,
            plan: w
                .add_channel(pl, "/hand/plan", "json", &none)
                .map_err(mcap_err)?,
            state: w
                .add_channel(raw_state, "/ffd/state", "ffhand-state-v1", &none)
                .map_err(mcap_err)?,
            foxglove: Vec::new(),
        };
        let mut foxglove = Vec::with_capacity(crate::foxglove::CHANNELS.len());
        for c in &crate::foxglove::CHANNELS {
            let schema = w
                .add_schema(c.schema_name, "jsonschema", c.schema.as_bytes())
                .map_err(mcap_err)?;
            foxglove.push(
                w.add_channel(schema, c.topic, "json", &none)
                    .map_err(mcap_err)?,
            );
        }
        ch.foxglove = foxglove;
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: "hand.urdf".into(),
            media_type: "application/xml".into(),
            data: std::borrow::Cow::Borrowed(hand_urdf.as_bytes()),
        })
        .map_err(mcap_err)?;
        let mut meta = BTreeMap::new();
        meta.insert("config".to_string(), config_text.to_string());
        meta.insert("hand_urdf".to_string(), hand_urdf.to_string());
        meta.insert("wire_version".to_string(), ffipc::WIRE_VERSION.to_string());
        meta.insert(
            JOINT_PID_REVISION_KEY.to_string(),
            ffctl::Gains::JOINT_PID_REVISION.to_string(),
        );
        meta.insert(
            ESTIMATOR_REVISION_KEY.to_string(),
            ffctl::ControllerConfig::ESTIMATOR_REVISION.to_string(),
        );
        w.write_metadata(&mcap::records::Metadata {
            name: "ffd".into(),
            metadata: meta,
        })
        .map_err(mcap_err)?;
        Ok(Self {
            path: path.to_path_buf(),
            writer: w,
            ch,
            seq: 0,
            decimation,
            ticks: 0,
            last_phase: None,
            written: 0,
        })
    }

    fn write_error(&self, source: mcap::McapError) -> RecordError {
        RecordError::Write {
            path: self.path.clone(),
            source,
        }
    }

    fn put(&mut self, channel: u16, time: u64, data: &[u8]) -> Result<(), RecordError> {
        self.seq = self.seq.wrapping_add(1);
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: self.seq,
                    log_time: time,
                    publish_time: time,
                },
                data,
            )
            .map_err(|e| self.write_error(e))
    }

    /// Whether the Foxglove channels get the next tick: every
    /// [`FOXGLOVE_EVERY_DECIMATED`]-th of the JSON channels' ticks (25 Hz at 1 kHz and
    /// `decimation = 10`: enough for a 3D view, and a quarter of the bytes and of the
    /// recorder's time that every decimated tick would cost).
    pub fn next_is_foxglove(&self) -> bool {
        self.ticks % (u64::from(self.decimation) * FOXGLOVE_EVERY_DECIMATED) == 0
    }

    /// Writes Foxglove messages ([`crate::foxglove::Scene`]'s) at `time`.
    pub fn foxglove(
        &mut self,
        time: u64,
        messages: &[crate::foxglove::Message],
    ) -> Result<(), RecordError> {
        for m in messages {
            let channel = self.ch.foxglove[m.channel];
            self.put(channel, time, &m.data)?;
        }
        Ok(())
    }

    /// Writes one tick (and its request, if any).
    pub fn tick(&mut self, t: &TickRecord, request: Option<&Request>) -> Result<(), RecordError> {
        let time = t.wall_ns;
        self.put(self.ch.feedback, time, t.feedback.as_bytes())?;
        let inputs = encode_inputs(
            t.feedback.sequence,
            &t.gravity,
            request.unwrap_or(&Request::None),
            t.flags,
        );
        self.put(self.ch.inputs, time, &inputs)?;
        self.put(self.ch.command, time, t.command.as_bytes())?;
        let s = &t.state;
        let phase = (s.phase, s.reason);
        if self.last_phase != Some(phase) {
            self.last_phase = Some(phase);
            let msg = serde_json::json!({"stamp_ns": s.stamp_ns, "phase": ffipc::phase::name(s.phase), "reason": ffipc::reason::name(s.reason), "plan_id": s.plan_id});
            self.put(self.ch.phase, time, msg.to_string().as_bytes())?;
        }
        if self.ticks % u64::from(self.decimation) == 0 {
            let j = serde_json::json!({"stamp_ns": s.stamp_ns, "position": s.positions.to_vec(), "effort": s.efforts.to_vec()});
            self.put(self.ch.joints, time, j.to_string().as_bytes())?;
            let fingers: Vec<_> = (0..4)
                .map(|i| serde_json::json!({"estimate": s.force_mean_hand[i], "lower": s.force_lower_hand[i], "upper": s.force_upper_hand[i], "reference": s.force_ref_hand[i]}))
                .collect();
            let f = serde_json::json!({"stamp_ns": s.stamp_ns, "fingers": fingers});
            self.put(self.ch.forces, time, f.to_string().as_bytes())?;
            let finite = |v: f64| {
                if v.is_finite() {
                    serde_json::json!(v)
                } else {
                    serde_json::Value::Null
                }
            };
            let m = serde_json::json!({"stamp_ns": s.stamp_ns, "margin": s.margin.iter().map(|v| finite(*v)).collect::<Vec<_>>(), "margin_min": finite(s.margin_min), "xi": s.xi});
            self.put(self.ch.margins, time, m.to_string().as_bytes())?;
        }
        self.ticks += 1;
        self.written += 1;
        Ok(())
    }

    /// Writes the controller's state at the start of this file.
    pub fn snapshot(&mut self, wall_ns: u64, s: &StateSnapshot) -> Result<(), RecordError> {
        self.put(self.ch.state, wall_ns, &encode_snapshot(s))
    }

    /// Bytes written to the file so far (compressed chunks flushed; the open chunk not).
    pub fn bytes_on_disk(&self) -> u64 {
        std::fs::metadata(&self.path).map_or(0, |m| m.len())
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes a plan (from the control thread).
    pub fn plan(&mut self, wall_ns: u64, plan: &serde_json::Value) -> Result<(), RecordError> {
        self.put(self.ch.plan, wall_ns, plan.to_string().as_bytes())
    }

    /// Finishes the file (summary, end magic).
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.writer.finish().map_err(|e| self.write_error(e))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inputs_round_trip() {
        let mut target = GraspTarget {
            plan_id: 9,
            q_s_mm: [1.0, 2.0],
            contacts_hand: [Vec3::new(1.0, 2.0, 3.0); 4],
            normals_hand: [Vec3::z(); 4],
            forces_hand: [Vec3::new(-1.0, 0.5, 0.25); 4],
            polyhedra: [MarginRows::NONE; 4],
            contact_joints: None,
        };
        target.polyhedra[2].len = 3;
        target.polyhedra[2].a[1] = Vec3::x();
        target.polyhedra[2].b[1] = 42.0;
        let flags = |restarted, bus_silent| TickFlags {
            restarted,
            bus_silent,
        };
        for (r, flags) in [
            (Request::None, flags(false, false)),
            (Request::None, flags(false, true)),
            (Request::Grasp(target), flags(true, false)),
            (
                Request::Grasp(GraspTarget {
                    contact_joints: Some(
                        [FingerJoints {
                            q1: 1.0,
                            q2: -0.5,
                            q3: 0.25,
                            q4: 0.125,
                            q5: -20.0,
                        }; 4],
                    ),
                    ..target
                }),
                flags(false, false),
            ),
            (Request::UpdateForces([Vec3::y(); 4]), flags(false, false)),
            (Request::Release, flags(true, true)),
            (Request::Abort, flags(false, false)),
            (Request::ResetFault, flags(false, false)),
        ] {
            let bytes = encode_inputs(77, &[0.0, 9.81, -0.5], &r, flags);
            let d = decode_inputs(&bytes).unwrap();
            assert_eq!(
                d,
                DecodedInputs {
                    sequence: 77,
                    gravity: [0.0, 9.81, -0.5],
                    request: r,
                    flags
                }
            );
            assert!(decode_inputs(&bytes[..bytes.len() - 1]).is_err());
            let mut unknown = bytes.clone();
            unknown[36] |= 0x04; // an undefined flag bit
            assert!(decode_inputs(&unknown).unwrap_err().contains("flags"));
        }
    }
}
