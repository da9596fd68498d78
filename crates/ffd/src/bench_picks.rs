//! `ffd bench-picks`: how often a pick succeeds in a world that is not the plan. Parts × N
//! seeded trials; each trial draws the world's deviations (the part's seat error, μ, joint
//! friction, mass) from stated ranges and runs one `ffd demo --lockstep --max-speed 0` with
//! them — the simulator, the daemon and the client API exactly as the demo, under a private
//! service prefix. The lockstep pick is deterministic, so the same seed gives the same JSON;
//! what depends on the wall clock is kept under `timing`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use clap::Args;
use ffsim::WorldConfig;
use ffsim::cli::parse_vec;
use ffsim::sim::SplitMix64;
use serde_json::{Value, json};

use crate::demo::world_json;
use crate::svg::Svg;
use crate::{CliError, print_json};

/// `ffd bench-picks`.
#[derive(Debug, Args)]
pub struct BenchPicksArgs {
    /// Parts: shipped names (door_mirror, bracket, cylinder), object files, or directories of
    /// them (config/catalogue); none: every shipped part.
    parts: Vec<String>,
    /// Trials per part.
    #[arg(long, default_value_t = 5)]
    trials: u32,
    /// Seed of the draws (the same seed gives the same JSON).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Trials run at once, each with its own simulator, daemon and prefix.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// No deviations: every trial in the world of the plan.
    #[arg(long)]
    nominal: bool,
    /// Print one JSON object (the last line of stdout) instead of the table.
    #[arg(long)]
    json: bool,
    /// Draw the success per part, the failures stacked by reason, into this SVG.
    #[arg(long, value_name = "FILE")]
    svg: Option<PathBuf>,
    /// The seat error's position is uniform in a box of ± this about each hand axis, mm.
    #[arg(long, default_value_t = 3.0)]
    seat_mm: f64,
    /// The seat error's rotation is uniform in ± this about each hand axis, degrees.
    #[arg(long, default_value_t = 3.0)]
    seat_deg: f64,
    /// The true μ is the object file's × U[LOW, HIGH].
    #[arg(long, value_name = "LOW,HIGH", default_value = "0.8,1.2", value_parser = parse_vec::<2>)]
    mu_range: [f64; 2],
    /// Every joint's friction × U[LOW, HIGH].
    #[arg(long, value_name = "LOW,HIGH", default_value = "0.5,1.5", value_parser = parse_vec::<2>)]
    friction_range: [f64; 2],
    /// The true mass is the object file's × U[LOW, HIGH].
    #[arg(long, value_name = "LOW,HIGH", default_value = "0.9,1.1", value_parser = parse_vec::<2>)]
    mass_range: [f64; 2],
    /// The true centre of mass is off the object file's by U[± this] along each part axis, mm.
    #[arg(long, default_value_t = 0.0)]
    com_mm: f64,
    /// Give up on a trial after this much wall time, s [default: 300 on ffsim, 3600 on MuJoCo,
    /// whose trials take 25–100 s each and far longer beside a build]. A trial given up on is
    /// counted as a failure ("gave up after …"), so on a loaded machine raise it.
    #[arg(long, value_name = "S")]
    trial_timeout_s: Option<f64>,
    /// The simulator's physics for every trial: ffsim's own, or MuJoCo's (needs a Python with
    /// the mujoco package, docs/mujoco.md).
    #[arg(long, value_enum, default_value_t = ffsim::PhysicsKind::Ffsim)]
    physics: ffsim::PhysicsKind,
    /// A report of the same parts, trials and seed on the other physics (`--json` output):
    /// each trial whose outcome differs there is named, in the table and under
    /// `disagreements` in the JSON.
    #[arg(long, value_name = "REPORT.json")]
    compare: Option<PathBuf>,
}

/// One part to pick: how the demo names it, and its label.
#[derive(Clone, Debug)]
struct Part {
    spec: String,
    label: String,
}

/// A trial's world: its deviations drawn from the ranges (the simulator's own `[world]`).
fn draw_world(args: &BenchPicksArgs, rng: &mut SplitMix64) -> WorldConfig {
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    WorldConfig {
        seat_error_mm: std::array::from_fn(|_| u(-args.seat_mm, args.seat_mm)),
        seat_error_deg: std::array::from_fn(|_| u(-args.seat_deg, args.seat_deg)),
        mu_scale: u(args.mu_range[0], args.mu_range[1]),
        friction_scale: u(args.friction_range[0], args.friction_range[1]),
        mass_scale: u(args.mass_range[0], args.mass_range[1]),
        com_error_mm: std::array::from_fn(|_| u(-args.com_mm, args.com_mm)),
        ..WorldConfig::default()
    }
}

