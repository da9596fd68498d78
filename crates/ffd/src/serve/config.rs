//! The daemon's configuration (`config/ffd.toml`): every key has a default and a comment
//! there; unknown keys are refused with their name.

use std::path::PathBuf;

use serde::Deserialize;

/// Where an installed daemon keeps its configuration.
pub const ETC_CONFIG: &str = "/etc/ffhand/ffd.toml";
/// Where an installed daemon keeps a site's own parts (the `objects` default).
pub const ETC_OBJECTS: &str = "/etc/ffhand/objects";
/// Names the configuration file when `--config` is not given.
pub const CONFIG_ENV: &str = "FFHAND_CONFIG";
/// Names an object library searched before the `objects` key's.
pub const OBJECTS_ENV: &str = "FFHAND_OBJECTS";

/// How `ffd serve` finds its files, as `--help` prints it.
pub const LOOKUP_ORDER: &str = "\
Where ffd serve finds its files (the first that applies):
  configuration   --config FILE; else $FFHAND_CONFIG; else /etc/ffhand/ffd.toml if it exists;
                  else the built-in defaults (config/ffd.toml as shipped, every key documented)
  a part by name  (PLAN door_mirror) $FFHAND_OBJECTS/<name>.toml; else <objects>/<name>.toml
                  (the `objects` key, default /etc/ffhand/objects); else the parts built into
                  the binary (door_mirror, bracket, cylinder, with their meshes)
  the hand        the `hand` key (a URDF file); \"\" (the default): the URDF built into the binary
Nothing is looked up relative to the working directory unless a key or flag says so.";

/// The configuration file to read: the flag, the environment, `/etc/ffhand`, or none (the
/// built-in defaults).
pub fn locate_config(flag: Option<&std::path::Path>) -> Option<PathBuf> {
    if let Some(p) = flag {
        return Some(p.to_path_buf());
    }
    if let Some(p) = std::env::var_os(CONFIG_ENV).filter(|p| !p.is_empty()) {
        return Some(PathBuf::from(p));
    }
    let etc = PathBuf::from(ETC_CONFIG);
    etc.is_file().then_some(etc)
}

/// The object libraries searched for a part's name, in order (the built-in parts come after).
pub fn object_libraries(objects_key: &std::path::Path) -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    if let Some(d) = std::env::var_os(OBJECTS_ENV).filter(|d| !d.is_empty()) {
        dirs.push(PathBuf::from(d));
    }
    if !objects_key.as_os_str().is_empty() {
        dirs.push(objects_key.to_path_buf());
    }
    dirs
}

/// A part by name (the libraries of [`object_libraries`], then the built-in parts) or by
/// file path.
pub fn resolve_object(
    spec: &str,
    objects_key: &std::path::Path,
) -> Result<ffgrasp::ObjectModel, ffgrasp::ObjectError> {
    ffgrasp::ObjectModel::resolve(spec, library_of(spec, objects_key).as_deref())
}

/// The content digest of the part [`resolve_object`] gives (`ffgrasp::ObjectModel::
/// content_digest`): the plan cache's key.
pub fn object_digest(
    spec: &str,
    objects_key: &std::path::Path,
) -> Result<[u8; 32], ffgrasp::ObjectError> {
    ffgrasp::ObjectModel::content_digest(spec, library_of(spec, objects_key).as_deref())
}

/// The first library of [`object_libraries`] that has `<spec>.toml`.
fn library_of(spec: &str, objects_key: &std::path::Path) -> Option<PathBuf> {
    object_libraries(objects_key)
        .into_iter()
        .find(|d| d.join(format!("{spec}.toml")).is_file())
}

/// `[bus]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BusConfig {
    /// Nominal bus period, s.
    pub period_s: f64,
    /// No feedback frame for this long (wall clock) is a stale bus: the controller goes to
    /// its safe state.
    pub timeout_s: f64,
    /// A command later than this after its feedback is a deadline miss, s (real-time buses;
    /// a lockstep bus waits and has no deadline).
    pub deadline_s: f64,
}

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            period_s: 0.001,
            // A general-purpose host deschedules a process for tens of milliseconds now and
            // then (a shared 2-vCPU VM: up to ~40 ms, see BENCHMARKS.md); 20 ms needs an RT
            // host.
            timeout_s: 0.1,
            deadline_s: 0.0005,
        }
    }
}

