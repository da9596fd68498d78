//! `ffd serve`: the daemon. One iceoryx2 node, four threads:
//!
//! * **RT** (`rt_loop`): waits for each `BusFeedback` (event with a deadline: a silent bus
//!   is noticed), validates it, ticks ffctl, publishes the `BusCommand` and the `HandState`,
//!   hands the tick to the recorder. Nothing in its loop allocates, locks or logs; it talks
//!   to the others through lock-free rings (rtrb) and atomics.
//! * **control**: the request-response server with the control lease; PLAN goes to the
//!   planner and is answered when done, motion requests go to the RT ring.
//! * **planner**: ffgrasp's alternating optimisation for PLAN, and while a grasp is held the
//!   force LP re-solved for the current gravity with the contacts fixed (≥ 50 Hz), its forces
//!   handed to the RT ring.
//! * **recorder**: MCAP (see [`crate::record`]).
//!
//! The main thread answers systemd (READY, STATUS, WATCHDOG fed by the RT loop's progress)
//! and turns SIGINT/SIGTERM into a clean stop: the controller goes to its safe state, the
//! last commands reach the bus, the recording is finished.

mod closed_loop;
pub mod config;
pub mod timing;
pub mod wire_map;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use ffctl::{Controller, GraspTarget, MarginRows, Phase, Request};
use ffgrasp::{
    Contact, GraspProblem, GraspSettings, GraspSolver, ObjectModel, Planner, PlannerSettings,
};
use ffipc::{
    BusCommand, BusFeedback, BusMaster, ControlResponse, ControlServer, HandState, LoopStats,
    Received, ServiceNames, StatePublisher, StateSubscriber, bus_status, response_status,
};
use ffkin::{HandModel, Vec3};

use crate::record::{Recording, RequestRecord, TickFlags, TickRecord};
pub use config::DaemonConfig;
pub use timing::LoopTiming;

/// What the control and planner threads send the RT thread.
// A grasp target is a few kilobytes held inline: boxing it would allocate per request.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
pub enum RtMessage {
    /// A request for the controller (applied at the next tick that has none).
    Request(Request),
    /// New gravity in Σh, m/s².
    Gravity([f64; 3]),
    /// The lease holder (for the state).
    Lease(u64),
    /// ξ of the active plan at the current gravity, N.
    Xi(f64),
}

/// Counters other threads add to the RT thread's statistics.
#[derive(Debug, Default)]
pub struct SharedCounters {
    /// Bad or refused client requests.
    pub bad_requests: AtomicU64,
    /// RT cycles run (the watchdog's heartbeat).
    pub cycles: AtomicU64,
    /// Phase of the last cycle.
    pub phase: AtomicU64,
    /// Set by an in-process owner (`ffd bench-loop`): the RT loop empties its timing
    /// histograms at its next cycle and clears the flag.
    pub restart_timing: AtomicBool,
}

/// Controls of an in-process daemon (`ffd bench-loop`): when to stop, and when the loop's
/// timing should start afresh (say, once the grasp holds).
#[derive(Clone, Copy, Default)]
pub struct InProcess<'a> {
    /// The daemon stops when this is set.
    pub stop: Option<&'a AtomicBool>,
    /// The RT loop restarts its timing histograms when this is set (and clears it).
    pub restart_timing: Option<&'a AtomicBool>,
}

/// Everything the daemon needs, loaded and checked before any thread starts.
pub struct Daemon {
    config: DaemonConfig,
    config_text: String,
    hand_urdf: String,
    hand: HandModel,
}