/// The demo's flags for a world (round-tripping numbers: `{}` of an f64 is exact).
fn flags(w: &WorldConfig) -> Vec<String> {
    let v = |a: &[f64]| a.iter().map(f64::to_string).collect::<Vec<_>>().join(",");
    vec![
        format!("--seat-error-mm={}", v(&w.seat_error_mm)),
        format!("--seat-error-deg={}", v(&w.seat_error_deg)),
        format!("--mu-scale={}", w.mu_scale),
        format!("--friction-scale={}", w.friction_scale),
        format!("--mass-scale={}", w.mass_scale),
        format!("--com-error-mm={}", v(&w.com_error_mm)),
    ]
}

/// FNV-1a of a part's label: each part draws its own trials from the seed.
fn label_hash(label: &str) -> u64 {
    label.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn parts(args: &BenchPicksArgs) -> Result<Vec<Part>, CliError> {
    if args.parts.is_empty() {
        return Ok(ffgrasp::object::shipped_names()
            .map(|n| Part {
                spec: n.to_string(),
                label: n.to_string(),
            })
            .collect());
    }
    let mut out = Vec::new();
    for p in &args.parts {
        let path = Path::new(p);
        let file = |f: &Path| -> Result<Part, CliError> {
            let abs = f
                .canonicalize()
                .map_err(|e| CliError::input(format!("{}: {e}", f.display())))?;
            Ok(Part {
                label: abs
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("part")
                    .to_string(),
                spec: abs.display().to_string(),
            })
        };
        if path.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(path)
                .map_err(|e| CliError::input(format!("{p}: {e}")))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x == "toml"))
                .collect();
            files.sort();
            if files.is_empty() {
                return Err(CliError::input(format!("{p}: no part files (*.toml)")));
            }
            for f in files {
                out.push(file(&f)?);
            }
        } else if path.is_file() {
            out.push(file(path)?);
        } else if ffgrasp::object::shipped_names().any(|n| n == p) {
            out.push(Part {
                spec: p.clone(),
                label: p.clone(),
            });
        } else {
            return Err(CliError::input(format!(
                "{p}: neither a shipped part ({}) nor a file or directory",
                ffgrasp::object::shipped_names()
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    Ok(out)
}

/// The planner's verdict on a part before any trial: `Some(reason)` when it finds no grasp.
fn refusal(exe: &Path, part: &Part) -> Result<Option<String>, CliError> {
    let out = Command::new(exe)
        .args(["plan", "--object", &part.spec, "--json"])
        .output()
        .map_err(|e| CliError::input(format!("cannot run ffd plan: {e}")))?;
    match out.status.code() {
        Some(0) => Ok(None),
        Some(1) => Ok(Some(
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("no grasp")
                .trim_start_matches("ffd: ")
                .to_string(),
        )),
        _ => Err(CliError::input(format!(
            "{}: {}",
            part.label,
            String::from_utf8_lossy(&out.stderr).trim()
        ))),
    }
}

/// The wall time a trial may take, s: `--trial-timeout-s`, or the physics' default.
fn trial_timeout_s(args: &BenchPicksArgs) -> f64 {
    args.trial_timeout_s.unwrap_or(match args.physics {
        ffsim::PhysicsKind::Ffsim => 300.0,
        ffsim::PhysicsKind::Mujoco => 3600.0,
    })
}

/// One trial: the demo's summary, or why it gave none. The trial's seed seeds the
/// simulator's effort noise too, so that nominal trials differ in their noise.
fn trial(exe: &Path, args: &BenchPicksArgs, part: &Part, seed: u64, world: &WorldConfig) -> Value {
    let out = Command::new(exe)
        .args([
            "demo",
            "--json",
            "--lockstep",
            "--max-speed",
            "0",
            "--no-recording",
            "--physics",
            crate::demo::physics_name(args.physics),
            "--object",
            &part.spec,
            "--timeout-s",
            &trial_timeout_s(args).to_string(),
        ])
        .arg(format!("--sim-seed={seed}"))
        .args(flags(world))
        .output();
    let fail =
        |reason: String| json!({"success": false, "outcome": {"phase": "demo", "reason": reason}});
    match out {
        Err(e) => fail(format!("cannot start the demo: {e}")),
        Ok(out) => {
            let stdout = String::from_utf8_lossy(&out.stdout);
            match stdout
                .lines()
                .last()
                .and_then(|l| serde_json::from_str::<Value>(l).ok())
            {
                Some(j) => j,
                None => fail(
                    String::from_utf8_lossy(&out.stderr)
                        .lines()
                        .last()
                        .unwrap_or("the demo printed no summary")
                        .to_string(),
                ),
            }
        }
    }
}

/// A trial's entry in the JSON: its seed, its world, its outcome and figures (null where the
/// pick did not reach them), the wall clock's apart (the demo's, and the trial's own).
fn trial_json(seed: u64, world: &WorldConfig, demo: &Value, wall_s: f64) -> Value {
    json!({
        "seed": seed,
        "world": world_json(world),
        "outcome": demo["outcome"],
        "time_to_hold_s": demo["hold_start_s"],
        "min_margin": demo["min_margin"],
        "force_error_pct": demo["force_error_pct"],
        "true_force_error_pct": demo["by_finger"]["true_force_error_pct"],
        "max_object_drift_mm": demo["max_object_drift_mm"],
        "max_object_rotation_deg": demo["max_object_rotation_deg"],
        "max_slip_mm": demo["max_slip_mm"],
        "timing": {"wall_s": wall_s, "demo": demo["timing"]},
    })
}

fn f(v: &Value) -> Option<f64> {
    v.as_f64()
}

/// The part's figures over its trials.
fn summarise(part: &Part, refused: Option<String>, trials: Vec<Value>) -> Value {
    let held: Vec<&Value> = trials.iter().filter(|t| t["outcome"] == "held").collect();
    let mut failures: Vec<(String, String, u64)> = Vec::new();
    for t in trials.iter().filter(|t| t["outcome"] != "held") {
        let phase = t["outcome"]["phase"].as_str().unwrap_or("?").to_string();
        let reason = t["outcome"]["reason"].as_str().unwrap_or("?").to_string();
        match failures
            .iter_mut()
            .find(|(p, r, _)| *p == phase && *r == reason)
        {
            Some(e) => e.2 += 1,
            None => failures.push((phase, reason, 1)),
        }
    }
    failures.sort_by(|a, b| b.2.cmp(&a.2).then(a.0.cmp(&b.0)).then(a.1.cmp(&b.1)));
    let of = |key: &str| trials.iter().filter_map(|t| f(&t[key])).collect::<Vec<_>>();
    let max = |v: Vec<f64>| v.into_iter().reduce(f64::max);
    let min = |v: Vec<f64>| v.into_iter().reduce(f64::min);
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let hold_times = of("time_to_hold_s");
    let by_finger: Vec<Option<f64>> = (0..4)
        .map(|i| {
            let v: Vec<f64> = held
                .iter()
                .filter_map(|t| f(&t["true_force_error_pct"][i]))
                .collect();
            mean(&v)
        })
        .collect();
    json!({
        "part": part.label,
        "file": part.spec,
        "trials": trials.len(),
        "succeeded": held.len(),
        "success_rate": if trials.is_empty() { Value::Null } else { json!(held.len() as f64 / trials.len() as f64) },
        "refused": refused,
        "failures": failures.iter().map(|(p, r, n)| json!({"phase": p, "reason": r, "count": n})).collect::<Vec<_>>(),
        "time_to_hold_s": {"mean": mean(&hold_times), "max": max(hold_times.clone())},
        "least_held_margin": min(held.iter().filter_map(|t| f(&t["min_margin"])).collect()),
        "true_force_error_pct_by_finger": by_finger,
        "max_object_drift_mm": max(of("max_object_drift_mm")),
        "max_object_rotation_deg": max(of("max_object_rotation_deg")),
        "max_slip_mm": max(of("max_slip_mm")),
        "trials_detail": trials,
    })
}

/// Runs the benchmark.
pub fn run(args: BenchPicksArgs) -> Result<(), CliError> {
    if args.trials == 0 || args.jobs == 0 {
        return Err(CliError::input("--trials and --jobs must be at least 1"));
    }
    for (name, [lo, hi]) in [
        ("--mu-range", args.mu_range),
        ("--friction-range", args.friction_range),
        ("--mass-range", args.mass_range),
    ] {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo >= 0.0) {
            return Err(CliError::input(format!(
                "{name} {lo},{hi}: LOW ≤ HIGH, both finite and ≥ 0"
            )));
        }
    }
    for (name, v) in [
        ("--seat-mm", args.seat_mm),
        ("--seat-deg", args.seat_deg),
        ("--com-mm", args.com_mm),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(CliError::input(format!("{name} {v}: finite and ≥ 0")));
        }
    }
    let exe = std::env::current_exe()
        .map_err(|e| CliError::input(format!("cannot find this program: {e}")))?;
    let parts = parts(&args)?;
    let wall = Instant::now();
    // The planner's refusals first: a part without a grasp has no trial.
    let mut refusals = Vec::new();
    for p in &parts {
        refusals.push(refusal(&exe, p)?);
    }
    // Every trial's seed and world, drawn before any runs (so --jobs changes nothing).
    let mut jobs: Vec<(usize, u64, WorldConfig)> = Vec::new();
    for (k, p) in parts.iter().enumerate() {
        if refusals[k].is_some() {
            continue;
        }
        let mut rng = SplitMix64::new(args.seed ^ label_hash(&p.label));
        for _ in 0..args.trials {
            let seed = rng.next_u64();
            let world = if args.nominal {
                WorldConfig::default()
            } else {
                draw_world(&args, &mut SplitMix64::new(seed))
            };
            jobs.push((k, seed, world));
        }
    }
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Value>>> = Mutex::new(vec![None; jobs.len()]);
    std::thread::scope(|scope| {
        for _ in 0..args.jobs.min(jobs.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let n = next.fetch_add(1, Ordering::Relaxed);
                    let Some((k, seed, world)) = jobs.get(n) else {
                        break;
                    };
                    let part = &parts[*k];
                    let start = Instant::now();
                    let demo = trial(&exe, &args, part, *seed, world);
                    let t = trial_json(*seed, world, &demo, start.elapsed().as_secs_f64());
                    let done = finished.fetch_add(1, Ordering::Relaxed) + 1;
                    let outcome = outcome_line(&t["outcome"]);
                    eprintln!(
                        "ffd bench-picks: {done}/{} {} (seed {seed:#x}): {outcome} ({:.1} s)",
                        jobs.len(),
                        part.label,
                        start.elapsed().as_secs_f64()
                    );
                    if let Ok(mut r) = results.lock() {
                        r[n] = Some(t);
                    }
                }
            });
        }
    });
    let mut results = results.into_inner().unwrap_or_default().into_iter();
    let mut summaries = Vec::new();
    for (k, p) in parts.iter().enumerate() {
        let n = if refusals[k].is_some() {
            0
        } else {
            args.trials as usize
        };
        let trials: Vec<Value> = results.by_ref().take(n).flatten().collect();
        summaries.push(summarise(p, refusals[k].clone(), trials));
    }
    let report = json!({
        "seed": args.seed,
        "trials_per_part": args.trials,
        "nominal": args.nominal,
        "ranges": {
            "seat_mm": args.seat_mm,
            "seat_deg": args.seat_deg,
            "mu": args.mu_range,
            "friction": args.friction_range,
            "mass": args.mass_range,
            "com_mm": args.com_mm,
        },
        "physics": crate::demo::physics_name(args.physics),
        "parts": summaries,
        "timing": {"wall_s": wall.elapsed().as_secs_f64(), "jobs": args.jobs},
    });
    let mut report = report;
    if let Some(path) = &args.compare {
        compare(&mut report, path)?;
    }
    if let Some(path) = &args.svg {
        std::fs::write(path, draw(&report))
            .map_err(|e| CliError::input(format!("{}: {e}", path.display())))?;
    }
    if args.json {
        print_json(&report)
    } else {
        print_table(&report);
        Ok(())
    }
}