/// Who may send ABORT.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AbortFrom {
    /// Any client: ABORT is the emergency stop.
    #[default]
    Anyone,
    /// Only the lease holder.
    Holder,
}

/// What the safe state does.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SafeStateName {
    /// Hold the joints with bounded torques.
    #[default]
    Hold,
    /// Back the fingertips off the part.
    Open,
}

/// Which starts PLAN plans from (`ffgrasp::StartChoice`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum StartName {
    /// The part's hand-written `[initial]` grasp (the paper's); synthesised without one.
    Initial,
    /// The synthesis from the part's surface, also where `[initial]` exists.
    Synthesised,
    /// Both, the higher margin kept.
    #[default]
    Best,
}

impl From<StartName> for ffgrasp::StartChoice {
    fn from(s: StartName) -> Self {
        match s {
            StartName::Initial => ffgrasp::StartChoice::Initial,
            StartName::Synthesised => ffgrasp::StartChoice::Synthesised,
            StartName::Best => ffgrasp::StartChoice::Best,
        }
    }
}

/// `[controller]`: the ffctl settings a site tunes (the rest keep ffctl's defaults).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    /// Safe state: "hold" or "open".
    pub safe_state: SafeStateName,
    /// Joint friction interval of eq. (48), upper bounds for q2..q5 (N·mm, N).
    pub friction_pos: [f64; 4],
    /// Its lower-bound magnitudes.
    pub friction_neg: [f64; 4],
    /// Bus stamps further apart than this are stale, s.
    pub stale_timeout_s: f64,
    /// Timeouts of Preshape, Approach, Squeeze, Release, s.
    pub phase_timeout_s: PhaseTimeoutsToml,
    /// Effort bound of the safe state, fraction of each joint's limit.
    pub safe_effort_fraction: f64,
    /// K_fp, K_fi of eq. (50).
    pub force_gains: ForceGainsToml,
    /// The pads' normal stiffness over their face, N/mm: where a tilted pad bears (0: at
    /// the pad frame's origin).
    pub pad_stiffness_n_per_mm: f64,
}

/// `phase_timeout_s`: a table by phase, or an array in the order preshape, approach, squeeze,
/// release (the form of configurations recorded before the table; replay still reads them).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(
    untagged,
    expecting = "a table { preshape, approach, squeeze, release } in seconds, or an array of the four"
)]
pub enum PhaseTimeoutsToml {
    /// `{ preshape = 5.0, approach = 5.0, squeeze = 3.0, release = 5.0 }`.
    Named {
        preshape: f64,
        approach: f64,
        squeeze: f64,
        release: f64,
    },
    /// `[5.0, 5.0, 3.0, 5.0]`.
    InOrder([f64; 4]),
}

impl PhaseTimeoutsToml {
    fn timeouts(self) -> ffctl::PhaseTimeouts {
        match self {
            Self::Named {
                preshape,
                approach,
                squeeze,
                release,
            } => ffctl::PhaseTimeouts {
                preshape_s: preshape,
                approach_s: approach,
                squeeze_s: squeeze,
                release_s: release,
            },
            Self::InOrder(t) => ffctl::PhaseTimeouts::from_array(t),
        }
    }
}

/// `force_gains`: K_fp and K_fi of eq. (50) by name, or the array `[K_fp, K_fi]` of
/// configurations recorded before the names.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(
    untagged,
    expecting = "a table { kfp_mm_per_n, kfi_mm_per_n_s }, or an array [K_fp, K_fi]"
)]
pub enum ForceGainsToml {
    /// `{ kfp_mm_per_n = 0.02, kfi_mm_per_n_s = 3.0 }`.
    Named {
        /// K_fp: fingertip offset per newton of force error, mm/N.
        kfp_mm_per_n: f64,
        /// K_fi: mm/(N·s).
        kfi_mm_per_n_s: f64,
    },
    /// `[K_fp, K_fi]`.
    InOrder([f64; 2]),
}

impl ForceGainsToml {
    /// (K_fp mm/N, K_fi mm/(N·s)).
    fn kfp_kfi(self) -> (f64, f64) {
        match self {
            Self::Named {
                kfp_mm_per_n,
                kfi_mm_per_n_s,
            } => (kfp_mm_per_n, kfi_mm_per_n_s),
            Self::InOrder([kfp, kfi]) => (kfp, kfi),
        }
    }
}