impl Daemon {
    /// Loads the configuration (`None`: the defaults) and the hand.
    pub fn load(config_path: Option<&Path>) -> Result<Self, String> {
        let (config, config_text) = match config_path {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .map_err(|e| format!("{}: cannot read: {e}", p.display()))?;
                (DaemonConfig::parse(&text, &p.display().to_string())?, text)
            }
            None => (DaemonConfig::default(), String::new()),
        };
        Self::from_config(config, config_text)
    }

    /// From a parsed configuration and its text (kept in recordings).
    pub fn from_config(config: DaemonConfig, config_text: String) -> Result<Self, String> {
        let hand_urdf = if config.hand.as_os_str().is_empty() {
            ffkin::DEFAULT_URDF.to_string()
        } else {
            std::fs::read_to_string(&config.hand)
                .map_err(|e| format!("{}: cannot read: {e}", config.hand.display()))?
        };
        let hand = HandModel::from_urdf_str(&hand_urdf).map_err(|e| format!("hand: {e}"))?;
        Ok(Self {
            config,
            config_text,
            hand_urdf,
            hand,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DaemonConfig {
        &self.config
    }
}

fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// The recording's path: `{time}` becomes the start time.
fn recording_path(template: &Path) -> PathBuf {
    let s = template.to_string_lossy();
    if s.contains("{time}") {
        PathBuf::from(s.replace("{time}", &format!("{}", wall_ns() / 1_000_000_000)))
    } else {
        template.to_path_buf()
    }
}

/// What a daemon run leaves: its recording and its loop's measurements.
pub struct ServeReport {
    /// The recording's path, if any.
    pub recording: Option<PathBuf>,
    /// Period error and latency histograms of the RT loop.
    pub timing: LoopTiming,
    /// The loop's statistics at the end.
    pub stats: LoopStats,
}

impl ServeReport {
    /// One line for people: cycles, latency and period-error percentiles, misses.
    pub fn summary(&self) -> String {
        let us = |ns: u64| ns as f64 * 1e-3;
        let (l, p, s) = (&self.timing.latency, &self.timing.period_error, &self.stats);
        format!(
            "{} cycles; latency p50/p99/p99.9/max {:.0}/{:.0}/{:.0}/{:.0} µs; period error p99/max {:.0}/{:.0} µs; {} deadline misses, {} silent-bus ticks, {} repeated frames, {} failed publishes; {}",
            s.cycles,
            us(l.percentile_ns(0.5)),
            us(l.percentile_ns(0.99)),
            us(l.percentile_ns(0.999)),
            us(l.max_ns()),
            us(p.percentile_ns(0.99)),
            us(p.max_ns()),
            s.deadline_misses,
            s.stale_frames,
            s.duplicate_frames,
            s.publish_failures,
            if s.rt_priority > 0 {
                format!("SCHED_FIFO {}", s.rt_priority)
            } else {
                "normal scheduler".to_string()
            }
        )
    }
}

/// Runs the daemon until SIGINT/SIGTERM.
pub fn run(daemon: Daemon) -> Result<ServeReport, String> {
    run_until(daemon, InProcess::default())
}

/// Runs the daemon until SIGINT/SIGTERM or until `stop` is set (an in-process daemon, as
/// `ffd bench-loop` runs it).
pub fn run_until(daemon: Daemon, owner: InProcess<'_>) -> Result<ServeReport, String> {
    let cfg = daemon.config.clone();
    let names = ServiceNames::new(&cfg.prefix).map_err(|e| e.to_string())?;
    let (node, cleaned) = ffipc::node("ffd", ffipc::Signals::Handle).map_err(|e| e.to_string())?;
    if cleaned > 0 {
        eprintln!("ffd: removed the shared memory of {cleaned} dead process(es)");
    }
    let bus = BusMaster::new(&node, &names).map_err(|e| e.to_string())?;
    let state_pub = StatePublisher::new(&node, &names).map_err(|e| e.to_string())?;
    let server = ControlServer::new(&node, &names).map_err(|e| e.to_string())?;
    let control_state = StateSubscriber::new(&node, &names).map_err(|e| e.to_string())?;
    let planner_state = StateSubscriber::new(&node, &names).map_err(|e| e.to_string())?;
    let controller_config = cfg.controller_config()?;
    let controller = Controller::new(&daemon.hand, controller_config).map_err(|e| e.to_string())?;

    if cfg.rt.mlockall {
        // SAFETY: mlockall(2) has no memory-safety preconditions.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            eprintln!(
                "ffd: warning: mlockall not permitted ({}); running without locked memory",
                std::io::Error::last_os_error()
            );
        }
    }

    let recording = if cfg.recording.path.as_os_str().is_empty() {
        None
    } else {
        let path = recording_path(&cfg.recording.path);
        let rec = Recording::create(
            &path,
            cfg.recording.chunk_bytes,
            cfg.recording.decimation,
            &daemon.config_text,
            &daemon.hand_urdf,
        )?;
        Some((path, rec))
    };
    let recording_path = recording.as_ref().map(|(p, _)| p.clone());

    let stop = Arc::new(AtomicBool::new(false));
    let counters = Arc::new(SharedCounters::default());
    let (ctl_tx, ctl_rx) = rtrb::RingBuffer::<RtMessage>::new(256);
    let (plan_tx, plan_rx) = rtrb::RingBuffer::<RtMessage>::new(256);
    let (tick_tx, tick_rx) = rtrb::RingBuffer::<TickRecord>::new(cfg.recording.queue_capacity);
    let (req_tx, req_rx) = rtrb::RingBuffer::<RequestRecord>::new(256);
    let (job_tx, job_rx) = mpsc::channel::<PlannerJob>();
    let (done_tx, done_rx) = mpsc::channel::<PlanDone>();
    let (plan_log_tx, plan_log_rx) = mpsc::channel::<serde_json::Value>();
    let rt_finished = Arc::new(AtomicBool::new(false));

    let (timing, stats) = std::thread::scope(|scope| -> Result<(LoopTiming, LoopStats), String> {
        let rt = {
            let stop = stop.clone();
            let counters = counters.clone();
            let cfg = cfg.clone();
            let finished = rt_finished.clone();
            let recording_on = recording.is_some();
            std::thread::Builder::new()
                .name("ffd-rt".into())
                .spawn_scoped(scope, move || {
                    let priority = rt_setup(&cfg.rt);
                    let mut rt = Rt {
                        controller,
                        bus,
                        state_pub,
                        inbox: [ctl_rx, plan_rx],
                        ticks: recording_on.then_some(tick_tx),
                        requests: recording_on.then_some(req_tx),
                        counters,
                        gravity: cfg.gravity_hand_mps2,
                        lease: 0,
                        xi: 0.0,
                        stats: LoopStats {
                            rt_priority: u64::from(priority),
                            ..LoopStats::default()
                        },
                        timing: LoopTiming::default(),
                        period_ns: (cfg.bus.period_s * 1e9) as u64,
                        timeout: Duration::from_secs_f64(cfg.bus.timeout_s),
                        deadline_ns: (cfg.bus.deadline_s * 1e9) as u64,
                        initial: None,
                        last: None,
                        last_received: None,
                        last_event: None,
                        last_command: None,
                        command_sequence: 0,
                        pending: None,
                    };
                    let r = rt.run(&stop);
                    finished.store(true, Ordering::Release);
                    r.map(|()| (rt.timing, rt.stats))
                })
                .map_err(|e| e.to_string())?
        };
        let control = {
            let stop = stop.clone();
            let counters = counters.clone();
            let cfg = cfg.clone();
            std::thread::Builder::new()
                .name("ffd-control".into())
                .spawn_scoped(scope, move || {
                    control_loop(
                        &server,
                        &control_state,
                        ctl_tx,
                        &job_tx,
                        &done_rx,
                        &plan_log_tx,
                        &counters,
                        &cfg,
                        &stop,
                    )
                })
                .map_err(|e| e.to_string())?
        };
        let planner = {
            let stop = stop.clone();
            let cfg = cfg.clone();
            let hand = &daemon.hand;
            std::thread::Builder::new()
                .name("ffd-planner".into())
                .spawn_scoped(scope, move || {
                    planner_loop(
                        hand,
                        &cfg,
                        &planner_state,
                        &job_rx,
                        &done_tx,
                        plan_tx,
                        &stop,
                    )
                })
                .map_err(|e| e.to_string())?
        };
        let recorder = recording.map(|(_, rec)| {
            let finished = rt_finished.clone();
            std::thread::Builder::new()
                .name("ffd-recorder".into())
                .spawn_scoped(scope, move || {
                    recorder_loop(rec, tick_rx, req_rx, plan_log_rx, &finished)
                })
        });

        // Main thread: systemd and signals.
        let _ = sd_notify::notify(&[sd_notify::NotifyState::Ready]);
        let watchdog = sd_notify::watchdog_enabled();
        let mut last_cycles = 0;
        let mut last_status = Instant::now() - Duration::from_secs(10);
        while !ffipc::termination_requested(&node)
            && !rt_finished.load(Ordering::Acquire)
            && !owner.stop.is_some_and(|s| s.load(Ordering::Acquire))
        {
            if owner
                .restart_timing
                .is_some_and(|r| r.swap(false, Ordering::AcqRel))
            {
                counters.restart_timing.store(true, Ordering::Release);
            }
            std::thread::sleep(Duration::from_millis(20));
            let cycles = counters.cycles.load(Ordering::Relaxed);
            if watchdog.is_some() && cycles != last_cycles {
                // Fed only while the RT loop makes progress.
                let _ = sd_notify::notify(&[sd_notify::NotifyState::Watchdog]);
            }
            last_cycles = cycles;
            if last_status.elapsed() > Duration::from_secs(1) {
                last_status = Instant::now();
                let phase = ffipc::phase::name(counters.phase.load(Ordering::Relaxed) as u32);
                let _ = sd_notify::notify(&[sd_notify::NotifyState::Status(&format!(
                    "{phase}, {cycles} cycles"
                ))]);
            }
        }
        let _ = sd_notify::notify(&[sd_notify::NotifyState::Stopping]);
        stop.store(true, Ordering::Release);
        let rt_result = rt
            .join()
            .map_err(|_| "the RT thread panicked".to_string())?;
        control
            .join()
            .map_err(|_| "the control thread panicked".to_string())?;
        planner
            .join()
            .map_err(|_| "the planner thread panicked".to_string())?;
        if let Some(r) = recorder {
            r.map_err(|e| e.to_string())?
                .join()
                .map_err(|_| "the recorder thread panicked".to_string())??;
        }
        rt_result
    })?;
    Ok(ServeReport {
        recording: recording_path,
        timing,
        stats,
    })
}

