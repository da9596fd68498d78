//! `ffd demo`: the paper's §5 experiment end to end on the simulator. Starts the simulator
//! and the daemon (this binary's `sim` and `serve`) under a private service prefix, then, as
//! a client and as the arm, plans the door-mirror grasp, grasps, lifts, rotates and banks the
//! part (the simulator's scenario), holds, puts it back and releases, and sums up.

mod children;
mod pacer;
mod progress;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use clap::Args;
use ffipc::{Client, HandState, PlanRequest, ServiceNames, SimControl, SimTruth, TruthSubscriber};

use children::{Children, spawn};
use pacer::Pacer;
use progress::{Figures, Progress, Step, norm, stamp_s};

use crate::{CliError, print_json};
use ffipc::{phase::name as phase_name, reason::name as reason_name};

/// `ffd demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Print the summary as one JSON object (the last line of stdout).
    #[arg(long)]
    json: bool,
    /// Write the daemon's MCAP recording here (default: a file in the temporary directory).
    #[arg(long, conflicts_with = "no_recording")]
    recording: Option<PathBuf>,
    /// Record nothing (the pick benchmark's trials).
    #[arg(long)]
    no_recording: bool,
    /// The arm's motion (TOML, as config/scenarios/pick_rotate_bank.toml; default built in).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Object model: a shipped part's name (door_mirror, bracket, cylinder) or a TOML file.
    #[arg(long, default_value = "door_mirror")]
    object: String,
    /// A fault for the simulator to inject, as `ffd sim --fault` takes it (repeatable): the
    /// summary then says which phase it ended and why.
    #[arg(long = "fault", value_name = "SPEC")]
    faults: Vec<String>,
    /// Run the bus in lockstep instead of real time: deterministic at any speed (the demo
    /// holds the bus every 10 ms of bus time to sample it and to act as the arm, and the
    /// daemon's re-solves for gravity fall on bus time), on the normal scheduler.
    #[arg(long)]
    lockstep: bool,
    /// Lockstep: bus time at most this many times as fast as the wall clock (0: as fast as
    /// the machine allows).
    #[arg(long, default_value_t = 2.0)]
    max_speed: f64,
    /// Service prefix (default: a private one per run).
    #[arg(long)]
    prefix: Option<String>,
    /// Give up after this much wall time, s.
    #[arg(long, default_value_t = 300.0)]
    timeout_s: f64,
    /// Every half second of bus time, print each finger's estimated, reference and true
    /// (simulator) force.
    #[arg(long)]
    verbose: bool,
    /// Write the simulator's truth here as JSON lines, one per 10 ms of bus time: the bus and
    /// scenario time, the phase, the part's pose, each pad's force on it (hand frame, N) with
    /// the daemon's reference and estimate, the sliding at each pad and gravity (docs/mujoco.md
    /// compares it with MuJoCo).
    #[arg(long, value_name = "PATH")]
    truth: Option<PathBuf>,
    /// Serve the daemon's live 3D view to Foxglove on this address, as 127.0.0.1:8765 (open
    /// it in Foxglove: Open connection, Foxglove WebSocket; docs/foxglove.md).
    #[arg(long, value_name = "ADDR")]
    foxglove: Option<String>,
    /// Seed of the simulator's effort noise (as `ffd sim --seed`).
    #[arg(long)]
    sim_seed: Option<u64>,
    /// How the true world differs from the plan's (passed to the simulator).
    #[command(flatten)]
    world: ffsim::cli::WorldArgs,
    /// The simulator's physics: ffsim's own, or MuJoCo's (as `ffd sim --physics`; needs a
    /// Python with the mujoco package, docs/mujoco.md).
    #[arg(long, value_enum, default_value_t = ffsim::PhysicsKind::Ffsim)]
    physics: ffsim::PhysicsKind,
}

/// Bus time between two lines of `--truth`, s.
const TRUTH_EVERY_S: f64 = 0.01;

/// One line of `--truth`.
fn truth_line(t_s: f64, scenario_s: Option<f64>, s: &HandState, tr: &SimTruth) -> String {
    serde_json::json!({
        "t_s": t_s,
        "scenario_s": scenario_s,
        "phase": phase_name(s.phase),
        "on_seat": tr.on_seat != 0,
        "contact_mask": tr.contact_mask,
        "object_position_mm": tr.object_position_mm,
        "object_rotation_wxyz": tr.object_rotation_wxyz,
        "contact_force_hand": tr.contact_force_hand,
        "pressure_centre_hand_mm": tr.pressure_centre_hand_mm,
        "contact_moment_hand_nmm": tr.contact_moment_hand_nmm,
        "force_ref_hand": s.force_ref_hand,
        "force_mean_hand": s.force_mean_hand,
        "slip_mm": tr.slip_mm,
        "gravity_hand_mps2": tr.gravity_hand_mps2,
    })
    .to_string()
}