impl Default for ControllerSection {
    fn default() -> Self {
        let c = ffctl::ControllerConfig::default();
        Self {
            safe_state: SafeStateName::Hold,
            friction_pos: c.friction_pos.into(),
            friction_neg: c.friction_neg.into(),
            stale_timeout_s: 0.1,
            phase_timeout_s: PhaseTimeoutsToml::Named {
                preshape: c.phase_timeouts.preshape_s,
                approach: c.phase_timeouts.approach_s,
                squeeze: c.phase_timeouts.squeeze_s,
                release: c.phase_timeouts.release_s,
            },
            safe_effort_fraction: c.safe_effort_fraction,
            force_gains: ForceGainsToml::Named {
                kfp_mm_per_n: c.gains.kfp,
                kfi_mm_per_n_s: c.gains.kfi,
            },
            pad_stiffness_n_per_mm: c.pad_stiffness_n_per_mm,
        }
    }
}

/// `[planner]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSection {
    /// While a grasp is held, the force LP is re-solved for the current gravity this often, Hz.
    pub replan_hz: f64,
    /// A gravity direction change below this does not re-solve, degrees.
    pub replan_min_angle_deg: f64,
    /// PLAN puts a pad only where the part's surface lies under its whole face within this
    /// distance of the contact's tangent plane, mm (`ffgrasp::pad_fit`); 0: the paper's point
    /// contacts, any sample the pad can face.
    pub pad_flatness_mm: f64,
    /// With the pad-fit check on: the part's surface under the pad's face turns away (convex)
    /// from the contact normal by at most this, degrees (`ffgrasp::pad_fit`; a tube too
    /// narrow for a flat pad is refused); 90: not checked. In (0, 90]
    /// ([`PlannerSection::pad_max_turn_ok`]).
    pub pad_max_turn_deg: f64,
    /// PLAN maximises the robust margin: d_min less what the controller's estimate cannot
    /// know (eq. 48's friction interval of `[controller]`, the effort noise, where on the pad
    /// the force acts; `ffgrasp::uncertainty`); false: the paper's d_min.
    pub robust_margin: bool,
    /// How far from the point the estimate assumes a pad's force may act, along each face
    /// axis, mm (the robust margin's bearing term; 0: none).
    pub bearing_uncertainty_mm: f64,
    /// Which starts PLAN plans from: "initial", "synthesised" or "best" (both, the higher
    /// margin kept).
    pub start: StartName,
    /// PLAN refuses a contact set where a finger's link (the URDF's collision shapes) meets
    /// the part's mesh on the approach from its stand-off (`ffgrasp::approach`); false: the
    /// contacts only.
    pub approach_check: bool,
    /// A grasp database `ffd plan-catalogue --db` wrote, served at start-up: a PLAN of a part
    /// it holds (same content, no pose) is a lookup; refused when planned with another hand,
    /// settings or version. "": none.
    pub database: PathBuf,
}

impl PlannerSection {
    /// Whether `deg` is a turn bound the pad-fit check takes: in (0, 90] degrees.
    pub fn pad_max_turn_ok(deg: f64) -> bool {
        deg > 0.0 && deg <= 90.0
    }

    /// The pad-fit check PLAN runs.
    pub fn pad_fit(&self) -> Option<ffgrasp::PadFitSettings> {
        ffgrasp::PadFitSettings::with_flatness(self.pad_flatness_mm).map(|s| {
            ffgrasp::PadFitSettings {
                max_turn_deg: self.pad_max_turn_deg,
                ..s
            }
        })
    }

    /// The estimate the robust margin is measured against: the joint-friction interval of
    /// `controller` (eq. 48's half-widths), `bearing_uncertainty_mm`, the rest
    /// `ffgrasp::EstimatorModel`'s defaults. `None` when `robust_margin` is off.
    pub fn estimator(&self, controller: &ControllerSection) -> Option<ffgrasp::EstimatorModel> {
        self.robust_margin.then(|| {
            let half = |k: usize| 0.5 * (controller.friction_pos[k] + controller.friction_neg[k]);
            ffgrasp::EstimatorModel {
                friction_half_width: ffkin::Vec4::new(half(0), half(1), half(2), half(3)),
                bearing_uncertainty_mm: self.bearing_uncertainty_mm,
                ..ffgrasp::EstimatorModel::default()
            }
        })
    }