/// SCHED_FIFO and CPU affinity for the RT thread, when configured and permitted (one
/// warning otherwise); the SCHED_FIFO priority it got, 0 for the normal scheduler.
fn rt_setup(rt: &config::RtSection) -> u32 {
    ffipc::sched::setup_rt_thread("ffd", rt.priority, usize::try_from(rt.cpu).ok())
}

struct Rt {
    controller: Controller,
    bus: BusMaster,
    state_pub: StatePublisher,
    inbox: [rtrb::Consumer<RtMessage>; 2],
    ticks: Option<rtrb::Producer<TickRecord>>,
    requests: Option<rtrb::Producer<RequestRecord>>,
    counters: Arc<SharedCounters>,
    gravity: [f64; 3],
    lease: u64,
    xi: f64,
    stats: LoopStats,
    timing: LoopTiming,
    period_ns: u64,
    timeout: Duration,
    deadline_ns: u64,
    initial: Option<ffctl::ControllerState>,
    /// The last real frame ticked on.
    last: Option<BusFeedback>,
    /// When it was received (daemon's monotonic clock).
    last_received: Option<Instant>,
    /// When the bus last showed life or was last declared silent: the next silent tick is
    /// due a bus timeout after it.
    last_event: Option<Instant>,
    /// The last command published (sent again for a repeated frame).
    last_command: Option<BusCommand>,
    command_sequence: u64,
    pending: Option<Request>,
}

