//! `ffd plan-catalogue DIR`: every part of a catalogue (each `*.toml` in DIR, with or without
//! an `[initial]` table) planned in parallel, into one grasp database (JSON) and a gallery
//! (SVG, one panel per part in the style of `ffd plan --svg`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use ffgrasp::{ObjectModel, Planner, PlannerSettings};
use ffkin::HandModel;
use rayon::prelude::*;
use serde_json::{Value, json};

use crate::CliError;
use crate::svg::Svg;

/// `ffd plan-catalogue`.
#[derive(Debug, Args)]
pub struct CatalogueArgs {
    /// The catalogue: a directory of object files (`*.toml`, each naming its mesh), e.g.
    /// config/catalogue.
    #[arg(value_name = "DIR")]
    dir: PathBuf,
    /// Parts planned at once [default: the machine's cores].
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// Print the grasp database (one JSON object) instead of the table.
    #[arg(long)]
    json: bool,
    /// Write the grasp database here (JSON).
    #[arg(long, value_name = "OUT.json")]
    db: Option<PathBuf>,
    /// Draw the gallery here (SVG, one panel per part).
    #[arg(long, value_name = "OUT.svg")]
    gallery: Option<PathBuf>,
    /// Hand model URDF [default: the embedded config/hand.urdf].
    #[arg(long, value_name = "PATH")]
    hand: Option<PathBuf>,
    /// Plan with the `[planner]` and `[controller]` settings of this daemon configuration, so
    /// that a daemon run with it serves the database (`[planner] database`) [default: the
    /// shipped config/ffd.toml].
    #[arg(long, value_name = "ffd.toml")]
    config: Option<PathBuf>,
}

/// One part's outcome.
struct Entry {
    json: Value,
    /// Its panel (`ffd plan --svg`'s picture) when it got a grasp.
    picture: Option<String>,
    name: String,
    reason: Option<String>,
}

/// Plans one part file (absolute) with the daemon's `settings`: its plan is PLAN's.
fn plan_part(hand: &HandModel, settings: &PlannerSettings, file: &Path) -> Entry {
    let stem = file
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("?")
        .to_string();
    let started = Instant::now();
    let loaded = ObjectModel::load(file).and_then(|o| {
        let spec = file.to_str().unwrap_or_default();
        Ok((ObjectModel::content_digest(spec, None)?, o))
    });
    let (digest, object) = match loaded {
        Ok(o) => o,
        Err(e) => {
            let reason = format!("cannot load: {e}");
            return Entry {
                json: json!({"file": file.display().to_string(), "name": stem, "status": "error", "reason": reason}),
                picture: None,
                name: stem,
                reason: Some(reason),
            };
        }
    };
    let result = Planner::new(hand, &object, *settings).plan();
    let plan_ms = started.elapsed().as_secs_f64() * 1e3;
    let base = json!({
        "file": file.display().to_string(),
        "content_digest": crate::grasp_db::hex(&digest),
        "name": object.name,
        "mass_kg": object.mass_kg,
        "mu": object.mu,
        "plan_ms": plan_ms,
    });
    match result {
        Ok(plan) => {
            let d = plan
                .optimal
                .disturbance
                .expect("a plan's optimum is feasible");
            let mut j = base;
            j["status"] = json!("planned");
            j["d_min"] = json!(plan.optimal.d_min);
            j["robust_margin"] = json!(plan.optimal.robust_margin);
            j["xi"] = json!(d.xi);
            j["xi_eq"] = if d.xi_eq.is_finite() {
                json!(d.xi_eq)
            } else {
                Value::Null
            };
            j["start"] = crate::plan::start_json(&plan);
            j["plan"] = crate::plan::evaluation_json(&plan.optimal);
            Entry {
                json: j,
                picture: Some(crate::plan::draw(hand, &object, &plan)),
                name: object.name.clone(),
                reason: None,
            }
        }
        Err(e) => {
            let reason = e.to_string();
            let mut j = base;
            j["status"] = json!("no_grasp");
            j["reason"] = json!(reason);
            Entry {
                json: j,
                picture: None,
                name: object.name.clone(),
                reason: Some(reason),
            }
        }
    }
}

/// The catalogue's part files (absolute: the daemon reads a database's parts from them),
/// sorted by name.
fn part_files(dir: &Path) -> Result<Vec<PathBuf>, CliError> {
    let dir = std::fs::canonicalize(dir)
        .map_err(|e| CliError::input(format!("{}: {e}", dir.display())))?;
    let read =
        std::fs::read_dir(&dir).map_err(|e| CliError::input(format!("{}: {e}", dir.display())))?;
    let mut files: Vec<PathBuf> = read
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(CliError::input(format!(
            "{}: no part files (*.toml)",
            dir.display()
        )));
    }
    Ok(files)
}