/// A trial's outcome in one line ("held", or "phase: reason").
fn outcome_line(o: &Value) -> String {
    match o {
        Value::String(s) => s.clone(),
        o => format!(
            "{}: {}",
            o["phase"].as_str().unwrap_or("?"),
            o["reason"].as_str().unwrap_or("?")
        ),
    }
}

/// Marks each trial whose outcome differs in `other` (a report on the other physics with the
/// same parts and seed): per part, `disagreements` lists the trial's seed and both outcomes.
fn compare(report: &mut Value, other: &Path) -> Result<(), CliError> {
    let text = std::fs::read_to_string(other)
        .map_err(|e| CliError::input(format!("{}: {e}", other.display())))?;
    let other: Value = text
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .ok_or_else(|| {
            CliError::input(format!(
                "{}: no bench-picks JSON report in it",
                text.lines().next().unwrap_or("the file")
            ))
        })?;
    if other["seed"] != report["seed"] || other["nominal"] != report["nominal"] {
        return Err(CliError::input(
            "--compare: that report has another seed or --nominal setting: its trials are \
             other worlds",
        ));
    }
    let other_physics = other["physics"].as_str().unwrap_or("?").to_string();
    for part in report["parts"].as_array_mut().into_iter().flatten() {
        let theirs = other["parts"]
            .as_array()
            .into_iter()
            .flatten()
            .find(|p| p["part"] == part["part"]);
        let mut disagreements = Vec::new();
        let mut compared = 0;
        for t in part["trials_detail"].as_array().into_iter().flatten() {
            let Some(o) = theirs
                .and_then(|p| p["trials_detail"].as_array())
                .and_then(|ts| ts.iter().find(|o| o["seed"] == t["seed"]))
            else {
                continue;
            };
            compared += 1;
            let (a, b) = (outcome_line(&t["outcome"]), outcome_line(&o["outcome"]));
            if a != b {
                disagreements.push(json!({"seed": t["seed"], "outcome": a, "other": b}));
            }
        }
        part["compared_with"] = json!({"physics": other_physics, "trials": compared});
        part["disagreements"] = json!(disagreements);
    }
    Ok(())
}