impl Rt {
    fn run(&mut self, stop: &AtomicBool) -> Result<(), String> {
        self.initial = Some(self.controller.snapshot());
        let mut stopping_since: Option<u64> = None;
        loop {
            if stop.load(Ordering::Acquire) && stopping_since.is_none() {
                stopping_since = Some(self.stats.cycles);
                // The safe state first: the last commands the bus gets hold the hand.
                let phase = self.controller.status().phase;
                if !matches!(phase, Phase::Idle | Phase::Fault) {
                    self.force_request(Request::Abort);
                }
            }
            if let Some(since) = stopping_since {
                // 100 more cycles carry the safe state to the drives; a bus that never spoke,
                // or is silent once the safe state's tick ran, has nobody to carry it to.
                let ran = self.stats.cycles > since;
                let silent = self
                    .last_received
                    .is_none_or(|t| t.elapsed() >= self.timeout);
                if self.last.is_none() || self.stats.cycles >= since + 100 || ran && silent {
                    return Ok(());
                }
            }
            // The bus timeout runs from the last sign of life (or the last silent tick), by
            // the daemon's own clock: bad frames and repeats do not reset it.
            let wait = self
                .last_event
                .map_or(self.timeout, |t| self.timeout.saturating_sub(t.elapsed()));
            match self.bus.wait_feedback(wait) {
                Ok(Some(Received::Frame(fb))) => self.on_frame(&fb, Instant::now()),
                Ok(Some(Received::Bad(_))) => self.stats.bad_frames += 1,
                Ok(None) => self.silent_bus(),
                // A signal woke the wait — SIGCONT after SIGSTOP as well as SIGTERM: the main
                // thread's check of the termination request is what stops the loop.
                Err(ffipc::IpcError::Interrupted) => {}
                Err(e) => return Err(format!("bus: {e}")),
            }
        }
    }

    /// Puts a request at the front of the next tick (the stop's Abort).
    fn force_request(&mut self, r: Request) {
        self.pending = Some(r);
    }

    /// No frame for the bus timeout by the daemon's clock: a tick on the last frame with
    /// `bus_silent`, so the controller declares stale feedback, integrates nothing and
    /// commands its safe state (recorded like any tick, with its flag). Repeated every bus
    /// timeout while the silence lasts, so the state stream goes on.
    fn silent_bus(&mut self) {
        // Before the first frame there is no bus to be late.
        let Some(fb) = self.last else {
            return;
        };
        let now = Instant::now();
        self.last_event = Some(now);
        self.stats.stale_frames += 1;
        self.stats.deadline_misses += 1;
        self.cycle(
            &fb,
            now,
            TickFlags {
                restarted: false,
                bus_silent: true,
            },
        );
    }

    /// A frame from the bus: a repeat of the last one is answered with the last command; a
    /// count that went backwards is a new bus session; anything else is the next cycle.
    fn on_frame(&mut self, frame: &BusFeedback, received: Instant) {
        self.last_event = Some(received);
        let mut flags = TickFlags::default();
        if let Some(last) = &self.last {
            if frame.sequence == last.sequence {
                // A lockstep bus re-sends its last frame while our command is late (or was
                // lost): the cycle was ticked already, so the answer is the same command.
                self.stats.duplicate_frames += 1;
                if let Some(cmd) = &self.last_command {
                    if self.bus.publish(cmd).is_err() {
                        self.stats.publish_failures += 1;
                    }
                }
                return;
            }
            if frame.sequence < last.sequence {
                // One publisher and a FIFO transport cannot reorder: a count that went
                // backwards is a restarted simulator or driver, and the controller starts
                // from its initial state.
                if let Some(init) = self.initial {
                    self.controller.restore(init);
                }
                flags.restarted = true;
            } else if frame.sequence == last.sequence + 1
                && frame.bus_status & bus_status::LOCKSTEP == 0
            {
                if let Some(t) = self.last_received {
                    let period = received.duration_since(t).as_nanos() as u64;
                    let error = period.abs_diff(self.period_ns);
                    self.timing.period_error.record(error);
                    self.stats.max_jitter_ns = self.stats.max_jitter_ns.max(error);
                }
            }
        }
        self.last_received = Some(received);
        self.cycle(frame, received, flags);
        self.last = Some(*frame);
    }
}