    /// The planner's settings for PLAN (and `ffd plan`, `ffd plan-catalogue` with their
    /// defaults): the paper's search with this section's extensions.
    pub fn planner_settings(&self, controller: &ControllerSection) -> ffgrasp::PlannerSettings {
        ffgrasp::PlannerSettings {
            pad_fit: self.pad_fit(),
            estimator: self.estimator(controller),
            start: self.start.into(),
            approach: self.approach_check.then(|| ffgrasp::ApproachSettings {
                // The stand-off the controller backs off to (not configurable in [controller]).
                standoff_mm: ffctl::ControllerConfig::default().standoff_mm,
                ..ffgrasp::ApproachSettings::default()
            }),
            ..ffgrasp::PlannerSettings::default()
        }
    }
}

impl Default for PlannerSection {
    fn default() -> Self {
        Self {
            replan_hz: 50.0,
            replan_min_angle_deg: 0.2,
            pad_flatness_mm: 3.0,
            pad_max_turn_deg: ffgrasp::PadFitSettings::default().max_turn_deg,
            robust_margin: true,
            bearing_uncertainty_mm: 2.0,
            start: StartName::Best,
            approach_check: true,
            database: PathBuf::new(),
        }
    }
}

/// `[recording]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordingSection {
    /// MCAP file to write; "" = no recording. `{time}` is replaced by the start time.
    pub path: PathBuf,
    /// The JSON joint-state/force channels get every N-th cycle (the raw frames get all).
    pub decimation: u32,
    /// Records the RT thread may queue for the recorder; a full queue drops and counts.
    pub queue_capacity: usize,
    /// MCAP chunk size, bytes.
    pub chunk_bytes: u64,
    /// zstd level of the chunks, 1..=19 (9: a tenth smaller than 3, a few % of a core).
    pub zstd_level: u32,
    /// A file reaching this size is finished and the next begun (each replays on its own);
    /// 0 = one file, unbounded.
    pub max_file_mb: u64,
    /// Files of one run kept, the oldest removed beyond; 0 = all.
    pub keep_files: usize,
    /// Below this much free space in the recording's directory the recorder stops (the loop
    /// runs on), MB.
    pub min_free_mb: u64,
}

impl Default for RecordingSection {
    fn default() -> Self {
        Self {
            path: PathBuf::new(),
            decimation: 10,
            queue_capacity: 65536,
            chunk_bytes: 256 * 1024,
            zstd_level: 9,
            max_file_mb: 0,
            keep_files: 0,
            min_free_mb: 256,
        }
    }
}

/// `[rt]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RtSection {
    /// SCHED_FIFO priority of the RT thread (1..=99); 0 = the normal scheduler.
    pub priority: i32,
    /// CPU the RT thread is pinned to; -1 = any.
    pub cpu: i32,
    /// Lock the daemon's memory (mlockall) so that the RT thread never page-faults.
    pub mlockall: bool,
}

impl Default for RtSection {
    fn default() -> Self {
        Self {
            priority: 0,
            cpu: -1,
            mlockall: false,
        }
    }
}

/// `[ipc]`: how many clients the state and control services serve ([`ffipc::Limits`]).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IpcSection {
    /// Clients at once (each: a control connection, a state subscription, a notifier).
    pub max_clients: usize,
    /// Requests one client may have unanswered.
    pub requests_in_flight: usize,
}

impl Default for IpcSection {
    fn default() -> Self {
        let l = ffipc::Limits::default();
        Self {
            max_clients: l.clients,
            requests_in_flight: l.requests_in_flight,
        }
    }
}

impl IpcSection {
    /// The limits the daemon creates its services with.
    pub fn limits(&self) -> ffipc::Limits {
        ffipc::Limits {
            clients: self.max_clients,
            requests_in_flight: self.requests_in_flight,
        }
    }
}