fn dash(v: &Value, digits: usize) -> String {
    v.as_f64()
        .map_or_else(|| "—".to_string(), |x| format!("{x:.digits$}"))
}

fn print_table(report: &Value) {
    println!(
        "{:<16} {:>6} {:>5} {:>6}  {:>11} {:>8}  {:<24} {:>6} {:>6} {:>6}",
        "part",
        "trials",
        "held",
        "rate",
        "to Hold (s)",
        "least d",
        "true force err % f0..f3",
        "drift",
        "rot °",
        "slip"
    );
    for p in report["parts"].as_array().into_iter().flatten() {
        let fingers: Vec<String> = p["true_force_error_pct_by_finger"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|v| dash(v, 0))
            .collect();
        println!(
            "{:<16} {:>6} {:>5} {:>6}  {:>11} {:>8}  {:<24} {:>6} {:>6} {:>6}",
            p["part"].as_str().unwrap_or("?"),
            p["trials"].as_u64().unwrap_or(0),
            p["succeeded"].as_u64().unwrap_or(0),
            p["success_rate"]
                .as_f64()
                .map_or("—".into(), |r| format!("{:.0} %", 100.0 * r)),
            dash(&p["time_to_hold_s"]["mean"], 2),
            dash(&p["least_held_margin"], 2),
            fingers.join(" / "),
            dash(&p["max_object_drift_mm"], 2),
            dash(&p["max_object_rotation_deg"], 2),
            dash(&p["max_slip_mm"], 2),
        );
        if let Some(r) = p["refused"].as_str() {
            println!("    refused by the planner: {r}");
        }
        for fl in p["failures"].as_array().into_iter().flatten() {
            println!(
                "    {} × {}: {}",
                fl["count"],
                fl["phase"].as_str().unwrap_or("?"),
                fl["reason"].as_str().unwrap_or("?")
            );
        }
        if let Some(other) = p["compared_with"]["physics"].as_str() {
            let d = p["disagreements"].as_array().map_or(0, Vec::len);
            println!(
                "    {d} of {} trials end otherwise on {other}",
                p["compared_with"]["trials"]
            );
            for t in p["disagreements"].as_array().into_iter().flatten() {
                println!(
                    "      seed {}: {} here, {} on {other}",
                    t["seed"],
                    t["outcome"].as_str().unwrap_or("?"),
                    t["other"].as_str().unwrap_or("?")
                );
            }
        }
    }
    println!(
        "(drift mm and rotation ° of the part in the hand while held, slip mm at the pads: the most over the trials that reached Hold; least d: the least live margin while held, N)"
    );
}