/// The built-in scenario's segments (name, start, end in scenario time).
const SEGMENTS: [(&str, f64, f64); 7] = [
    ("lift", 0.0, 2.0),
    ("hold lifted", 2.0, 3.0),
    ("rotate", 3.0, 6.0),
    ("hold rotated", 6.0, 7.0),
    ("bank", 7.0, 10.0),
    ("hold banked", 10.0, 12.0),
    ("turn back and put down", 12.0, 18.0),
];

/// Which phases the least margin covers, and why not the others.
const MARGIN_COVERS: &str = "Hold, from 1 s after it began through the lift, rotation and bank until the lifted part touches its seat again: before that the force loop is still converging on the references (Squeeze, the first second of Hold); once the part is back on its seat the seat carries it and pushes it into the fingers, a load the force LP does not know of (reported as put_down_min_margin, not judged); Release ramps the forces to zero on purpose";

/// How long the demo waits for its children's services, and each try at them.
const START_WITHIN: Duration = Duration::from_secs(30);
const CONNECT_TRY: Duration = Duration::from_millis(200);

/// How often the demo renews its control lease when it has sent nothing else (well inside the
/// shipped 30 s `lease_timeout_s`).
const LEASE_RENEW: Duration = Duration::from_secs(2);

/// The SCHED_FIFO priority the demo asks for its RT threads where the user may have it.
const DEMO_RT_PRIORITY: i32 = 50;

/// The most the held part may move in the hand from where it settled (1 s into Hold) while
/// held, mm (simulator truth): the force loop leaves the net part of its error alone, so the
/// part does not walk (ffctl::internal_part).
const MAX_DRIFT_MM: f64 = 5.0;

fn scheduler_name(priority: u64) -> String {
    if priority > 0 {
        format!("SCHED_FIFO {priority}")
    } else {
        "normal".into()
    }
}

/// Runs the demo.
pub fn run(args: DemoArgs) -> Result<(), CliError> {
    let exe = std::env::current_exe()
        .map_err(|e| CliError::input(format!("cannot find this program: {e}")))?;
    // The part: the simulator loads it (a name or a file), the daemon plans it by name from
    // the file's directory (or, for a name, its library with the shipped parts behind it).
    let model = ffgrasp::ObjectModel::resolve(&args.object, None)
        .map_err(|e| CliError::input(e.to_string()))?;
    let (object, objects_dir) = if model.path.starts_with("<shipped>") {
        (args.object.clone(), None)
    } else {
        let file = model
            .path
            .canonicalize()
            .map_err(|e| CliError::input(format!("{}: {e}", model.path.display())))?;
        let dir = file.parent().unwrap_or(Path::new(".")).to_path_buf();
        (file.display().to_string(), Some(dir))
    };
    let object_name = match &objects_dir {
        Some(_) => Path::new(&object)
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("door_mirror")
            .to_string(),
        None => object.clone(),
    };
    let prefix = args
        .prefix
        .clone()
        .unwrap_or_else(|| format!("ffdemo_{}", std::process::id()));
    ServiceNames::new(&prefix).map_err(|e| CliError::input(e.to_string()))?;
    let tmp = std::env::temp_dir();
    let recording = args
        .recording
        .clone()
        .unwrap_or_else(|| tmp.join(format!("ffd-demo-{}.mcap", std::process::id())));
    let config = tmp.join(format!("ffd-demo-{}.toml", std::process::id()));
    // The shipped configuration's bus timeout in real time. A lockstep bus runs at the
    // machine's pace (one simulator step between two frames, however long the machine takes):
    // there the longest timeout the configuration allows.
    let mut text = format!("prefix = {prefix:?}\n");
    if let Some(dir) = &objects_dir {
        text += &format!("objects = {:?}\n", dir.display().to_string());
    }
    if args.lockstep {
        text += "[bus]\ntimeout_s = 1.0\n";
    }
    if let Some(addr) = &args.foxglove {
        text += &format!("[foxglove]\nlisten = {addr:?}\n");
        eprintln!(
            "ffd demo: the live 3D view is on ws://{addr} (Foxglove: Open connection, Foxglove WebSocket)"
        );
    }
    if !args.no_recording {
        text += &format!(
            "[recording]\npath = {:?}\n",
            recording.display().to_string()
        );
    }
    // SCHED_FIFO for the RT threads of the daemon and the simulator where the user may have
    // it (root, or RLIMIT_RTPRIO); the summary says which they got.
    // A lockstep bus has no deadline: its threads stay on the normal scheduler, where they
    // leave the planner its share of the cores.
    let sim_priority = if args.lockstep {
        0
    } else {
        ffipc::sched::fifo_priority_allowed().min(DEMO_RT_PRIORITY)
    };
    if sim_priority > 0 {
        text += &format!("[rt]\npriority = {sim_priority}\n");
    }
    std::fs::write(&config, text)
        .map_err(|e| CliError::input(format!("{}: {e}", config.display())))?;
    let mut sim_args = vec![
        "sim".to_string(),
        "--prefix".into(),
        prefix.clone(),
        "--object".into(),
        object.clone(),
    ];
    if let Some(s) = &args.scenario {
        sim_args.extend(["--scenario".into(), s.display().to_string()]);
    }
    if args.lockstep {
        sim_args.extend(["--lockstep".into(), "--paused".into()]);
        sim_args.extend(["--max-speed".into(), args.max_speed.to_string()]);
    }
    sim_args.extend(args.world.to_args());
    sim_args.extend(["--physics".into(), physics_name(args.physics).into()]);
    if let Some(seed) = args.sim_seed {
        sim_args.extend(["--seed".into(), seed.to_string()]);
    }
    sim_args.extend(["--priority".into(), sim_priority.to_string()]);
    for f in &args.faults {
        sim_args.extend(["--fault".into(), f.clone()]);
    }
    let sim_log = tmp.join(format!("ffd-demo-{}-sim.log", std::process::id()));
    let serve_log = tmp.join(format!("ffd-demo-{}-serve.log", std::process::id()));
    let mut children = Children(Vec::new());
    children.0.push(("sim", spawn(&exe, &sim_args, &sim_log)?));
    children.0.push((
        "serve",
        spawn(
            &exe,
            &[
                "serve".into(),
                "--config".into(),
                config.display().to_string(),
            ],
            &serve_log,
        )?,
    ));
    let result = drive(
        &args,
        &prefix,
        &object_name,
        &mut children,
        &recording,
        sim_priority,
    );
    let _ = std::fs::remove_file(&config);
    if result.is_err() {
        for log in [&serve_log, &sim_log] {
            if let Ok(text) = std::fs::read_to_string(log) {
                for line in text
                    .lines()
                    .rev()
                    .take(3)
                    .collect::<Vec<_>>()
                    .into_iter()
                    .rev()
                {
                    eprintln!("  {}: {line}", log.display());
                }
            }
        }
    }
    drop(children);
    // The children's logs stay only where they explain a failure (named above).
    if result.is_ok() {
        let _ = std::fs::remove_file(&serve_log);
        let _ = std::fs::remove_file(&sim_log);
    }
    result
}