impl Rt {
    /// Takes what the other threads sent: gravity, lease and ξ at once, at most one
    /// controller request per tick (the rest wait in the rings, in order).
    fn drain_inbox(&mut self) {
        for k in 0..self.inbox.len() {
            while let Ok(m) = self.inbox[k].peek() {
                if matches!(m, RtMessage::Request(_)) && self.pending.is_some() {
                    break;
                }
                let Ok(m) = self.inbox[k].pop() else {
                    break;
                };
                match m {
                    RtMessage::Request(r) => {
                        if matches!(r, Request::UpdateForces(_)) {
                            self.stats.replans += 1;
                        }
                        self.pending = Some(r);
                    }
                    RtMessage::Gravity(g) => self.gravity = g,
                    RtMessage::Lease(l) => self.lease = l,
                    RtMessage::Xi(x) => self.xi = x,
                }
            }
        }
    }

    /// One control cycle on `frame`.
    fn cycle(&mut self, frame: &BusFeedback, received: Instant, flags: TickFlags) {
        if self.counters.restart_timing.load(Ordering::Relaxed)
            && self.counters.restart_timing.swap(false, Ordering::AcqRel)
        {
            self.timing.clear();
        }
        self.drain_inbox();
        let request = self.pending.take().unwrap_or(Request::None);
        let inputs = ffctl::Inputs {
            request,
            gravity_hand: Vec3::from(self.gravity),
            bus_silent: flags.bus_silent,
        };
        self.command_sequence += 1;
        let bus_cmd = wire_map::step(&mut self.controller, frame, &inputs, self.command_sequence);
        if self.bus.publish(&bus_cmd).is_err() {
            self.stats.publish_failures += 1;
        }
        self.last_command = Some(bus_cmd);
        let latency = received.elapsed().as_nanos() as u64;
        self.stats.cycles += 1;
        if !flags.bus_silent {
            self.timing.latency.record(latency);
            self.stats.last_cycle_ns = latency;
            self.stats.max_cycle_ns = self.stats.max_cycle_ns.max(latency);
            // A lockstep bus waits for its command: it has no deadline.
            if frame.bus_status & bus_status::LOCKSTEP == 0 && latency > self.deadline_ns {
                self.stats.deadline_misses += 1;
            }
        }
        let status = *self.controller.status();
        self.stats.sequence_gaps = status.counters.sequence_gaps;
        self.stats.bad_requests =
            self.counters.bad_requests.load(Ordering::Relaxed) + status.counters.requests_refused;
        let state = wire_map::hand_state(
            frame,
            &status,
            &self.gravity,
            self.xi,
            self.lease,
            &self.stats,
        );
        if self.state_pub.publish(&state).is_err() {
            self.stats.publish_failures += 1;
        }
        self.counters
            .cycles
            .store(self.stats.cycles, Ordering::Relaxed);
        self.counters.phase.store(
            u64::from(wire_map::phase_code(status.phase)),
            Ordering::Relaxed,
        );
        if let Some(ticks) = &mut self.ticks {
            let has_request = !matches!(request, Request::None)
                && self.requests.as_mut().is_some_and(|r| {
                    r.push(RequestRecord {
                        sequence: frame.sequence,
                        request,
                    })
                    .is_ok()
                });
            let record = TickRecord {
                feedback: *frame,
                command: bus_cmd,
                state,
                gravity: self.gravity,
                has_request,
                flags,
                wall_ns: wall_ns(),
            };
            if ticks.push(record).is_err() {
                self.stats.recorder_drops += 1;
            }
        }
    }
}

/// Jobs of the planner thread.
pub enum PlannerJob {
    /// PLAN.
    Plan {
        /// Id the plan gets.
        plan_id: u32,
        /// Library object.
        object: String,
        /// Starting pose.
        pose: Option<ffipc::ObjectPoseHand>,
        /// Optimise the full pose.
        full_pose: bool,
    },
    /// The plan being executed (its LP follows gravity), or none.
    Activate(Option<Arc<PlanRecord>>),
    /// New gravity in Σh.
    Gravity([f64; 3]),
}

/// A finished plan.
pub struct PlanDone {
    /// Its id.
    pub plan_id: u32,
    /// The plan, or (response status, reason).
    pub result: Result<Arc<PlanRecord>, (u32, String)>,
}

/// A plan the daemon can execute.
pub struct PlanRecord {
    /// Id.
    pub plan_id: u32,
    /// The controller's target.
    pub target: GraspTarget,
    /// The LP's contacts (fixed while the hand turns).
    pub contacts: [Contact; 4],
    /// Object mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in Σh, mm.
    pub com: Vec3,
    /// Cone edges K.
    pub edges: usize,
    /// The response's plan fields.
    pub response: ControlResponse,
    /// For the recording.
    pub json: serde_json::Value,
}