/// `[foxglove]`: the live 3D view over Foxglove's WebSocket protocol (docs/foxglove.md).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FoxgloveSection {
    /// Address to serve on, as `127.0.0.1:8765`; "" = no live view (the default). Port 0
    /// takes any free port (the daemon says which on stderr).
    pub listen: String,
    /// Messages per second and channel sent to viewers (the RT thread hands over every
    /// `1 / (rate_hz · bus.period_s)`-th tick).
    pub rate_hz: f64,
    /// Messages a viewer may have queued; beyond, its messages are dropped and counted.
    pub viewer_queue: usize,
}

impl Default for FoxgloveSection {
    fn default() -> Self {
        Self {
            listen: String::new(),
            rate_hz: 25.0,
            viewer_queue: 64,
        }
    }
}

impl FoxgloveSection {
    /// The address to listen on, `None` when off.
    pub fn address(&self) -> Result<Option<std::net::SocketAddr>, String> {
        if self.listen.is_empty() {
            return Ok(None);
        }
        self.listen.parse().map(Some).map_err(|e| {
            format!(
                "foxglove.listen = {:?} is not an address like 127.0.0.1:8765: {e}",
                self.listen
            )
        })
    }
}

/// The daemon's configuration.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaemonConfig {
    /// iceoryx2 service prefix.
    pub prefix: String,
    /// Hand URDF; "" = the embedded `config/hand.urdf`.
    pub hand: PathBuf,
    /// Object library: `<objects>/<name>.toml`.
    pub objects: PathBuf,
    /// Gravity in Σh until a client sets the orientation, m/s² (the hand above the part).
    pub gravity_hand_mps2: [f64; 3],
    /// A lease whose holder sends nothing for this long expires, s.
    pub lease_timeout_s: f64,
    /// Who may ABORT: "anyone" (an emergency stop any client can press) or "holder" (only
    /// the lease holder). docs/security.md argues the default.
    pub abort_from: AbortFrom,
    /// `[bus]`.
    pub bus: BusConfig,
    /// `[controller]`.
    pub controller: ControllerSection,
    /// `[planner]`.
    pub planner: PlannerSection,
    /// `[recording]`.
    pub recording: RecordingSection,
    /// `[rt]`.
    pub rt: RtSection,
    /// `[ipc]`.
    pub ipc: IpcSection,
    /// `[foxglove]`.
    pub foxglove: FoxgloveSection,
}

impl Default for DaemonConfig {
    fn default() -> Self {
        Self {
            prefix: ffipc::DEFAULT_PREFIX.into(),
            hand: PathBuf::new(),
            objects: PathBuf::from(ETC_OBJECTS),
            gravity_hand_mps2: [0.0, 9.81, 0.0],
            lease_timeout_s: 30.0,
            abort_from: AbortFrom::Anyone,
            bus: BusConfig::default(),
            controller: ControllerSection::default(),
            planner: PlannerSection::default(),
            recording: RecordingSection::default(),
            rt: RtSection::default(),
            ipc: IpcSection::default(),
            foxglove: FoxgloveSection::default(),
        }
    }
}

impl DaemonConfig {
    /// Parses and checks a configuration text.
    pub fn parse(text: &str, name: &str) -> Result<Self, String> {
        let c: DaemonConfig = toml::from_str(text)
            .map_err(|e| format!("{name}: {}", e.to_string().replace('\n', " ")))?;
        c.check().map_err(|e| format!("{name}: {e}"))?;
        Ok(c)
    }