fn drive(
    args: &DemoArgs,
    prefix: &str,
    object: &str,
    children: &mut Children,
    recording: &Path,
    sim_priority: i32,
) -> Result<(), CliError> {
    let wall = Instant::now();
    let deadline = wall + Duration::from_secs_f64(args.timeout_s);
    let fail = |what: String| CliError::domain(what);
    let (node, _) = ffipc::node(
        &format!("ffd-demo-{}", std::process::id()),
        ffipc::Signals::Handle,
    )
    .map_err(|e| fail(e.to_string()))?;
    let names = ServiceNames::new(prefix).map_err(|e| fail(e.to_string()))?;
    // The daemon and the simulator need a moment to start: connect with retries, for as long
    // as both live.
    let client = children.connect("the daemon", START_WITHIN, || {
        Client::builder()
            .prefix(prefix)
            .timeout(Duration::from_secs(5))
            .plan_timeout(Duration::from_secs(120))
            .connect_within(CONNECT_TRY)
    })?;
    let sim = children.connect("the simulator", START_WITHIN, || {
        SimControl::connect_within(&node, &names, Duration::from_secs(5), CONNECT_TRY)
    })?;
    let truth = TruthSubscriber::new(&node, &names).map_err(|e| fail(e.to_string()))?;
    let mut progress = Progress {
        steps: Vec::new(),
        json: args.json,
    };
    if !args.json {
        println!(
            "ffd demo: the {object} on the simulator (prefix {prefix}, {} bus)",
            if args.lockstep {
                "lockstep"
            } else {
                "real-time"
            }
        );
    }
    let mut bad = 0u64;
    let mut pacer = if args.lockstep {
        Pacer::Lockstep { next_step: 0 }
    } else {
        Pacer::Free
    };
    client.acquire_lease().map_err(|e| fail(e.to_string()))?;
    // The lease lapses after `lease_timeout_s` of the daemon's clock without a
    // request; a lockstep pick on a slow or loaded machine can spend that long between two
    // (MuJoCo takes a minute to Hold under load): the demo keeps it with a ping.
    let mut lease_renewed = Instant::now();
    let first = match pacer.first(&client, &sim, &truth, &mut bad).map_err(fail)? {
        Some(s) => s,
        None => client
            .wait_state(Duration::from_secs(10))
            .map_err(|e| fail(e.to_string()))?,
    };
    progress.begin("plan", stamp_s(&first));
    // On a lockstep bus the bus stands still while PLAN is in flight.
    let t_plan = Instant::now();
    let plan = client
        .plan(&PlanRequest::named(object).map_err(|e| fail(e.to_string()))?)
        .map_err(|e| fail(e.to_string()))?;
    let plan_ms = t_plan.elapsed().as_secs_f64() * 1e3;
    if !args.json {
        println!(
            "             plan {}: d_min {:.2} N, ξ {:.1} N, ξ_eq {:.1} N, q_s ({:.1}, {:.1}) mm (PLAN's round trip {plan_ms:.0} ms)",
            plan.plan_id, plan.d_min, plan.xi, plan.xi_eq, plan.q_s_mm[0], plan.q_s_mm[1]
        );
    }
    // The arm brings the hand to the plan's pose (eq. 51): the part lies there in the world
    // as well as the world's seat error lets it.
    let planned_pose = pose_json(plan.object_position_mm, plan.object_rotation_wxyz);
    sim.seat(plan.object_position_mm, plan.object_rotation_wxyz)
        .map_err(|e| fail(format!("the simulator could not seat the part: {e}")))?;
    let mut true_pose_at_approach = serde_json::Value::Null;
    client
        .grasp(plan.plan_id)
        .map_err(|e| fail(e.to_string()))?;
    let mut fig = Figures {
        min_margin: f64::INFINITY,
        put_down_min_margin: f64::INFINITY,
        ..Figures::default()
    };
    let mut last_phase = u32::MAX;
    let mut hold_since: Option<f64> = None;
    let mut hold_pose: Option<[f64; 3]> = None;
    let mut hold_rotation: Option<[f64; 4]> = None;
    let mut slip_at_hold: Option<[f64; 4]> = None;
    let mut scenario_started = false;
    let mut segment = usize::MAX;
    let mut released = false;
    let mut sent_gravity = [f64::NAN; 3];
    // Bus time of the last orientation sent, s.
    let mut last_orientation_s = f64::NEG_INFINITY;
    let mut truth_log = match &args.truth {
        Some(path) => Some(std::io::BufWriter::new(
            std::fs::File::create(path)
                .map_err(|e| CliError::input(format!("cannot write {}: {e}", path.display())))?,
        )),
        None => None,
    };
    let mut next_truth_s = 0.0;
    let mut scenario_s: Option<f64> = None;
    let mut scenario_start_ns: Option<u64> = None;
    let mut scenario_length_s = f64::INFINITY;
    let mut outcome: Result<(), String> = Ok(());
    let mut next_report = 0.0;
    loop {
        if ffipc::termination_requested(&node) {
            outcome = Err("interrupted".into());
            break;
        }
        if Instant::now() > deadline {
            outcome = Err(format!("gave up after {} s", args.timeout_s));
            break;
        }
        if lease_renewed.elapsed() >= LEASE_RENEW {
            if let Err(e) = client.ping() {
                outcome = Err(format!("the daemon did not answer a ping: {e}"));
                break;
            }
            lease_renewed = Instant::now();
        }
        let s = match pacer.next(&client, &sim, &truth, fig.last_truth, &mut bad) {
            Ok((s, tr)) => {
                fig.last_truth = tr;
                s
            }
            Err(e) => {
                outcome = Err(e);
                break;
            }
        };
        let t = stamp_s(&s);
        if s.phase == ffipc::phase::APPROACH && true_pose_at_approach.is_null() {
            if let Some(tr) = &fig.last_truth {
                true_pose_at_approach = pose_json(tr.object_position_mm, tr.object_rotation_wxyz);
            }
        }
        if args.verbose && t >= next_report {
            next_report = t + 0.5;
            let tr = fig.last_truth.unwrap_or_default();
            let line: Vec<String> = (0..4)
                .map(|i| {
                    format!(
                        "f{i} est {:5.1} ref {:5.1} true {:5.1}{}",
                        norm(s.force_mean_hand[i]),
                        norm(s.force_ref_hand[i]),
                        norm(tr.contact_force_hand[i]),
                        if tr.contact_mask & (1 << i) != 0 {
                            "*"
                        } else {
                            " "
                        }
                    )
                })
                .collect();
            eprintln!(
                "  {t:8.3} s {:8} {} | d {:.2} slip {:.2}",
                phase_name(s.phase),
                line.join("  "),
                s.margin_min,
                tr.slip_mm.iter().cloned().fold(0.0, f64::max)
            );
            if std::env::var_os("FFD_DEMO_VECTORS").is_some() {
                for i in 0..4 {
                    let a = ffipc::FINGER_FIRST_AXIS[i];
                    eprintln!(
                        "      f{i} est {:6.1?} ref {:6.1?} true {:6.1?} margin {:.2} q {:.3?} effort {:.0?}",
                        s.force_mean_hand[i],
                        s.force_ref_hand[i],
                        tr.contact_force_hand[i],
                        s.margin[i],
                        &s.positions[a..a + 4],
                        &s.efforts[a..a + 4]
                    );
                }
            }
        }
        if s.phase != last_phase && !scenario_started {
            last_phase = s.phase;
            let name = phase_name(s.phase);
            if s.phase == ffipc::phase::FAULT {
                progress.fault(&s);
                outcome = Err(format!("the controller faulted: {}", reason_name(s.reason)));
                break;
            }
            if s.phase != ffipc::phase::IDLE {
                progress.begin(name, t);
            }
        }
        if s.phase == ffipc::phase::FAULT {
            progress.fault(&s);
            outcome = Err(format!("the controller faulted: {}", reason_name(s.reason)));
            break;
        }
        if s.phase == ffipc::phase::HOLD {
            hold_since.get_or_insert(t);
            // The loop's tracking error is that of the errors' internal part, which it
            // controls (ffctl::internal_part); the whole estimate's and the true force's
            // errors are reported beside it.
            let vec = |v: [f64; 3]| ffkin::Vec3::from(v);
            let errors: [ffkin::Vec3; 4] =
                std::array::from_fn(|i| vec(s.force_mean_hand[i]) - vec(s.force_ref_hand[i]));
            let internal = ffctl::internal_part(&errors, &plan.contacts_hand_mm.map(vec));
            let (mut err, mut whole, mut refn) = (0.0, 0.0, 0.0);
            for i in 0..4 {
                err += internal[i].norm();
                whole += errors[i].norm();
                refn += norm(s.force_ref_hand[i]);
            }
            // The simulator's forces, once its truth has arrived.
            let truth = fig.last_truth.as_ref().map(|tr| {
                (0..4)
                    .map(|i| (vec(tr.contact_force_hand[i]) - vec(s.force_ref_hand[i])).norm())
                    .sum::<f64>()
            });
            // Once converged (the first second of Hold is the controller settling).
            // The put-down: once the lifted part touches its seat again, the seat carries it
            // and pushes it into the fingers — a load the force LP does not know of. Its
            // margins are reported apart, not judged.
            let put_down = fig.lifted && fig.last_truth.is_some_and(|t| t.on_seat != 0);
            if hold_since.is_some_and(|h| t - h > 1.0) && refn > 0.0 {
                fig.hold_samples += 1;
                fig.force_error_sum += err / refn;
                fig.estimate_error_sum += whole / refn;
                if let (Some(truth), Some(tr)) = (truth, fig.last_truth.as_ref()) {
                    fig.truth_samples += 1;
                    fig.true_force_error_sum += truth / refn;
                    for i in 0..4 {
                        let f_true = vec(tr.contact_force_hand[i]);
                        let f_ref = vec(s.force_ref_hand[i]);
                        fig.finger_true_error_sum[i] += (f_true - f_ref).norm();
                        fig.finger_estimate_vs_true_sum[i] +=
                            (f_true - vec(s.force_mean_hand[i])).norm();
                        fig.finger_ref_sum[i] += f_ref.norm();
                    }
                }
                if put_down {
                    fig.put_down_min_margin = fig.put_down_min_margin.min(s.margin_min);
                } else {
                    fig.min_margin = fig.min_margin.min(s.margin_min);
                    progress.margin(s.margin_min);
                }
            }
            if let Some(tr) = &fig.last_truth {
                if hold_since.is_some_and(|h| t - h > 1.0) {
                    let p = tr.object_position_mm;
                    let p0 = *hold_pose.get_or_insert(p);
                    fig.max_drift_mm =
                        fig.max_drift_mm
                            .max(norm([p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]]));
                    // The part's rotation in the hand since it settled, degrees.
                    let quat = |q: [f64; 4]| {
                        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                            q[0], q[1], q[2], q[3],
                        ))
                    };
                    let r = tr.object_rotation_wxyz;
                    let r0 = *hold_rotation.get_or_insert(r);
                    fig.max_rotation_deg = fig
                        .max_rotation_deg
                        .max(quat(r).angle_to(&quat(r0)).to_degrees());
                    // Slip of the held part: the sliding at each pad since the grasp settled
                    // (a pad may slide a little while it makes contact; that is reported
                    // apart, as `contact_slip_mm`).
                    let s0 = *slip_at_hold.get_or_insert(tr.slip_mm);
                    fig.contact_slip_mm = s0.iter().cloned().fold(0.0, f64::max);
                    for (s, b) in tr.slip_mm.iter().zip(s0) {
                        fig.max_slip_mm = fig.max_slip_mm.max(s - b);
                    }
                }
            }
        }
        // Converged and settled: the arm starts moving.
        if !scenario_started && hold_since.is_some_and(|h| t - h > 1.5) {
            match sim.start_scenario() {
                Ok(st) => {
                    scenario_length_s = st.scenario_length_s;
                    // On a held lockstep bus the motion starts at this sample's cycle.
                    scenario_start_ns =
                        fig.last_truth.filter(|_| args.lockstep).map(|t| t.stamp_ns);
                }
                Err(e) => {
                    outcome = Err(format!("the simulator did not start the motion: {e}"));
                    break;
                }
            }
            scenario_started = true;
        }
        if scenario_started && !released {
            // Scenario time: on a lockstep bus the bus time since it started, as the simulator
            // counts it (no round trip); on a real-time bus the simulator's word.
            let ts = match (scenario_start_ns, fig.last_truth) {
                (Some(t0), Some(tr)) => tr.stamp_ns.saturating_sub(t0) as f64 * 1e-9,
                _ => match sim.status() {
                    Ok(st) => st.scenario_time_s,
                    Err(e) => {
                        outcome = Err(format!("the simulator did not answer: {e}"));
                        break;
                    }
                },
            };
            scenario_s = Some(ts);
            if let Some(k) = SEGMENTS.iter().position(|(_, a, b)| ts >= *a && ts < *b) {
                if k != segment && args.scenario.is_none() {
                    segment = k;
                    progress.begin(SEGMENTS[k].0, t);
                }
            } else if args.scenario.is_some() && segment == usize::MAX {
                segment = 0;
                progress.begin("scenario", t);
            }
            if let Some(tr) = &fig.last_truth {
                if tr.on_seat == 0 {
                    fig.lifted = true;
                }
                // The arm controller's job: tell the daemon how the hand is turned.
                let g = tr.gravity_hand_mps2;
                let moved = norm([
                    g[0] - sent_gravity[0],
                    g[1] - sent_gravity[1],
                    g[2] - sent_gravity[2],
                ]);
                if (moved.is_nan() || moved >= 0.01) && t - last_orientation_s >= 0.005 {
                    if let Err(e) = client.set_orientation(g) {
                        outcome = Err(format!("the daemon refused the orientation: {e}"));
                        break;
                    }
                    sent_gravity = g;
                    last_orientation_s = t;
                }
            }
            if ts >= scenario_length_s + 0.5 {
                progress.begin("release", t);
                if let Err(e) = client.release() {
                    outcome = Err(format!("the daemon refused the release: {e}"));
                    break;
                }
                released = true;
            }
            if s.phase != ffipc::phase::HOLD {
                outcome = Err(format!(
                    "the grasp was lost during the motion ({})",
                    phase_name(s.phase)
                ));
                break;
            }
        }
        if let (Some(log), Some(tr)) = (truth_log.as_mut(), &fig.last_truth) {
            if t >= next_truth_s {
                next_truth_s = t + TRUTH_EVERY_S;
                writeln!(log, "{}", truth_line(t, scenario_s, &s, tr))
                    .map_err(|e| fail(format!("cannot write the truth log: {e}")))?;
            }
        }
        if released && s.phase == ffipc::phase::IDLE {
            progress.end(t, "ok");
            fig.last_state = Some(s);
            break;
        }
        fig.last_state = Some(s);
    }
    if let Some(mut log) = truth_log {
        log.flush()
            .map_err(|e| fail(format!("cannot write the truth log: {e}")))?;
    }
    // A held lockstep bus runs on, so that the daemon's stop can carry its safe state to
    // the drives.
    if args.lockstep {
        let _ = sim.run_until(1.0e6);
    }
    // Stop the daemon first: the recording is finished on SIGTERM.
    let serve_status = children.stop("serve");
    children.stop("sim");
    let last = fig.last_state.unwrap_or_default();
    let t_end = stamp_s(&last);
    if outcome.is_err() {
        progress.end(t_end, "failed");
    }
    let mean_pct = |sum: f64, samples: u64| {
        if samples > 0 {
            100.0 * sum / samples as f64
        } else {
            f64::NAN
        }
    };
    // A pick that never settled in Hold has no Hold figures: null in the JSON, "—" here.
    let reached_hold = fig.hold_samples > 0;
    let force_error_pct = mean_pct(fig.force_error_sum, fig.hold_samples);
    let estimate_error_pct = mean_pct(fig.estimate_error_sum, fig.hold_samples);
    let true_force_error_pct = mean_pct(fig.true_force_error_sum, fig.truth_samples);
    // Per finger, relative to that finger's reference: where the true force's error lies.
    let per_finger = |sums: &[f64; 4]| -> Vec<f64> {
        (0..4)
            .map(|i| 100.0 * sums[i] / fig.finger_ref_sum[i])
            .collect()
    };
    let finger_true_error_pct = per_finger(&fig.finger_true_error_sum);
    let finger_estimate_vs_true_pct = per_finger(&fig.finger_estimate_vs_true_sum);
    let held = |ok: bool| reached_hold.then_some(ok);
    // Each check: passed, failed, or not reached (None: the pick ended before it could run).
    let mut checks: Vec<(&str, Option<bool>)> = vec![
        ("the part was lifted off its seat", Some(fig.lifted)),
        (
            "force tracking error in Hold under 10 %",
            held(force_error_pct < 10.0),
        ),
        (
            "slip of the held part under 1 mm",
            held(fig.max_slip_mm < 1.0),
        ),
        (
            "the held part stays within 5 mm of where it settled in the hand",
            held(fig.max_drift_mm < MAX_DRIFT_MM),
        ),
        (
            "every estimated force inside its polyhedron while held (least margin ≥ 0)",
            fig.min_margin.is_finite().then_some(fig.min_margin >= 0.0),
        ),
        (
            "the daemon stopped cleanly",
            Some(serve_status.is_some_and(|s| s.success())),
        ),
    ];
    if args.lockstep {
        checks.push((
            "no deadline miss (lockstep)",
            Some(last.stats.deadline_misses == 0),
        ));
    }
    let success = outcome.is_ok() && checks.iter().all(|(_, ok)| *ok == Some(true));
    let pick = pick_outcome(&outcome, &checks, &progress.steps, success);
    let finite = |v: f64| {
        if v.is_finite() {
            serde_json::json!(v)
        } else {
            serde_json::Value::Null
        }
    };
    let hold_figure = |v: f64| {
        if reached_hold {
            finite(v)
        } else {
            serde_json::Value::Null
        }
    };
    let mut given = ffsim::WorldConfig::default();
    args.world.apply(&mut given);
    let world = world_json(&given);
    let hold_start_s = hold_since;
    let summary = serde_json::json!({
        "success": success,
        "outcome": pick,
        "error": outcome.as_ref().err(),
        "failed_checks": checks.iter().filter(|(_, ok)| *ok == Some(false)).map(|(n, _)| *n).collect::<Vec<_>>(),
        "not_reached_checks": checks.iter().filter(|(_, ok)| ok.is_none()).map(|(n, _)| *n).collect::<Vec<_>>(),
        "phases": progress.steps.iter().map(Step::json).collect::<Vec<_>>(),
        "margin_covers": MARGIN_COVERS,
        "scheduler": {"daemon": scheduler_name(last.stats.rt_priority), "simulator": scheduler_name(u64::try_from(sim_priority).unwrap_or(0))},
        "plan": {"plan_id": plan.plan_id, "d_min": plan.d_min, "xi": plan.xi, "xi_eq": plan.xi_eq, "q_s": plan.q_s_mm},
        "planned_pose": planned_pose,
        "true_pose_at_approach": true_pose_at_approach,
        "world": world,
        "physics": physics_name(args.physics),
        "hold_start_s": hold_start_s,
        "force_error_pct": hold_figure(force_error_pct),
        "estimate_error_pct": hold_figure(estimate_error_pct),
        "true_force_error_pct": hold_figure(true_force_error_pct),
        "by_finger": {
            "true_force_error_pct": finger_true_error_pct.iter().map(|v| hold_figure(*v)).collect::<Vec<_>>(),
            "estimate_vs_true_pct": finger_estimate_vs_true_pct.iter().map(|v| hold_figure(*v)).collect::<Vec<_>>(),
        },
        "min_margin": finite(fig.min_margin),
        "put_down_min_margin": finite(fig.put_down_min_margin),
        "max_slip_mm": hold_figure(fig.max_slip_mm),
        "contact_slip_mm": hold_figure(fig.contact_slip_mm),
        "max_object_drift_mm": hold_figure(fig.max_drift_mm),
        "max_object_rotation_deg": hold_figure(fig.max_rotation_deg),
        "lifted": fig.lifted,
        "deadline_misses": last.stats.deadline_misses,
        "stale_frames": last.stats.stale_frames,
        "bad_frames": last.stats.bad_frames,
        "replans": last.stats.replans,
        "cycles": last.stats.cycles,
        "bus": if args.lockstep { "lockstep" } else { "real-time" },
        "recording": (!args.no_recording).then(|| recording.display().to_string()),
        // What depends on the wall clock, apart: the rest of a lockstep pick is the same
        // every run.
        "timing": {
            "plan_round_trip_ms": plan_ms,
            "wall_s": wall.elapsed().as_secs_f64(),
            "max_cycle_us": last.stats.max_cycle_ns as f64 * 1e-3,
        },
    });
    if args.json {
        print_json(&summary)?;
    } else {
        let or_dash = |v: f64, digits: usize| {
            if reached_hold && v.is_finite() {
                format!("{v:.digits$}")
            } else {
                "—".to_string()
            }
        };
        println!("summary:");
        println!(
            "  plan:            d_min {:.2} N, ξ {:.1} N, ξ_eq {:.1} N (PLAN's round trip {plan_ms:.0} ms)",
            plan.d_min, plan.xi, plan.xi_eq
        );
        println!(
            "  force error:     {} % tracked (the internal part of |f̂ − f_ref| / |f_ref| in Hold); the whole estimate {} %, the true force {} %",
            or_dash(force_error_pct, 2),
            or_dash(estimate_error_pct, 2),
            or_dash(true_force_error_pct, 2)
        );
        let pcts = |v: &[f64]| {
            v.iter()
                .map(|p| or_dash(*p, 1))
                .collect::<Vec<_>>()
                .join(" / ")
        };
        println!(
            "  by finger:       true force {} %, estimate against the true force {} % (f0 / f1 / f2 / f3)",
            pcts(&finger_true_error_pct),
            pcts(&finger_estimate_vs_true_pct)
        );
        let margin = |v: f64| {
            if v.is_finite() {
                format!("{v:.2}")
            } else {
                "—".into()
            }
        };
        println!(
            "  least margin d:  {} N while held ({} N once the part is back on its seat, not judged)",
            margin(fig.min_margin),
            margin(fig.put_down_min_margin)
        );
        println!(
            "  slip:            {} mm at the pads while held (simulator truth; {} mm while making contact); object drift {} mm, {} °",
            or_dash(fig.max_slip_mm, 3),
            or_dash(fig.contact_slip_mm, 2),
            or_dash(fig.max_drift_mm, 2),
            or_dash(fig.max_rotation_deg, 2)
        );
        println!(
            "  loop:            {} cycles, {} deadline misses, {} stale frames, {} force re-solves, max cycle {:.1} µs",
            last.stats.cycles,
            last.stats.deadline_misses,
            last.stats.stale_frames,
            last.stats.replans,
            last.stats.max_cycle_ns as f64 * 1e-3
        );
        println!(
            "  scheduler:       daemon {}, simulator {}",
            scheduler_name(last.stats.rt_priority),
            scheduler_name(u64::try_from(sim_priority).unwrap_or(0))
        );
        for step in progress.steps.iter().filter(|s| s.fault.is_some()) {
            println!(
                "  {} ended in a fault: {}",
                step.name,
                step.fault.as_ref().map_or(String::new(), |f| f.to_string())
            );
        }
        if !args.no_recording {
            println!("  recording:       {}", recording.display());
        }
        for (name, ok) in &checks {
            let mark = match ok {
                Some(true) => "✓",
                Some(false) => "✗",
                None => "–",
            };
            let note = if ok.is_none() { " (not reached)" } else { "" };
            println!("  {mark} {name}{note}");
        }
        println!("{}", if success { "success" } else { "FAILED" });
    }
    match (outcome, success) {
        (Err(e), _) => Err(CliError::domain(format!("demo failed: {e}"))),
        (Ok(()), false) => Err(CliError::domain("demo failed: see the checks above")),
        (Ok(()), true) => Ok(()),
    }
}