fn plan_object(
    hand: &HandModel,
    objects: &Path,
    plan_id: u32,
    name: &str,
    pose: Option<ffipc::ObjectPoseHand>,
    full_pose: bool,
) -> Result<PlanRecord, (u32, String)> {
    // The library directory first, then the shipped parts (embedded in the binary).
    let known = objects.join(format!("{name}.toml")).is_file()
        || ffgrasp::shipped_names().any(|n| n == name);
    if !known {
        return Err((
            response_status::UNKNOWN_OBJECT,
            format!(
                "no object {name:?} in the library {} nor among the shipped parts",
                objects.display()
            ),
        ));
    }
    let mut object = ObjectModel::resolve(name, Some(objects))
        .map_err(|e| (response_status::INTERNAL, e.to_string()))?;
    if let Some(p) = pose {
        let [w, x, y, z] = p.rotation_wxyz;
        object.initial.p_m = Vec3::from(p.position_mm);
        object.initial.r_hm =
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
                .to_rotation_matrix();
    }
    let settings = PlannerSettings {
        full_pose,
        ..PlannerSettings::default()
    };
    let plan = Planner::new(hand, &object, settings)
        .plan()
        .map_err(|e| (response_status::PLAN_FAILED, e.to_string()))?;
    let e = plan.optimal;
    let (contacts, _) = ffgrasp::grasp_contacts(hand, &object, &e.config)
        .map_err(|(i, err)| (response_status::PLAN_FAILED, format!("finger {i}: {err}")))?;
    let grasp = GraspSettings::builder()
        .edges(object.edges)
        .build()
        .map_err(|err| (response_status::INTERNAL, err.to_string()))?;
    let mut solver = GraspSolver::new(grasp);
    solver
        .solve(&GraspProblem {
            mass_kg: object.mass_kg,
            gravity_mps2: object.gravity_hand_mps2,
            com: e.config.pose.p_m,
            contacts: &contacts,
        })
        .map_err(|err| (response_status::INTERNAL, err.to_string()))?;
    let mut polyhedra = [MarginRows::NONE; 4];
    for (rows, poly) in polyhedra.iter_mut().zip(solver.polyhedra()) {
        rows.len = poly.len();
        for l in 0..poly.len() {
            rows.a[l] = *poly.a(l);
            rows.b[l] = poly.b(l);
        }
    }
    let target = GraspTarget {
        plan_id,
        q_s: e.config.pose.q_s,
        contacts_hand: e.contacts_hand,
        normals_hand: e.normals_hand,
        forces_hand: e.forces,
        polyhedra,
    };
    let (xi, xi_eq) = e.disturbance.map_or((0.0, 0.0), |d| (d.xi, d.xi_eq));
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(&e.config.pose.r_hm);
    let v = |x: &Vec3| [x.x, x.y, x.z];
    let response = ControlResponse {
        plan_id,
        d_min: e.v,
        xi,
        xi_eq,
        q_s_mm: e.config.pose.q_s,
        object_position_mm: v(&e.config.pose.p_m),
        object_rotation_wxyz: [q.w, q.i, q.j, q.k],
        contacts_hand_mm: e.contacts_hand.map(|c| v(&c)),
        normals_hand: e.normals_hand.map(|c| v(&c)),
        forces_hand: e.forces.map(|c| v(&c)),
        ..ControlResponse::default()
    };
    let json = serde_json::json!({
        "plan_id": plan_id, "object": name, "d_min": e.v, "xi": xi, "xi_eq": xi_eq,
        "initial_d_min": plan.initial.v, "q_s": e.config.pose.q_s, "p_m": v(&e.config.pose.p_m),
        "contacts_hand": e.contacts_hand.map(|c| v(&c)), "forces_hand": e.forces.map(|c| v(&c)),
        "iterations": plan.iterations, "evaluations": plan.evaluations,
    });
    Ok(PlanRecord {
        plan_id,
        target,
        contacts,
        mass_kg: object.mass_kg,
        com: e.config.pose.p_m,
        edges: object.edges,
        response,
        json,
    })
}

