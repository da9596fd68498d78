//! The simulator's command line (`ffsim`, and `ffd sim`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

use crate::config::{BusMode, PhysicsKind, SimConfig};
use crate::faults::Fault;
use crate::{Scenario, Simulator};

/// The ffhand servo-bus simulator: drives, joint friction, encoders, pad–object contact, the
/// object on its seat, the arm's scripted motion and fault injection, on
/// `<prefix>/bus/feedback` and `<prefix>/bus/command` (iceoryx2), with ground truth on
/// `<prefix>/sim/truth`.
///
/// Exit status: 0 after SIGINT/SIGTERM or --duration-s, 2 for a bad configuration, 1 when
/// shared memory fails (for example another simulator serves the prefix).
#[derive(Parser, Debug, Clone)]
#[command(name = "ffsim", version)]
pub struct Args {
    /// Configuration file (TOML); without it, the built-in defaults (as config/ffsim.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Service prefix (overrides the configuration's).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Bus rate, Hz (250..=4000).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Lockstep: advance one cycle per command answering the last feedback (deterministic).
    #[arg(long)]
    pub lockstep: bool,
    /// Seed of the noise and the dropped frames.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Object model: a shipped part's name (door_mirror, bracket, cylinder) or a TOML file.
    #[arg(long)]
    pub object: Option<PathBuf>,
    /// Hand URDF (default: the embedded config/hand.urdf).
    #[arg(long)]
    pub hand: Option<PathBuf>,
    /// Scenario of the arm's motion (TOML; default: the built-in lift, rotate, bank).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Start the scenario at once instead of on a START_SCENARIO request.
    #[arg(long)]
    pub start_scenario: bool,
    /// A fault: KIND[,at=S][,duration=S][,axis=N][,value=V]; KIND is drop_feedback
    /// (value = probability), latency_spike (value = ms), frozen_encoder, dead_motor
    /// (axis = 0..18) or stalled_bus. Repeatable.
    #[arg(long = "fault", value_name = "SPEC")]
    pub faults: Vec<String>,
    /// Stop after this much bus time, s.
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Lockstep: bus time at most this many times as fast as the wall clock (0: unbounded).
    #[arg(long)]
    pub max_speed: Option<f64>,
    /// Lockstep: start held at bus time 0; the bus runs only as far as RUN_UNTIL requests
    /// on <prefix>/sim/control let it (ffd demo's pacing).
    #[arg(long)]
    pub paused: bool,
    /// The part's planned origin in the hand frame, mm (where the arm brought the hand to);
    /// without it the part waits out of reach until a SEAT request on <prefix>/sim/control.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec::<3>, allow_hyphen_values = true)]
    pub seat_position_mm: Option<[f64; 3]>,
    /// The part's planned rotation, hand ← part, as a unit quaternion (with
    /// --seat-position-mm; default the identity).
    #[arg(long, value_name = "W,X,Y,Z", value_parser = parse_vec::<4>, allow_hyphen_values = true)]
    pub seat_rotation_wxyz: Option<[f64; 4]>,
    /// How the true world differs from the nominal one the daemon plans with.
    #[command(flatten)]
    pub world: WorldArgs,
    /// The physics under the bus: ffsim's own, or MuJoCo's in a Python child process (the
    /// `mujoco` and `numpy` packages; `[mujoco] python` or FFHAND_PYTHON names the
    /// interpreter; docs/mujoco.md).
    #[arg(long, value_enum)]
    pub physics: Option<PhysicsKind>,
    /// Run the bus loop on SCHED_FIFO at this priority (1..=99; root or RLIMIT_RTPRIO);
    /// 0 = the normal scheduler. Not permitted: a warning, and the normal scheduler.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(i32).range(0..=99))]
    pub priority: i32,
}