/// The gallery: two panels a row, each the part's plan picture or its reason.
fn gallery(entries: &[Entry]) -> String {
    let (pw, ph) = (600.0, 345.0 + 24.0);
    let cols = 2usize;
    let rows = entries.len().div_ceil(cols);
    let mut svg = Svg::new(cols as f64 * pw, rows as f64 * ph + 30.0);
    svg.text(
        (cols as f64 * pw / 2.0, 22.0),
        16.0,
        "middle",
        "#000",
        "ffd plan-catalogue: each part's grasp from its mesh alone",
    );
    for (k, e) in entries.iter().enumerate() {
        let (x, y) = ((k % cols) as f64 * pw, 30.0 + (k / cols) as f64 * ph);
        let title = match (&e.reason, e.json.get("d_min")) {
            (None, Some(d)) => format!(
                "{}: d_min {:.2} N, ξ {:.1} N",
                e.name,
                d.as_f64().unwrap_or(f64::NAN),
                e.json["xi"].as_f64().unwrap_or(f64::NAN)
            ),
            _ => format!("{}: no grasp", e.name),
        };
        svg.text((x + pw / 2.0, y + 16.0), 14.0, "middle", "#000", &title);
        match (&e.picture, &e.reason) {
            (Some(p), _) => svg.nest(p, x, y + 22.0, pw, ph - 24.0),
            (None, Some(r)) => {
                svg.rect(x + 10.0, y + 24.0, pw - 20.0, ph - 34.0, "#f6f6f6", "#bbb");
                // The reason, wrapped at about 80 characters.
                let mut line = String::new();
                let mut at = y + 60.0;
                for word in r.split_whitespace() {
                    if line.len() + word.len() > 80 {
                        svg.text((x + 24.0, at), 12.0, "start", "#a00", &line);
                        line.clear();
                        at += 18.0;
                    }
                    line.push_str(word);
                    line.push(' ');
                }
                svg.text((x + 24.0, at), 12.0, "start", "#a00", &line);
            }
            (None, None) => {}
        }
    }
    svg.finish()
}

/// Runs `ffd plan-catalogue`.
pub fn run(args: CatalogueArgs) -> Result<(), CliError> {
    let hand = crate::kin::load_hand(args.hand.as_deref())?;
    let daemon = match &args.config {
        None => crate::serve::config::DaemonConfig::default(),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| CliError::input(format!("{}: {e}", path.display())))?;
            crate::serve::config::DaemonConfig::parse(&text, &path.display().to_string())
                .map_err(CliError::input)?
        }
    };
    let settings = daemon.planner.planner_settings(&daemon.controller);
    let files = part_files(&args.dir)?;
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    if jobs == 0 {
        return Err(CliError::input("--jobs must be at least 1"));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| CliError::input(format!("cannot start {jobs} threads: {e}")))?;
    let started = Instant::now();
    let entries: Vec<Entry> = pool.install(|| {
        files
            .par_iter()
            .map(|f| plan_part(&hand, &settings, f))
            .collect()
    });
    let wall_ms = started.elapsed().as_secs_f64() * 1e3;
    let planned = entries.iter().filter(|e| e.reason.is_none()).count();
    let errors = entries
        .iter()
        .filter(|e| e.json["status"] == "error")
        .count();
    let db = json!({
        "header": crate::grasp_db::header(&hand, &settings),
        "catalogue": args.dir.display().to_string(),
        "jobs": jobs,
        "wall_ms": wall_ms,
        "planned": planned,
        "parts": entries.iter().map(|e| e.json.clone()).collect::<Vec<_>>(),
    });
    if let Some(path) = &args.db {
        let text = serde_json::to_string_pretty(&db).expect("JSON of plain values");
        std::fs::write(path, text + "\n")
            .map_err(|e| CliError::input(format!("cannot write {}: {e}", path.display())))?;
    }
    if let Some(path) = &args.gallery {
        crate::polyhedron::write_svg(path, &gallery(&entries))?;
    }
    if args.json {
        crate::print_json(&db)?;
    } else {
        println!(
            "{:<16} {:>9} {:>8} {:>8} {:>9}  start / reason",
            "part", "d_min N", "ξ N", "ξ_eq N", "time ms"
        );
        for e in &entries {
            let j = &e.json;
            let num = |k: &str| j[k].as_f64().map_or("-".into(), |v| format!("{v:.2}"));
            let what = e
                .reason
                .clone()
                .unwrap_or_else(|| j["start"]["source"].as_str().unwrap_or("").to_string());
            println!(
                "{:<16} {:>9} {:>8} {:>8} {:>9}  {what}",
                e.name,
                num("d_min"),
                num("xi"),
                num("xi_eq"),
                num("plan_ms")
            );
        }
        println!(
            "{planned} of {} parts planned in {:.0} ms on {jobs} threads",
            entries.len(),
            wall_ms
        );
    }
    if errors > 0 {
        return Err(CliError::input(format!(
            "{errors} part file(s) could not be loaded"
        )));
    }
    Ok(())
}