/// A pose as the JSON gives it: `{position_mm, rotation_wxyz}` in the hand frame.
fn pose_json(position_mm: [f64; 3], rotation_wxyz: [f64; 4]) -> serde_json::Value {
    serde_json::json!({"position_mm": position_mm, "rotation_wxyz": rotation_wxyz})
}

/// How the pick ended: "held", or the phase it failed in and why.
fn pick_outcome(
    outcome: &Result<(), String>,
    checks: &[(&str, Option<bool>)],
    steps: &[Step],
    success: bool,
) -> serde_json::Value {
    if success {
        return serde_json::json!("held");
    }
    // A fault names its step and the controller's reason.
    if let Some(step) = steps.iter().rev().find(|s| s.fault.is_some()) {
        let reason = step
            .fault
            .as_ref()
            .and_then(|f| f["reason"].as_str())
            .unwrap_or("fault");
        return serde_json::json!({"phase": step.name, "reason": reason});
    }
    let phase = steps.last().map_or("plan", |s| s.name.as_str());
    if let Err(e) = outcome {
        return serde_json::json!({"phase": phase, "reason": e});
    }
    let failed = checks
        .iter()
        .find(|(_, ok)| *ok == Some(false))
        .map_or("failed", |(n, _)| *n);
    serde_json::json!({"phase": "hold", "reason": failed})
}

/// The physics' name on the command line and in the JSON.
pub fn physics_name(p: ffsim::PhysicsKind) -> &'static str {
    match p {
        ffsim::PhysicsKind::Ffsim => "ffsim",
        ffsim::PhysicsKind::Mujoco => "mujoco",
    }
}

/// The true world's deviations as the JSON gives them (`world`).
pub fn world_json(w: &ffsim::WorldConfig) -> serde_json::Value {
    serde_json::json!({
        "seat_error_mm": w.seat_error_mm,
        "seat_error_deg": w.seat_error_deg,
        "mu_scale": w.mu_scale,
        "friction_scale": w.friction_scale,
        "mass_scale": w.mass_scale,
        "com_error_mm": w.com_error_mm,
    })
}