/// The true world's deviations from the nominal part and drives (`[world]` of
/// config/ffsim.toml; the same flags on `ffd sim`, `ffd demo`). The daemon plans and controls
/// with the nominal values only.
#[derive(clap::Args, Debug, Clone, Default, PartialEq)]
pub struct WorldArgs {
    /// The part's true origin less its planned one, hand frame, mm.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec::<3>, allow_hyphen_values = true)]
    pub seat_error_mm: Option<[f64; 3]>,
    /// The part's true rotation relative to the planned one about its planned origin,
    /// degrees: RX about the hand's X, then RY about Y, then RZ about Z.
    #[arg(long, value_name = "RX,RY,RZ", value_parser = parse_vec::<3>, allow_hyphen_values = true)]
    pub seat_error_deg: Option<[f64; 3]>,
    /// The true friction coefficient is the object file's × S.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub mu_scale: Option<f64>,
    /// Every joint's static, Coulomb and viscous friction × S.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub friction_scale: Option<f64>,
    /// The true mass is the object file's × S (the inertia with it).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub mass_scale: Option<f64>,
    /// The true centre of mass less the object file's, in the part's frame, mm.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec::<3>, allow_hyphen_values = true)]
    pub com_error_mm: Option<[f64; 3]>,
}

impl WorldArgs {
    /// Overrides the configuration's `[world]` with the flags given.
    pub fn apply(&self, w: &mut crate::config::WorldConfig) {
        if let Some(v) = self.seat_error_mm {
            w.seat_error_mm = v;
        }
        if let Some(v) = self.seat_error_deg {
            w.seat_error_deg = v;
        }
        if let Some(v) = self.mu_scale {
            w.mu_scale = v;
        }
        if let Some(v) = self.friction_scale {
            w.friction_scale = v;
        }
        if let Some(v) = self.mass_scale {
            w.mass_scale = v;
        }
        if let Some(v) = self.com_error_mm {
            w.com_error_mm = v;
        }
    }

    /// The same flags for another process's command line (`ffd demo` → `ffd sim`).
    pub fn to_args(&self) -> Vec<String> {
        let join = |v: &[f64]| {
            v.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        let mut out = Vec::new();
        let mut push = |flag: &str, value: Option<String>| {
            if let Some(v) = value {
                out.push(format!("--{flag}={v}"));
            }
        };
        push("seat-error-mm", self.seat_error_mm.map(|v| join(&v)));
        push("seat-error-deg", self.seat_error_deg.map(|v| join(&v)));
        push("mu-scale", self.mu_scale.map(|v| v.to_string()));
        push("friction-scale", self.friction_scale.map(|v| v.to_string()));
        push("mass-scale", self.mass_scale.map(|v| v.to_string()));
        push("com-error-mm", self.com_error_mm.map(|v| join(&v)));
        out
    }
}

/// `X,Y,...`: N comma-separated numbers.
pub fn parse_vec<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!("{s:?}: expected {N} comma-separated numbers"));
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse::<f64>()
            .map_err(|e| format!("{s:?}: {p:?} is not a number ({e})"))?;
    }
    Ok(out)
}

/// Runs the simulator as `ffsim` does.
pub fn main_with(args: Args) -> ExitCode {
    let config = match configure(&args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("ffsim: {e}");
            return ExitCode::from(2);
        }
    };
    // The whole configuration first (hand, part, faults): a bad one is refused before any
    // shared memory is touched, with one line.
    let sim = match build(&config) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("ffsim: {e}");
            return ExitCode::from(2);
        }
    };
    // Then shared memory: from here on SIGINT/SIGTERM are caught and end the run cleanly.
    let (ports, cleaned) = match crate::run::Ports::open(&config.prefix) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("ffsim: {e}");
            return ExitCode::from(match e {
                ffipc::IpcError::BadPrefix { .. } => 2,
                _ => 1,
            });
        }
    };
    if cleaned > 0 {
        eprintln!("ffsim: removed the shared memory of {cleaned} dead process(es)");
    }
    ffipc::sched::setup_rt_thread("ffsim", args.priority, None);
    match serve(&config, &ports, sim) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ffsim: {e}");
            ExitCode::from(1)
        }
    }
}