    /// Range checks, naming the key.
    pub fn check(&self) -> Result<(), String> {
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{key} = {v} must be positive"))
            }
        };
        positive("bus.period_s", self.bus.period_s)?;
        positive("bus.timeout_s", self.bus.timeout_s)?;
        positive("bus.deadline_s", self.bus.deadline_s)?;
        positive("lease_timeout_s", self.lease_timeout_s)?;
        positive("planner.replan_hz", self.planner.replan_hz)?;
        positive(
            "controller.stale_timeout_s",
            self.controller.stale_timeout_s,
        )?;
        // Combinations that cannot work.
        let (period, timeout) = (self.bus.period_s, self.bus.timeout_s);
        if timeout < 2.0 * period {
            return Err(format!(
                "bus.timeout_s = {timeout} must be at least two bus periods (bus.period_s = {period}): one late frame would put the hand in its safe state"
            ));
        }
        if timeout > 1.0 {
            return Err(format!(
                "bus.timeout_s = {timeout} must be at most 1 s: a silent bus would leave the hand unsupervised that long"
            ));
        }
        if self.controller.stale_timeout_s < 2.0 * period {
            return Err(format!(
                "controller.stale_timeout_s = {} must be at least two bus periods (bus.period_s = {period}): consecutive frames would read as stale",
                self.controller.stale_timeout_s
            ));
        }
        if self.bus.deadline_s >= period {
            return Err(format!(
                "bus.deadline_s = {} must be shorter than bus.period_s = {period}: a command after the next frame is always late",
                self.bus.deadline_s
            ));
        }
        if self.planner.replan_min_angle_deg.is_nan() || self.planner.replan_min_angle_deg < 0.0 {
            return Err("planner.replan_min_angle_deg must be ≥ 0".into());
        }
        if !(self.planner.pad_flatness_mm.is_finite() && self.planner.pad_flatness_mm >= 0.0) {
            return Err("planner.pad_flatness_mm must be ≥ 0 (0: no pad-fit check)".into());
        }
        let turn = self.planner.pad_max_turn_deg;
        if !PlannerSection::pad_max_turn_ok(turn) {
            return Err(format!(
                "planner.pad_max_turn_deg = {turn} must be in (0, 90] degrees (90: the surface's turn not checked)"
            ));
        }
        if !(self.planner.bearing_uncertainty_mm.is_finite()
            && self.planner.bearing_uncertainty_mm >= 0.0)
        {
            return Err(
                "planner.bearing_uncertainty_mm must be ≥ 0 (0: no bearing term in the robust margin)"
                    .into(),
            );
        }
        if self.recording.decimation == 0 {
            return Err("recording.decimation must be at least 1".into());
        }
        if self.recording.queue_capacity < 16 {
            return Err("recording.queue_capacity must be at least 16".into());
        }
        if !(1..=19).contains(&self.recording.zstd_level) {
            return Err(format!(
                "recording.zstd_level = {} is outside 1..=19",
                self.recording.zstd_level
            ));
        }
        if self.recording.max_file_mb > 0
            && self.recording.max_file_mb * 1_000_000 < 4 * self.recording.chunk_bytes
        {
            return Err(format!(
                "recording.max_file_mb = {} must hold at least four chunks (recording.chunk_bytes = {})",
                self.recording.max_file_mb, self.recording.chunk_bytes
            ));
        }
        self.foxglove.address()?;
        positive("foxglove.rate_hz", self.foxglove.rate_hz)?;
        if self.foxglove.rate_hz > 1.0 / self.bus.period_s {
            return Err(format!(
                "foxglove.rate_hz = {} is above the bus rate (bus.period_s = {})",
                self.foxglove.rate_hz, self.bus.period_s
            ));
        }
        if self.foxglove.viewer_queue == 0 {
            return Err("foxglove.viewer_queue must be at least 1".into());
        }
        if !(0..=99).contains(&self.rt.priority) {
            return Err(format!(
                "rt.priority = {} is outside 0..=99",
                self.rt.priority
            ));
        }
        if self.gravity_hand_mps2.iter().any(|g| !g.is_finite()) {
            return Err("gravity_hand_mps2 must be finite".into());
        }
        ffipc::ServiceNames::new(&self.prefix).map_err(|e| format!("prefix: {e}"))?;
        self.ipc.limits().validate()?;
        self.controller_config().map(|_| ())
    }

    /// The ffctl configuration.
    pub fn controller_config(&self) -> Result<ffctl::ControllerConfig, String> {
        let s = &self.controller;
        let mut c = ffctl::ControllerConfig {
            nominal_period_s: self.bus.period_s,
            stale_timeout_s: s.stale_timeout_s,
            // Lost frames count as stale after the same time as a stamp gap does.
            max_sequence_gap: ((s.stale_timeout_s / self.bus.period_s).ceil() as u64).max(2),
            phase_timeouts: s.phase_timeout_s.timeouts(),
            safe_effort_fraction: s.safe_effort_fraction,
            safe_state: match s.safe_state {
                SafeStateName::Hold => ffctl::SafeState::HoldPosition,
                SafeStateName::Open => ffctl::SafeState::Open,
            },
            friction_pos: s.friction_pos.into(),
            friction_neg: s.friction_neg.into(),
            pad_stiffness_n_per_mm: s.pad_stiffness_n_per_mm,
            ..ffctl::ControllerConfig::default()
        };
        (c.gains.kfp, c.gains.kfi) = s.force_gains.kfp_kfi();
        c.validate().map_err(|e| format!("controller: {e}"))?;
        Ok(c)
    }
}

