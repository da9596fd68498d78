//! `ffd serve`: the daemon. One iceoryx2 node, four threads, a module each:
//!
//! * [`rt`]: waits for each `BusFeedback` (the bus timeout by the daemon's own clock),
//!   validates it, ticks ffctl, publishes the `BusCommand` and the `HandState`, hands its
//!   state to the control and planner threads and its tick to the recorder. Nothing in its
//!   loop allocates, locks or logs; it talks to the others through lock-free rings (rtrb)
//!   and atomics.
//! * [`control`]: the request-response server with the control lease; PLAN goes to the
//!   planner and is answered when done, motion requests go to the RT ring.
//! * [`planner`]: ffgrasp's alternating optimisation for PLAN, and while a grasp is held the
//!   force LP re-solved for the current gravity with the contacts fixed (≥ 50 Hz), its forces
//!   handed to the RT ring.
//! * [`recorder`]: MCAP (the format is [`crate::record`]'s).
//!
//! This module starts them ([`run_until`]). The main thread answers systemd (READY, STATUS, WATCHDOG fed by the RT loop's progress)
//! and turns SIGINT/SIGTERM into a clean stop: the controller goes to its safe state, the
//! last commands reach the bus, the recording is finished.

mod closed_loop;
pub mod config;
mod control;
mod error;
mod planner;
mod recorder;
mod rt;
pub mod timing;
pub mod wire_map;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use ffctl::Controller;
use ffipc::{BusMaster, ControlServer, HandState, LoopStats, ServiceNames, StatePublisher};
use ffkin::HandModel;

use crate::record::{FileFormat, RequestRecord, StateSnapshot, TickRecord};
pub use config::DaemonConfig;
use control::ControlThread;
pub use error::DaemonError;
use planner::{PlanDone, PlannerJob, PlannerThread};
pub use recorder::RecorderReport;
use recorder::{FileSettings, PlanLog, RecorderThread};

use crate::foxglove;
use rt::{Rt, RtMessage, rt_setup};
pub use timing::LoopTiming;

/// Counters other threads add to the RT thread's statistics.
#[derive(Debug, Default)]
pub struct SharedCounters {
    /// Client requests the control server refused.
    pub bad_requests: AtomicU64,
    /// Requests the controller refused after the server passed them (the RT thread's count).
    pub controller_refused: AtomicU64,
    /// RT cycles run (the watchdog's heartbeat).
    pub cycles: AtomicU64,
    /// Phase of the last cycle.
    pub phase: AtomicU64,
    /// Set by an in-process owner (`ffd bench-loop`): the RT loop empties its timing
    /// histograms at its next cycle and clears the flag.
    pub restart_timing: AtomicBool,
    /// Set by the recorder when a file begins: the RT loop hands it the controller's state
    /// at its next cycle and clears the flag.
    pub snapshot_wanted: AtomicBool,
    /// Ticks the live view's ring had no room for (its thread behind).
    pub live_drops: AtomicU64,
    /// Lockstep: the planner has answered every due re-solve of a cycle stamped below this
    /// (ns; the RT thread waits for it).
    pub resolved_stamp: AtomicU64,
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
    /// `[planner] database`, loaded; the parts it left out (one line each).
    database: (planner::PlanDatabase, Vec<String>),
}