#[allow(clippy::too_many_arguments)]
fn planner_loop(
    hand: &HandModel,
    cfg: &DaemonConfig,
    state: &StateSubscriber,
    jobs: &mpsc::Receiver<PlannerJob>,
    done: &mpsc::Sender<PlanDone>,
    mut to_rt: rtrb::Producer<RtMessage>,
    stop: &AtomicBool,
) {
    let period = Duration::from_secs_f64(1.0 / cfg.planner.replan_hz);
    let min_angle = cfg.planner.replan_min_angle_deg.to_radians();
    let mut gravity = Vec3::from(cfg.gravity_hand_mps2);
    let mut active: Option<Arc<PlanRecord>> = None;
    let mut solver: Option<(usize, GraspSolver)> = None;
    let mut solved_for: Option<Vec3> = None;
    let mut latest = HandState::default();
    let mut bad = 0;
    let mut next = Instant::now();
    while !stop.load(Ordering::Acquire) {
        let wait = next.saturating_duration_since(Instant::now());
        match jobs.recv_timeout(wait) {
            Ok(PlannerJob::Plan {
                plan_id,
                object,
                pose,
                full_pose,
            }) => {
                let result = plan_object(hand, &cfg.objects, plan_id, &object, pose, full_pose)
                    .map(Arc::new);
                let _ = done.send(PlanDone { plan_id, result });
                continue;
            }
            Ok(PlannerJob::Activate(p)) => {
                active = p;
                solved_for = None;
                continue;
            }
            Ok(PlannerJob::Gravity(g)) => {
                gravity = Vec3::from(g);
                continue;
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        next = Instant::now() + period;
        if let Ok(Some(s)) = state.latest(&mut bad) {
            latest = s;
        }
        let Some(plan) = &active else {
            continue;
        };
        let holding = latest.plan_id == plan.plan_id
            && (latest.phase == ffipc::phase::SQUEEZE || latest.phase == ffipc::phase::HOLD);
        let turned = solved_for.is_none_or(|g: Vec3| {
            let c = g.dot(&gravity) / (g.norm() * gravity.norm()).max(1e-12);
            c.clamp(-1.0, 1.0).acos() > min_angle
                || (g.norm() - gravity.norm()).abs() > 0.01 * g.norm().max(1e-9)
        });
        if !holding || !turned {
            continue;
        }
        let s = match &mut solver {
            Some((k, s)) if *k == plan.edges => s,
            _ => {
                let Ok(settings) = GraspSettings::builder().edges(plan.edges).build() else {
                    continue;
                };
                &mut solver.insert((plan.edges, GraspSolver::new(settings))).1
            }
        };
        let problem = GraspProblem {
            mass_kg: plan.mass_kg,
            gravity_mps2: gravity,
            com: plan.com,
            contacts: &plan.contacts,
        };
        if let Ok(sol) = s.solve(&problem) {
            if sol.status != ffgrasp::GraspStatus::Infeasible {
                let mut forces = [Vec3::zeros(); 4];
                forces.copy_from_slice(sol.forces());
                let xi = sol.disturbance.map_or(0.0, |d| d.xi);
                if to_rt
                    .push(RtMessage::Request(Request::UpdateForces(forces)))
                    .is_ok()
                {
                    let _ = to_rt.push(RtMessage::Xi(xi));
                    solved_for = Some(gravity);
                }
            }
        }
    }
}

struct Lease {
    holder: u64,
    renewed: Instant,
}

#[allow(clippy::too_many_arguments)]
fn control_loop(
    server: &ControlServer,
    state: &StateSubscriber,
    mut to_rt: rtrb::Producer<RtMessage>,
    jobs: &mpsc::Sender<PlannerJob>,
    done: &mpsc::Receiver<PlanDone>,
    plan_log: &mpsc::Sender<serde_json::Value>,
    counters: &SharedCounters,
    cfg: &DaemonConfig,
    stop: &AtomicBool,
) {
    use ffipc::Request as R;
    let lease_timeout = Duration::from_secs_f64(cfg.lease_timeout_s);
    let mut latest = HandState::default();
    let mut bad_states = 0;
    let mut lease: Option<Lease> = None;
    let mut plans: HashMap<u32, Arc<PlanRecord>> = HashMap::new();
    let mut next_plan_id = 1u32;
    let mut waiting: Vec<(u32, ffipc::ControlIncoming, ControlResponse)> = Vec::new();
    while !stop.load(Ordering::Acquire) {
        while let Ok(d) = done.try_recv() {
            if let Some(pos) = waiting.iter().position(|(id, _, _)| *id == d.plan_id) {
                let (_, incoming, base) = waiting.swap_remove(pos);
                let resp = match d.result {
                    Ok(plan) => {
                        let _ = plan_log.send(plan.json.clone());
                        let r = ControlResponse {
                            code: base.code,
                            request_id: base.request_id,
                            phase: latest.phase,
                            reason: latest.reason,
                            lease_holder: base.lease_holder,
                            stats: latest.stats,
                            ..plan.response
                        };
                        plans.insert(plan.plan_id, plan);
                        r
                    }
                    Err((status, msg)) => {
                        counters.bad_requests.fetch_add(1, Ordering::Relaxed);
                        base.with_error(status, &msg)
                    }
                };
                let _ = incoming.respond(&resp);
            }
        }
        if let Ok(Some(s)) = state.latest(&mut bad_states) {
            latest = s;
        }
        if lease
            .as_ref()
            .is_some_and(|l| l.renewed.elapsed() > lease_timeout)
        {
            lease = None;
            let _ = to_rt.push(RtMessage::Lease(0));
        }
        let incoming = match server.wait(Duration::from_millis(5)) {
            Ok(Some(i)) => i,
            Ok(None) => continue,
            Err(_) => {
                std::thread::sleep(Duration::from_millis(5));
                continue;
            }
        };
        // The state as of now: a client may have seen a newer one than the loop's last look.
        if let Ok(Some(s)) = state.latest(&mut bad_states) {
            latest = s;
        }
        let mut resp = ControlResponse::answering(&incoming.frame);
        let holder = lease.as_ref().map_or(0, |l| l.holder);
        resp.phase = latest.phase;
        resp.reason = latest.reason;
        resp.stats = latest.stats;
        resp.lease_holder = holder;
        let v = match incoming.request {
            Ok(v) => v,
            Err(e) => {
                counters.bad_requests.fetch_add(1, Ordering::Relaxed);
                let _ = incoming
                    .respond(&resp.with_error(response_status::BAD_REQUEST, &e.to_string()));
                continue;
            }
        };
        if let Some(l) = lease.as_mut().filter(|l| l.holder == v.client_id) {
            l.renewed = Instant::now();
        }
        if v.request.needs_lease() && holder != v.client_id {
            counters.bad_requests.fetch_add(1, Ordering::Relaxed);
            let why = if holder == 0 {
                "acquire the control lease first"
            } else {
                "another client holds the control lease"
            };
            let _ = incoming.respond(&resp.with_error(response_status::LEASE_HELD, why));
            continue;
        }
        let phase = latest.phase;
        // The controller's own rule for what each phase takes (its gate is the final one).
        let accepts = |r: &Request| wire_map::phase_of(phase).is_some_and(|p| r.accepted_in(p));
        let mut send = |m: RtMessage, resp: ControlResponse| -> ControlResponse {
            if to_rt.push(m).is_ok() {
                resp
            } else {
                resp.with_error(response_status::INTERNAL, "the controller's queue is full")
            }
        };
        let resp = match v.request {
            R::Ping | R::GetStatistics => resp,
            R::Plan {
                object,
                pose,
                full_pose,
            } => {
                if waiting.len() >= 4 {
                    resp.with_error(response_status::BUSY, "four plans are already being made")
                } else {
                    let plan_id = next_plan_id;
                    next_plan_id = next_plan_id.wrapping_add(1).max(1);
                    let _ = jobs.send(PlannerJob::Plan {
                        plan_id,
                        object: object.as_str().to_string(),
                        pose,
                        full_pose,
                    });
                    waiting.push((plan_id, incoming, resp));
                    continue;
                }
            }
            R::Grasp { plan_id } => match plans.get(&plan_id) {
                None => {
                    resp.with_error(response_status::UNKNOWN_PLAN, &format!("no plan {plan_id}"))
                }
                Some(plan) if !accepts(&Request::Grasp(plan.target)) => resp.with_error(
                    response_status::REFUSED,
                    &format!(
                        "the hand is in {}; grasp from idle",
                        ffipc::phase::name(phase)
                    ),
                ),
                Some(plan) => {
                    let _ = jobs.send(PlannerJob::Activate(Some(plan.clone())));
                    let mut r = send(RtMessage::Request(Request::Grasp(plan.target)), resp);
                    r.plan_id = plan_id;
                    r
                }
            },
            R::Release => {
                if accepts(&Request::Release) {
                    send(RtMessage::Request(Request::Release), resp)
                } else {
                    resp.with_error(
                        response_status::REFUSED,
                        &format!("nothing to release in {}", ffipc::phase::name(phase)),
                    )
                }
            }
            R::Abort => send(RtMessage::Request(Request::Abort), resp),
            R::ResetFault => {
                if accepts(&Request::ResetFault) {
                    send(RtMessage::Request(Request::ResetFault), resp)
                } else {
                    resp.with_error(response_status::REFUSED, "no fault to reset")
                }
            }
            R::SetOrientation { gravity_hand_mps2 } => {
                let _ = jobs.send(PlannerJob::Gravity(gravity_hand_mps2));
                send(RtMessage::Gravity(gravity_hand_mps2), resp)
            }
            R::AcquireLease => {
                if holder == 0 || holder == v.client_id {
                    lease = Some(Lease {
                        holder: v.client_id,
                        renewed: Instant::now(),
                    });
                    let mut r = send(RtMessage::Lease(v.client_id), resp);
                    r.lease_holder = v.client_id;
                    r
                } else {
                    counters.bad_requests.fetch_add(1, Ordering::Relaxed);
                    resp.with_error(
                        response_status::LEASE_HELD,
                        "another client holds the control lease",
                    )
                }
            }
            R::ReleaseLease => {
                if holder == v.client_id {
                    lease = None;
                    let mut r = send(RtMessage::Lease(0), resp);
                    r.lease_holder = 0;
                    r
                } else {
                    resp.with_error(
                        response_status::LEASE_HELD,
                        "this client does not hold the lease",
                    )
                }
            }
        };
        let _ = incoming.respond(&resp);
    }
}

fn recorder_loop(
    mut rec: Recording,
    mut ticks: rtrb::Consumer<TickRecord>,
    mut requests: rtrb::Consumer<RequestRecord>,
    plans: mpsc::Receiver<serde_json::Value>,
    rt_finished: &AtomicBool,
) -> Result<(), String> {
    loop {
        let mut n = 0;
        while let Ok(t) = ticks.pop() {
            // Requests travel in tick order; one whose tick was dropped from the ring is
            // dropped with it.
            let mut request = None;
            if t.has_request {
                while let Ok(r) = requests.pop() {
                    if r.sequence >= t.feedback.sequence {
                        request = Some(r.request);
                        break;
                    }
                }
            }
            rec.tick(&t, request.as_ref())?;
            n += 1;
        }
        while let Ok(p) = plans.try_recv() {
            rec.plan(wall_ns(), &p)?;
        }
        if n == 0 {
            if rt_finished.load(Ordering::Acquire) && ticks.is_empty() {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    rec.finish()
}