fn configure(args: &Args) -> Result<SimConfig, String> {
    let mut c = match &args.config {
        Some(p) => SimConfig::load(p).map_err(|e| e.to_string())?,
        None => SimConfig::default(),
    };
    if let Some(p) = &args.prefix {
        c.prefix = p.clone();
    }
    if let Some(r) = args.rate_hz {
        c.bus.rate_hz = r;
    }
    if args.lockstep {
        c.bus.mode = BusMode::Lockstep;
    }
    if let Some(m) = args.max_speed {
        c.bus.max_speed = m;
    }
    if let Some(s) = args.seed {
        c.seed = s;
    }
    if let Some(o) = &args.object {
        c.object = o.clone();
    }
    if let Some(h) = &args.hand {
        c.hand = h.clone();
    }
    if let Some(s) = &args.scenario {
        c.scenario = s.clone();
    }
    if args.start_scenario {
        c.start_scenario = true;
    }
    if let Some(d) = args.duration_s {
        c.duration_s = d;
    }
    if args.paused {
        c.bus.paused = true;
    }
    if let Some(p) = args.seat_position_mm {
        c.world.seat_position_mm = Some(p);
    }
    if let Some(q) = args.seat_rotation_wxyz {
        c.world.seat_rotation_wxyz = q;
    }
    args.world.apply(&mut c.world);
    if let Some(p) = args.physics {
        c.physics = p;
    }
    for spec in &args.faults {
        let f = Fault::parse(spec)?;
        c.fault.push(crate::config::FaultConfig {
            kind: spec.split(',').next().unwrap_or("").trim().to_string(),
            at_s: f.at_s,
            duration_s: f.duration_s,
            axis: f.axis as u32,
            value: f.value,
        });
    }
    c.check("command line").map_err(|e| e.to_string())?;
    Ok(c)
}

fn build(c: &SimConfig) -> Result<Simulator, String> {
    let (hand, urdf) = if c.hand.as_os_str().is_empty() {
        (ffkin::HandModel::default_hand(), None)
    } else {
        let text = std::fs::read_to_string(&c.hand)
            .map_err(|e| format!("{}: cannot read: {e}", c.hand.display()))?;
        let hand = ffkin::HandModel::from_urdf_file(&c.hand).map_err(|e| e.to_string())?;
        (hand, Some(text))
    };
    let object = ffgrasp::ObjectModel::resolve(&c.object.to_string_lossy(), None)
        .map_err(|e| e.to_string())?;
    let scenario = if c.scenario.as_os_str().is_empty() {
        Scenario::builtin()
    } else {
        Scenario::load(&c.scenario).map_err(|e| e.to_string())?
    };
    Simulator::with_urdf(c, hand, urdf.as_deref(), &object, scenario).map_err(|e| e.to_string())
}

fn serve(c: &SimConfig, ports: &crate::run::Ports, mut sim: Simulator) -> Result<(), String> {
    let physics = match sim.physics() {
        crate::physics::Physics::Ffsim(_) => "ffsim's physics".to_string(),
        crate::physics::Physics::Mujoco(w) => format!(
            "MuJoCo {} (the part in {} convex patches, steps of {} ms)",
            w.version,
            w.patches,
            c.mujoco.timestep_s * 1e3
        ),
    };
    eprintln!(
        "ffsim: {} bus at {} Hz under prefix {:?}, object {}, on {physics}",
        match c.bus.mode {
            BusMode::Lockstep => "lockstep",
            BusMode::Realtime => "real-time",
        },
        c.bus.rate_hz,
        c.prefix,
        c.object.display()
    );
    let stats =
        crate::run::run(ports, &mut sim, &c.bus, c.duration_s).map_err(|e| e.to_string())?;
    eprintln!(
        "ffsim: stopped at {:.3} s bus time: {} cycles, {} frames published, {} withheld, {} commands ({} bad), {} missed, {} overruns (real time: the longest cycle {} µs, the latest start {} µs after its time)",
        sim.time_s(),
        stats.cycles,
        stats.published,
        stats.withheld,
        stats.commands,
        stats.bad_commands,
        stats.missed_commands,
        stats.overruns,
        stats.longest_cycle_us,
        stats.latest_start_us
    );
    Ok(())
}