impl Daemon {
    /// Reads and checks the configuration (`None`: the defaults) and its text.
    pub fn read_config(config_path: Option<&Path>) -> Result<(DaemonConfig, String), DaemonError> {
        match config_path {
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|source| DaemonError::Read {
                    path: p.to_path_buf(),
                    source,
                })?;
                let config = DaemonConfig::parse(&text, &p.display().to_string())
                    .map_err(DaemonError::Config)?;
                Ok((config, text))
            }
            None => Ok((DaemonConfig::default(), String::new())),
        }
    }

    /// From a parsed configuration and its text (kept in recordings).
    pub fn from_config(config: DaemonConfig, config_text: String) -> Result<Self, DaemonError> {
        let hand_urdf = if config.hand.as_os_str().is_empty() {
            ffkin::DEFAULT_URDF.to_string()
        } else {
            std::fs::read_to_string(&config.hand).map_err(|source| DaemonError::Read {
                path: config.hand.clone(),
                source,
            })?
        };
        let hand = HandModel::from_urdf_str(&hand_urdf)?;
        let database = if config.planner.database.as_os_str().is_empty() {
            Default::default()
        } else {
            let settings = config.planner.planner_settings(&config.controller);
            planner::PlanDatabase::load(&config.planner.database, &hand, &settings)?
        };
        Ok(Self {
            config,
            config_text,
            hand_urdf,
            hand,
            database,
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
    /// The recording's (first) file, if any.
    pub recording: Option<PathBuf>,
    /// What the recorder did: its files, drops, whether it stopped early.
    pub recorder: Option<RecorderReport>,
    /// Period error and latency histograms of the RT loop.
    pub timing: LoopTiming,
    /// The loop's statistics at the end.
    pub stats: LoopStats,
    /// What the live view did, when it ran (one line).
    pub live: Option<String>,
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
pub fn run(daemon: Daemon) -> Result<ServeReport, DaemonError> {
    run_until(daemon, InProcess::default())
}

/// Runs the daemon until SIGINT/SIGTERM or until `stop` is set (an in-process daemon, as
/// `ffd bench-loop` runs it).
pub fn run_until(daemon: Daemon, owner: InProcess<'_>) -> Result<ServeReport, DaemonError> {
    let cfg = daemon.config.clone();
    let names = ServiceNames::new(&cfg.prefix)?.with_limits(cfg.ipc.limits());
    let (node, cleaned) = ffipc::node("ffd", ffipc::Signals::Handle)?;
    if cleaned > 0 {
        eprintln!("ffd: removed the shared memory of {cleaned} dead process(es)");
    }
    let bus = BusMaster::new(&node, &names)?;
    let state_pub = StatePublisher::new(&node, &names)?;
    let server = ControlServer::new(&node, &names)?;
    let controller_config = cfg.controller_config().map_err(DaemonError::Config)?;
    let controller = Controller::new(&daemon.hand, controller_config)?;
    if !cfg.planner.database.as_os_str().is_empty() {
        let ((planned, refused), left_out) = (daemon.database.0.len(), &daemon.database.1);
        eprintln!(
            "ffd: grasp database {}: {planned} plans, {refused} refusals served{}",
            cfg.planner.database.display(),
            if left_out.is_empty() {
                String::new()
            } else {
                format!("; left out (PLAN plans them): {}", left_out.join("; "))
            }
        );
    }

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
        let r = &cfg.recording;
        let settings = FileSettings {
            base_path: recording_path(&r.path),
            max_file_bytes: r.max_file_mb * 1_000_000,
            keep_files: r.keep_files,
            min_free_bytes: r.min_free_mb * 1_000_000,
            format: FileFormat {
                chunk_bytes: r.chunk_bytes,
                decimation: r.decimation,
                zstd_level: r.zstd_level,
            },
            config_text: daemon.config_text.clone(),
            hand_urdf: daemon.hand_urdf.clone(),
        };
        let path = settings.path_of(1);
        let rec = settings.create(&path)?;
        Some((path, (settings, rec)))
    };
    let recording_path = recording.as_ref().map(|(p, _)| p.clone());
    // The live view's socket, bound before any thread starts (a taken port fails the start).
    let live = match cfg.foxglove.address().map_err(DaemonError::Config)? {
        Some(addr) => {
            let listener = foxglove::live::bind(addr).map_err(|source| DaemonError::Listen {
                addr: addr.to_string(),
                source,
            })?;
            if let Ok(a) = listener.local_addr() {
                eprintln!("ffd: foxglove live view on ws://{a}");
            }
            Some(listener)
        }
        None => None,
    };
    let live_every = ((1.0 / (cfg.foxglove.rate_hz * cfg.bus.period_s)).round() as u64).max(1);
    let (live_tick_tx, live_tick_rx) = rtrb::RingBuffer::<TickRecord>::new(64);
    let (live_plan_tx, live_plan_rx) = mpsc::channel::<Arc<foxglove::PlanScene>>();
    let live_counters = Arc::new(foxglove::live::LiveCounters::default());
    let scene = || foxglove::Scene::new(&daemon.hand_urdf).map_err(DaemonError::Config);

    let stop = Arc::new(AtomicBool::new(false));
    let counters = Arc::new(SharedCounters::default());
    let (ctl_tx, ctl_rx) = rtrb::RingBuffer::<RtMessage>::new(256);
    let (plan_tx, plan_rx) = rtrb::RingBuffer::<RtMessage>::new(256);
    let (tick_tx, tick_rx) = rtrb::RingBuffer::<TickRecord>::new(cfg.recording.queue_capacity);
    let (req_tx, req_rx) = rtrb::RingBuffer::<RequestRecord>::new(256);
    let (snap_tx, snap_rx) = rtrb::RingBuffer::<StateSnapshot>::new(2);
    // The first file begins with the state before the first tick.
    counters
        .snapshot_wanted
        .store(recording.is_some(), Ordering::Release);
    // The RT thread's state for the control and planner threads: 64 cycles of slack.
    let (control_status_tx, control_status_rx) = rtrb::RingBuffer::<HandState>::new(64);
    let (planner_status_tx, planner_status_rx) = rtrb::RingBuffer::<HandState>::new(64);
    let (due_tx, due_rx) = rtrb::RingBuffer::<HandState>::new(4);
    let (job_tx, job_rx) = mpsc::channel::<PlannerJob>();
    let (done_tx, done_rx) = mpsc::channel::<PlanDone>();
    let (plan_log_tx, plan_log_rx) = mpsc::channel::<PlanLog>();
    let recorder_scene = scene()?;
    let live_scene = scene()?;
    let rt_finished = Arc::new(AtomicBool::new(false));

    let live_on = live.is_some();
    let (node_ref, names_ref) = (&node, &names);
    let (timing, stats, recorder) = std::thread::scope(
        |scope| -> Result<(LoopTiming, LoopStats, Option<RecorderReport>), DaemonError> {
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
                            status_out: [control_status_tx, planner_status_tx],
                            inbox: [ctl_rx, plan_rx],
                            ticks: recording_on.then_some(tick_tx),
                            requests: recording_on.then_some(req_tx),
                            snapshots: recording_on.then_some(snap_tx),
                            live: live_on.then_some((live_tick_tx, live_every)),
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
                            lockstep_due: due_tx,
                            resolve_period_ns: ((1e9 / cfg.planner.replan_hz).round() as u64)
                                .max(1),
                            next_resolve_ns: 0,
                            awaiting_resolve: None,
                            stop: stop.clone(),
                        };
                        let r = rt.run(&stop);
                        finished.store(true, Ordering::Release);
                        r.map(|()| (rt.timing, rt.stats))
                    })
                    .map_err(|source| DaemonError::Spawn { name: "RT", source })?
            };
            let control = {
                let stop = stop.clone();
                let counters = counters.clone();
                let cfg = cfg.clone();
                std::thread::Builder::new()
                    .name("ffd-control".into())
                    .spawn_scoped(scope, move || {
                        ControlThread {
                            server: &server,
                            status: control_status_rx,
                            to_rt: ctl_tx,
                            jobs: job_tx,
                            done: done_rx,
                            plan_log: plan_log_tx,
                            live_plans: live_on.then_some(live_plan_tx),
                            counters: &counters,
                            cfg: &cfg,
                        }
                        .run(&stop)
                    })
                    .map_err(|source| DaemonError::Spawn {
                        name: "control",
                        source,
                    })?
            };
            let planner = {
                let stop = stop.clone();
                let cfg = cfg.clone();
                let hand = &daemon.hand;
                let database = &daemon.database.0;
                let counters = counters.clone();
                std::thread::Builder::new()
                    .name("ffd-planner".into())
                    .spawn_scoped(scope, move || {
                        PlannerThread {
                            hand,
                            cfg: &cfg,
                            database,
                            status: planner_status_rx,
                            lockstep_due: due_rx,
                            counters: &counters,
                            jobs: job_rx,
                            done: done_tx,
                            to_rt: plan_tx,
                        }
                        .run(&stop)
                    })
                    .map_err(|source| DaemonError::Spawn {
                        name: "planner",
                        source,
                    })?
            };
            let recorder = recording.map(|(_, (settings, first))| {
                let finished = rt_finished.clone();
                let counters = &counters;
                std::thread::Builder::new()
                    .name("ffd-recorder".into())
                    .spawn_scoped(scope, move || {
                        RecorderThread {
                            settings,
                            first,
                            ticks: tick_rx,
                            requests: req_rx,
                            snapshots: snap_rx,
                            plans: plan_log_rx,
                            counters,
                            scene: recorder_scene,
                            truth: foxglove::TruthSource::new(node_ref, names_ref),
                        }
                        .run(&finished)
                    })
            });

            let live_thread = live.map(|listener| {
                let stop = stop.clone();
                let live_counters = live_counters.clone();
                std::thread::Builder::new()
                    .name("ffd-foxglove".into())
                    .spawn_scoped(scope, move || {
                        foxglove::live::LiveThread {
                            listener,
                            ticks: live_tick_rx,
                            plans: live_plan_rx,
                            scene: live_scene,
                            truth: foxglove::TruthSource::new(node_ref, names_ref),
                            viewer_queue: cfg.foxglove.viewer_queue,
                            counters: live_counters,
                        }
                        .run(&stop)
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
            let rt_result = rt.join().map_err(|_| DaemonError::Panicked("RT"))?;
            control
                .join()
                .map_err(|_| DaemonError::Panicked("control"))?;
            planner
                .join()
                .map_err(|_| DaemonError::Panicked("planner"))?;
            if let Some(t) = live_thread {
                t.map_err(|source| DaemonError::Spawn {
                    name: "foxglove",
                    source,
                })?
                .join()
                .map_err(|_| DaemonError::Panicked("foxglove"))?;
            }
            let recorder = match recorder {
                Some(r) => Some(
                    r.map_err(|source| DaemonError::Spawn {
                        name: "recorder",
                        source,
                    })?
                    .join()
                    .map_err(|_| DaemonError::Panicked("recorder"))?,
                ),
                None => None,
            };
            rt_result.map(|(timing, stats)| (timing, stats, recorder))
        },
    )?;
    let live_summary = cfg.foxglove.address().ok().flatten().map(|_| {
        format!(
            "{}, {} ticks dropped before the view's thread",
            live_counters.summary(),
            counters.live_drops.load(Ordering::Relaxed)
        )
    });
    Ok(ServeReport {
        recording: recording_path,
        recorder,
        timing,
        stats,
        live: live_summary,
    })
}