#[cfg(test)]
mod fuzz {
    use super::*;
    use crate::fuzz_mutate as mutate;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(mutate::cases(300)))]

        /// A mutated `config/ffd.toml`: parsed, checked and turned into the controller's
        /// configuration, or refused with a message naming the file; never a panic.
        #[test]
        fn a_mutated_daemon_configuration_is_taken_or_refused_by_name(edits in mutate::edits()) {
            let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/ffd.toml");
            let text = std::fs::read(path).unwrap();
            let text = String::from_utf8_lossy(&mutate::apply(&text, &edits)).into_owned();
            match DaemonConfig::parse(&text, "fuzzed.toml") {
                Ok(c) => {
                    if let Err(e) = c.controller_config() {
                        prop_assert!(!e.is_empty());
                    }
                }
                Err(e) => prop_assert!(!e.is_empty()),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_ffd_toml_is_the_defaults() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/ffd.toml");
        let text = std::fs::read_to_string(path).unwrap();
        let shipped = DaemonConfig::parse(&text, "config/ffd.toml").unwrap();
        assert_eq!(shipped, DaemonConfig::default());
        // As shipped the daemon opens no port: the live view is asked for.
        assert_eq!(shipped.foxglove.address(), Ok(None));
    }

    #[test]
    fn the_pad_fit_check_is_on_as_shipped_and_off_at_zero() {
        let shipped = DaemonConfig::default().planner.pad_fit().unwrap();
        assert_eq!(shipped.flatness_mm, 3.0);
        assert_eq!(shipped.max_turn_deg, 30.0);
        assert_eq!(shipped.cells, ffgrasp::PadFitSettings::default().cells);
        let c = DaemonConfig::parse("[planner]\npad_max_turn_deg = 90", "t").unwrap();
        assert_eq!(c.planner.pad_fit().unwrap().max_turn_deg, 90.0);
        let c = DaemonConfig::parse("[planner]\npad_flatness_mm = 0", "t").unwrap();
        assert_eq!(c.planner.pad_fit(), None);
    }

    /// The robust margin's estimator model is the controller's: eq. (48)'s half-widths of
    /// `[controller]` friction_pos/neg and the planner's bearing uncertainty.
    #[test]
    fn the_robust_margin_measures_against_the_controllers_friction_interval() {
        let shipped = DaemonConfig::default();
        let model = shipped.planner.estimator(&shipped.controller).unwrap();
        assert_eq!(
            model.friction_half_width,
            ffkin::Vec4::new(5.0, 10.0, 5.0, 0.2)
        );
        assert_eq!(model.bearing_uncertainty_mm, 2.0);
        let settings = shipped.planner.planner_settings(&shipped.controller);
        assert_eq!(settings.estimator, Some(model));
        let c = DaemonConfig::parse(
            "[controller]\nfriction_pos = [1.0, 2.0, 3.0, 0.1]\nfriction_neg = [3.0, 2.0, 1.0, 0.3]\n[planner]\nbearing_uncertainty_mm = 0.5",
            "t",
        )
        .unwrap();
        let model = c.planner.estimator(&c.controller).unwrap();
        assert_eq!(
            model.friction_half_width,
            ffkin::Vec4::new(2.0, 2.0, 2.0, 0.2)
        );
        assert_eq!(model.bearing_uncertainty_mm, 0.5);
        let paper = DaemonConfig::parse("[planner]\nrobust_margin = false", "t").unwrap();
        assert_eq!(paper.planner.estimator(&paper.controller), None);
    }

    #[test]
    fn plan_keeps_the_best_start_as_shipped() {
        let shipped = DaemonConfig::default();
        let settings = shipped.planner.planner_settings(&shipped.controller);
        assert_eq!(settings.start, ffgrasp::StartChoice::Best);
        let c = DaemonConfig::parse("[planner]\nstart = \"initial\"", "t").unwrap();
        assert_eq!(
            c.planner.planner_settings(&c.controller).start,
            ffgrasp::StartChoice::Initial
        );
        let e = DaemonConfig::parse("[planner]\nstart = \"any\"", "t").unwrap_err();
        assert!(e.contains("start") || e.contains("variant"), "{e}");
    }

    #[test]
    fn a_live_view_is_an_address_at_no_more_than_the_bus_rate() {
        let c = DaemonConfig::parse("[foxglove]\nlisten = \"127.0.0.1:8765\"", "t").unwrap();
        assert_eq!(
            c.foxglove.address(),
            Ok(Some("127.0.0.1:8765".parse().unwrap()))
        );
        for (bad, key) in [
            ("listen = \"8765\"", "foxglove.listen"),
            ("rate_hz = 2000.0", "foxglove.rate_hz"),
            ("rate_hz = 0.0", "foxglove.rate_hz"),
            ("viewer_queue = 0", "foxglove.viewer_queue"),
        ] {
            let e = DaemonConfig::parse(&format!("[foxglove]\n{bad}"), "t").unwrap_err();
            assert!(e.contains(key), "{bad}: {e}");
        }
    }

    #[test]
    fn the_array_forms_of_recorded_configurations_mean_the_named_ones() {
        let named = "[controller]\nphase_timeout_s = { preshape = 1.0, approach = 2.0, squeeze = 3.0, release = 4.0 }\nforce_gains = { kfp_mm_per_n = 0.5, kfi_mm_per_n_s = 6.0 }";
        let in_order =
            "[controller]\nphase_timeout_s = [1.0, 2.0, 3.0, 4.0]\nforce_gains = [0.5, 6.0]";
        let [a, b] = [named, in_order].map(|t| {
            DaemonConfig::parse(t, "x.toml")
                .unwrap()
                .controller_config()
                .unwrap()
        });
        assert_eq!(a, b);
        assert_eq!(a.phase_timeouts.squeeze_s, 3.0);
        assert_eq!(a.phase_timeouts.release_s, 4.0);
        assert_eq!((a.gains.kfp, a.gains.kfi), (0.5, 6.0));
    }

    #[test]
    fn bad_keys_and_values_are_named() {
        for (text, needle) in [
            ("[bus]\ntimeout = 1", "timeout"),
            ("[bus]\ntimeout_s = -1", "bus.timeout_s"),
            ("[rt]\npriority = 120", "rt.priority"),
            ("[controller]\nsafe_state = \"explode\"", "safe_state"),
            ("[recording]\ndecimation = 0", "recording.decimation"),
            ("prefix = \"a//b\"", "prefix"),
            ("[ipc]\nmax_clients = 0", "ipc.max_clients"),
            ("[ipc]\nmax_clients = 5000", "ipc.max_clients"),
            ("[ipc]\nrequests_in_flight = 0", "ipc.requests_in_flight"),
            ("[controller]\nsafe_effort_fraction = 7.0", "controller"),
            ("[bus]\ntimeout_s = 0.0015", "bus.timeout_s"),
            ("[bus]\ntimeout_s = 5.0", "bus.timeout_s"),
            ("[bus]\nperiod_s = 0.08", "bus.timeout_s"),
            (
                "[controller]\nstale_timeout_s = 0.001",
                "controller.stale_timeout_s",
            ),
            ("[bus]\ndeadline_s = 0.002", "bus.deadline_s"),
            (
                "[controller]\nphase_timeout_s = { preshape = 1.0 }",
                "preshape, approach, squeeze, release",
            ),
            ("[controller]\nforce_gains = [1.0]", "kfp_mm_per_n"),
            (
                "[planner]\npad_flatness_mm = -1.0",
                "planner.pad_flatness_mm",
            ),
            (
                "[planner]\npad_flatness_mm = nan",
                "planner.pad_flatness_mm",
            ),
            (
                "[planner]\npad_max_turn_deg = 0",
                "planner.pad_max_turn_deg",
            ),
            (
                "[planner]\npad_max_turn_deg = 120",
                "planner.pad_max_turn_deg",
            ),
            (
                "[planner]\nbearing_uncertainty_mm = -2",
                "planner.bearing_uncertainty_mm",
            ),
        ] {
            let e = DaemonConfig::parse(text, "x.toml").unwrap_err();
            assert!(e.contains(needle), "{text}: {e}");
        }
    }
}