/// The picture: per part a bar of its trials, the held ones green, the failures stacked by
/// (phase, reason) in a colour each, with a legend.
fn draw(report: &Value) -> String {
    const COLOURS: [&str; 8] = [
        "#d7301f", "#fc8d59", "#fdcc8a", "#7b3294", "#c2a5cf", "#0571b0", "#92c5de", "#636363",
    ];
    let parts: Vec<&Value> = report["parts"].as_array().into_iter().flatten().collect();
    let mut reasons: Vec<String> = Vec::new();
    for p in &parts {
        for fl in p["failures"].as_array().into_iter().flatten() {
            let key = format!(
                "{}: {}",
                fl["phase"].as_str().unwrap_or("?"),
                fl["reason"].as_str().unwrap_or("?")
            );
            if !reasons.contains(&key) {
                reasons.push(key);
            }
        }
    }
    let (left, bar_w, row_h) = (150.0, 420.0, 28.0);
    let height = 60.0 + row_h * parts.len() as f64 + 18.0 * (reasons.len() + 1) as f64;
    let mut svg = Svg::new(left + bar_w + 60.0, height);
    svg.text(
        (10.0, 20.0),
        14.0,
        "start",
        "black",
        &format!(
            "ffd bench-picks: held picks per part on {} ({} trials each, seed {}{})",
            report["physics"].as_str().unwrap_or("?"),
            report["trials_per_part"],
            report["seed"],
            if report["nominal"] == true {
                ", nominal world"
            } else {
                ""
            }
        ),
    );
    for (row, p) in parts.iter().enumerate() {
        let y = 40.0 + row_h * row as f64;
        let n = p["trials"].as_f64().unwrap_or(0.0);
        svg.text(
            (left - 8.0, y + 16.0),
            12.0,
            "end",
            "black",
            p["part"].as_str().unwrap_or("?"),
        );
        if n == 0.0 {
            svg.text(
                (left + 4.0, y + 16.0),
                11.0,
                "start",
                "#555",
                &format!("refused: {}", p["refused"].as_str().unwrap_or("?")),
            );
            continue;
        }
        let mut x = left;
        let held = p["succeeded"].as_f64().unwrap_or(0.0);
        svg.rect(x, y, bar_w * held / n, row_h - 6.0, "#1a9641", "none");
        x += bar_w * held / n;
        for fl in p["failures"].as_array().into_iter().flatten() {
            let key = format!(
                "{}: {}",
                fl["phase"].as_str().unwrap_or("?"),
                fl["reason"].as_str().unwrap_or("?")
            );
            let k = reasons.iter().position(|r| *r == key).unwrap_or(0);
            let w = bar_w * fl["count"].as_f64().unwrap_or(0.0) / n;
            svg.rect(x, y, w, row_h - 6.0, COLOURS[k % COLOURS.len()], "none");
            x += w;
        }
        svg.rect(left, y, bar_w, row_h - 6.0, "none", "#333");
        svg.text(
            (left + bar_w + 6.0, y + 16.0),
            12.0,
            "start",
            "black",
            &format!("{:.0} %", 100.0 * held / n),
        );
    }
    let mut y = 50.0 + row_h * parts.len() as f64;
    svg.rect(10.0, y - 10.0, 12.0, 12.0, "#1a9641", "none");
    svg.text((28.0, y), 11.0, "start", "black", "held");
    for (k, r) in reasons.iter().enumerate() {
        y += 18.0;
        svg.rect(
            10.0,
            y - 10.0,
            12.0,
            12.0,
            COLOURS[k % COLOURS.len()],
            "none",
        );
        svg.text((28.0, y), 11.0, "start", "black", r);
    }
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: BenchPicksArgs,
    }

    fn parsed(flags: &[&str]) -> BenchPicksArgs {
        Cli::try_parse_from(std::iter::once("bench-picks").chain(flags.iter().copied()))
            .unwrap()
            .args
    }

    #[test]
    fn a_trial_gets_the_wall_time_its_physics_needs_unless_told() {
        assert_eq!(trial_timeout_s(&parsed(&[])), 300.0);
        assert_eq!(trial_timeout_s(&parsed(&["--physics", "mujoco"])), 3600.0);
        let told = parsed(&["--physics", "mujoco", "--trial-timeout-s", "60"]);
        assert_eq!(trial_timeout_s(&told), 60.0);
    }
}
