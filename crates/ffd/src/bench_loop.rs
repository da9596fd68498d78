//! `ffd bench-loop`: the RT loop's timing on a real-time bus. The simulator runs in real time
//! as a child process, the daemon in this process (so that its histograms come back at the
//! end), a client plans and grasps the door mirror; once the grasp holds, the loop's timing
//! starts afresh and runs for `--seconds`. It reports, by the daemon's own monotonic clock,
//! the period error between the receipts of consecutive feedback frames and the latency from
//! a frame's receipt to its command's publish: percentiles, a histogram, deadline misses —
//! optionally on SCHED_FIFO, with competing CPU load, and with client load: `--subscribers`
//! clients reading every state and `--flooders` clients sending PINGs back to back, whose
//! round trips are measured too.

use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use clap::Args;
use ffipc::{Client, PlanRequest};

use crate::serve::timing::Histogram;
use crate::serve::{self, Daemon, DaemonConfig, InProcess, ServeReport};
use crate::{CliError, print_json};

/// `ffd bench-loop`.
#[derive(Debug, Args)]
pub struct BenchLoopArgs {
    /// How long to measure while the grasp holds, s.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Bus rate, Hz (250..=4000).
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// SCHED_FIFO priority for the daemon's RT thread and the simulator's bus loop (1..=99;
    /// root or RLIMIT_RTPRIO); 0 = the normal scheduler.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(i32).range(0..=99))]
    priority: i32,
    /// Busy threads competing for the CPUs while measuring.
    #[arg(long, default_value_t = 0)]
    load: usize,
    /// Clients that subscribe to the state and read every frame while measuring.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=48))]
    subscribers: u64,
    /// 0: each subscriber waits for every state (polling each millisecond, as
    /// `Client::wait_state` does); P > 0: it reads the newest state every P ms instead
    /// (a dashboard's way), to tell the pollers' wake-ups from the publish's fan-out.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=1000))]
    subscriber_period_ms: u64,
    /// Clients that send PING requests back to back while measuring (their round trips
    /// are reported).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=16))]
    flooders: u64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Histogram bin edges for the report, µs.
const EDGES_US: [u64; 10] = [10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 20000];

struct Sim(Child);

impl Drop for Sim {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(5) {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Runs the benchmark.
pub fn run(args: BenchLoopArgs) -> Result<(), CliError> {
    if !(args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 3600.0) {
        return Err(CliError::input("--seconds must be in (0, 3600]"));
    }
    if !(250.0..=4000.0).contains(&args.rate) {
        return Err(CliError::input("--rate must be in 250..=4000 Hz"));
    }
    let prefix = format!("ffbench_{}", std::process::id());
    let exe = std::env::current_exe()
        .map_err(|e| CliError::input(format!("cannot find this program: {e}")))?;
    let sim = Sim(Command::new(exe)
        .args([
            "sim",
            "--prefix",
            &prefix,
            "--rate-hz",
            &args.rate.to_string(),
            "--priority",
            &args.priority.to_string(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| CliError::input(format!("cannot start the simulator: {e}")))?);
    let mut config = DaemonConfig {
        prefix: prefix.clone(),
        ..DaemonConfig::default()
    };
    config.bus.period_s = 1.0 / args.rate;
    config.bus.deadline_s = config.bus.deadline_s.min(0.5 / args.rate);
    config.rt.priority = args.priority;
    config.check().map_err(CliError::input)?;
    let daemon =
        Daemon::from_config(config, String::new()).map_err(|e| CliError::input(e.to_string()))?;

    let stop = AtomicBool::new(false);
    let restart = AtomicBool::new(false);
    let load_stop = AtomicBool::new(false);
    let (report, drive) = std::thread::scope(|scope| {
        let served = scope.spawn(|| {
            serve::run_until(
                daemon,
                InProcess {
                    stop: Some(&stop),
                    restart_timing: Some(&restart),
                },
            )
        });
        let drive = hold_and_measure(&prefix, &args, &restart, &load_stop, scope);
        stop.store(true, Ordering::Release);
        load_stop.store(true, Ordering::Release);
        let report = served.join().map_err(|_| "the daemon panicked".to_string());
        (report, drive)
    });
    drop(sim);
    let clients = drive?;
    let report = report
        .and_then(|r| r.map_err(|e| e.to_string()))
        .map_err(CliError::domain)?;
    print_report(&args, &report, &clients)
}

/// What the client load saw.
#[derive(Default)]
struct ClientLoad {
    /// PING round trips of the flooders.
    round_trip: Histogram,
    /// Requests that failed (timeouts, errors).
    failed_requests: u64,
    /// States the subscribers read.
    states_read: u64,
}

/// Starts the subscribers and flooders; each runs until `stop` and hands back what it saw.
fn client_load<'s>(
    prefix: &'s str,
    args: &BenchLoopArgs,
    stop: &'s AtomicBool,
    scope: &'s std::thread::Scope<'s, '_>,
) -> Result<Vec<std::thread::ScopedJoinHandle<'s, ClientLoad>>, CliError> {
    let mut handles = Vec::new();
    for k in 0..args.subscribers + args.flooders {
        let flooder = k >= args.subscribers;
        let client = Client::builder()
            .prefix(prefix)
            .client_id(1000 + k)
            .timeout(Duration::from_secs(1))
            .connect()
            .map_err(|e| CliError::domain(format!("bench-loop: load client {k}: {e}")))?;
        let period = Duration::from_millis(args.subscriber_period_ms);
        // Named, so that a profile (perf) tells the load from the daemon's threads.
        let name = if flooder {
            "bench-flooder"
        } else {
            "bench-reader"
        };
        let spawned =
            std::thread::Builder::new()
                .name(name.into())
                .spawn_scoped(scope, move || {
                    let mut seen = ClientLoad::default();
                    while !stop.load(Ordering::Relaxed) {
                        if flooder {
                            let t = Instant::now();
                            match client.ping() {
                                Ok(_) => seen.round_trip.record(t.elapsed().as_nanos() as u64),
                                Err(_) => seen.failed_requests += 1,
                            }
                        } else if period.is_zero() {
                            if client.wait_state(Duration::from_millis(100)).is_ok() {
                                seen.states_read += 1;
                            }
                        } else {
                            if let Ok(Some(_)) = client.state() {
                                seen.states_read += 1;
                            }
                            std::thread::sleep(period);
                        }
                    }
                    seen
                });
        handles
            .push(spawned.map_err(|e| CliError::domain(format!("bench-loop: load thread: {e}")))?);
    }
    Ok(handles)
}

/// Plans, grasps, waits for Hold, restarts the timing, adds the load and waits `--seconds`.
fn hold_and_measure<'s>(
    prefix: &'s str,
    args: &BenchLoopArgs,
    restart: &AtomicBool,
    load_stop: &'s AtomicBool,
    scope: &'s std::thread::Scope<'s, '_>,
) -> Result<ClientLoad, CliError> {
    let fail = |e: String| CliError::domain(format!("bench-loop: {e}"));
    let client = Client::builder()
        .prefix(prefix)
        .timeout(Duration::from_secs(5))
        .plan_timeout(Duration::from_secs(120))
        .connect_within(Duration::from_secs(30))
        .map_err(|e| fail(e.to_string()))?;
    client.acquire_lease().map_err(|e| fail(e.to_string()))?;
    let plan = client
        .plan(&PlanRequest::named("door_mirror").map_err(|e| fail(e.to_string()))?)
        .map_err(|e| fail(e.to_string()))?;
    // The arm's part: the part seated where the plan wants it.
    let (node, _) = ffipc::node(&format!("{prefix}_arm"), ffipc::Signals::Leave)
        .map_err(|e| fail(e.to_string()))?;
    let names = ffipc::ServiceNames::new(prefix).map_err(|e| fail(e.to_string()))?;
    let sim = ffipc::SimControl::connect_within(
        &node,
        &names,
        Duration::from_secs(5),
        Duration::from_secs(30),
    )
    .map_err(|e| fail(format!("the simulator's control: {e}")))?;
    sim.seat(plan.object_position_mm, plan.object_rotation_wxyz)
        .map_err(|e| fail(format!("the simulator could not seat the part: {e}")))?;
    client
        .grasp(plan.plan_id)
        .map_err(|e| fail(e.to_string()))?;
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        let s = client
            .wait_state(Duration::from_secs(5))
            .map_err(|e| fail(e.to_string()))?;
        if s.phase == ffipc::phase::HOLD {
            break;
        }
        if s.phase == ffipc::phase::FAULT {
            return Err(fail(format!(
                "the grasp faulted: {}",
                ffipc::reason::name(s.reason)
            )));
        }
        if Instant::now() > until {
            return Err(fail("no Hold within 60 s".into()));
        }
    }
    let load_clients = client_load(prefix, args, load_stop, scope)?;
    restart.store(true, Ordering::Release);
    for _ in 0..args.load {
        scope.spawn(move || {
            let mut x = 0u64;
            while !load_stop.load(Ordering::Relaxed) {
                x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
            }
        });
    }
    std::thread::sleep(Duration::from_secs_f64(args.seconds));
    let s = client
        .wait_state(Duration::from_secs(5))
        .map_err(|e| fail(e.to_string()))?;
    load_stop.store(true, Ordering::Release);
    let mut clients = ClientLoad::default();
    for h in load_clients {
        let seen = h
            .join()
            .map_err(|_| fail("a load client panicked".into()))?;
        clients.round_trip.merge(&seen.round_trip);
        clients.failed_requests += seen.failed_requests;
        clients.states_read += seen.states_read;
    }
    if s.phase != ffipc::phase::HOLD {
        return Err(fail(format!(
            "the grasp did not hold through the measurement: {} ({}); silent-bus ticks {}, sequence gaps {}, deadline misses {}, largest period error {:.1} ms",
            ffipc::phase::name(s.phase),
            ffipc::reason::name(s.reason),
            s.stats.stale_frames,
            s.stats.sequence_gaps,
            s.stats.deadline_misses,
            s.stats.max_jitter_ns as f64 * 1e-6
        )));
    }
    Ok(clients)
}

fn print_report(args: &BenchLoopArgs, r: &ServeReport, c: &ClientLoad) -> Result<(), CliError> {
    let edges: Vec<u64> = EDGES_US.iter().map(|e| e * 1000).collect();
    let deadline_ns = ((0.0005f64).min(0.5 / args.rate) * 1e9) as u64;
    let j = serde_json::json!({
        "seconds": args.seconds,
        "rate_hz": args.rate,
        "scheduler": if r.stats.rt_priority > 0 { format!("SCHED_FIFO {}", r.stats.rt_priority) } else { "normal".to_string() },
        "load_threads": args.load,
        "latency": r.timing.latency.summary_json(),
        "period_error": r.timing.period_error.summary_json(),
        "deadline_us": deadline_ns as f64 * 1e-3,
        "latency_over_deadline": r.timing.latency.at_least(deadline_ns + 1),
        "period_error_over_one_period": r.timing.period_error.at_least((1e9 / args.rate) as u64),
        "histogram": {
            "edges_us": EDGES_US,
            "latency": r.timing.latency.bins(&edges),
            "period_error": r.timing.period_error.bins(&edges),
        },
        "silent_bus_ticks": r.stats.stale_frames,
        "sequence_gaps": r.stats.sequence_gaps,
        "deadline_misses": r.stats.deadline_misses,
        "clients": {
            "subscribers": args.subscribers,
            "subscriber_period_ms": args.subscriber_period_ms,
            "flooders": args.flooders,
            "states_read": c.states_read,
            "requests": c.round_trip.count(),
            "failed_requests": c.failed_requests,
            "round_trip": c.round_trip.summary_json(),
        },
    });
    if args.json {
        return print_json(&j);
    }
    println!(
        "bench-loop: {} s of Hold at {} Hz, {}, {} load threads",
        args.seconds, args.rate, j["scheduler"], args.load
    );
    for (name, h) in [
        (
            "latency (feedback received → command published)",
            &r.timing.latency,
        ),
        (
            "period error (|receipt interval − period|)",
            &r.timing.period_error,
        ),
    ] {
        println!(
            "  {name}: {} samples, p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
            h.count(),
            h.percentile_ns(0.5) as f64 * 1e-3,
            h.percentile_ns(0.99) as f64 * 1e-3,
            h.percentile_ns(0.999) as f64 * 1e-3,
            h.max_ns() as f64 * 1e-3
        );
        let bins = h.bins(&edges);
        let mut lo = 0;
        for (k, c) in bins.iter().enumerate() {
            let hi = EDGES_US.get(k).map_or("∞".to_string(), |e| e.to_string());
            println!("    [{lo:>5}, {hi:>5}) µs {c}");
            lo = EDGES_US.get(k).copied().unwrap_or(0);
        }
    }
    println!(
        "  latency over the {:.0} µs deadline: {}; silent-bus ticks {}; sequence gaps {}",
        deadline_ns as f64 * 1e-3,
        j["latency_over_deadline"],
        r.stats.stale_frames,
        r.stats.sequence_gaps
    );
    if args.subscribers + args.flooders > 0 {
        let h = &c.round_trip;
        println!(
            "  clients: {} subscribers read {} states; {} flooders: {} pings, {} failed, round trip p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
            args.subscribers,
            c.states_read,
            args.flooders,
            h.count(),
            c.failed_requests,
            h.percentile_ns(0.5) as f64 * 1e-3,
            h.percentile_ns(0.99) as f64 * 1e-3,
            h.percentile_ns(0.999) as f64 * 1e-3,
            h.max_ns() as f64 * 1e-3
        );
    }
    Ok(())
}
