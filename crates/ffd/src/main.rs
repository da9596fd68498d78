//! `ffd` — the ffhand daemon and command-line tool.
//!
//! Exit status: 0 success, 1 a domain answer that is a failure (no IK solution), 2 bad input
//! or usage. Errors go to stderr as one line.

// The doc comments of the command-line types are clap's `--help` texts: JSON shapes such as
// `[x,y,z]` in them are not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod args;
mod bench_loop;
mod bench_picks;
mod catalogue;
mod client_cmd;
mod demo;
mod forces;
mod foxglove;
mod grasp_db;
mod json_in;
mod kin;
mod plan;
mod polyhedron;
mod record;
mod replay;
mod serve;
mod svg;

/// The fuzz campaigns' mutations (shared with the workspace's, by path).
#[cfg(test)]
#[path = "../../../tests/fuzz/mutate.rs"]
mod fuzz_mutate;

/// The ffhand daemon and command-line tool: kinematics and grasp forces of the four-fingered
/// hand.
#[derive(Debug, Parser)]
#[command(name = "ffd", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Closed-form kinematics of one finger (eq. 1, Theorems 1–3).
    Kin(kin::KinArgs),
    /// Solve the grasp-force LP (eq. 34–36) for given contacts; prints JSON. Infeasible is an
    /// answer (exit 0); a malformed problem is an error (exit 2).
    Forces(forces::ForcesArgs),
    /// The constraint polyhedron of one contact (§3.2, Fig. 12): JSON, and with --svg a
    /// picture of it inside its friction cone.
    Polyhedron(polyhedron::PolyhedronArgs),
    /// Plan a grasp of an object (§3.4: object position, base joints and contacts optimised
    /// in turns) from its [initial] grasp, or synthesised from the mesh alone (--mesh, or an
    /// object file without [initial]); text, --json, or an SVG like Fig. 14. Exit 1 when no
    /// grasp is found.
    Plan(plan::PlanArgs),
    /// Plan every part of a catalogue directory in parallel: a grasp database (JSON: per part
    /// the plan, d_min, ξ, ξ_eq and the time, or why no grasp was found) and a gallery SVG.
    /// Exit 2 when a part file cannot be loaded (after writing everything else).
    PlanCatalogue(catalogue::CatalogueArgs),
    /// The daemon: the real-time loop over the servo bus, the planner, the client service
    /// and the recording (runs until SIGINT/SIGTERM; a systemd `Type=notify` service).
    Serve(ServeArgs),
    /// The servo-bus simulator (the same as the `ffsim` binary).
    Sim(ffsim::cli::Args),
    /// The client API from the shell: status, plan, grasp, release, abort, watch, …
    Client(client_cmd::ClientArgs),
    /// The main job: the door-mirror pick of §5 on the built-in simulator — plan, grasp,
    /// lift, rotate, bank, hold, put back, release — with a summary (--json for one JSON
    /// object). Exit 0 only on success.
    Demo(demo::DemoArgs),
    /// Re-run a recording's inputs through a fresh controller and compare every command bit
    /// for bit; prints the first divergence. Exit 0 only if identical.
    Replay(replay::ReplayArgs),
    /// The RT loop's timing on a real-time simulated bus while a grasp holds: percentiles
    /// and a histogram of the period error and of the feedback → command latency, by the
    /// daemon's clock (optionally on SCHED_FIFO and under competing load).
    BenchLoop(bench_loop::BenchLoopArgs),
    /// How often a pick succeeds in a world that is not the plan: parts × seeded trials of
    /// the lockstep demo, each with the part's seat, μ, joint friction and mass drawn from
    /// stated ranges; the success rate and the failures by phase and reason per part (a
    /// table, --json, --svg). The same seed gives the same JSON.
    BenchPicks(bench_picks::BenchPicksArgs),
}

/// `ffd serve`.
#[derive(Debug, clap::Args)]
#[command(after_help = serve::config::LOOKUP_ORDER)]
struct ServeArgs {
    /// Configuration (TOML, every key documented in config/ffd.toml); without it
    /// $FFHAND_CONFIG, then /etc/ffhand/ffd.toml, then the built-in defaults.
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Service prefix (overrides the configuration's).
    #[arg(long)]
    prefix: Option<String>,
    /// Write an MCAP recording here (overrides the configuration's `recording.path`).
    #[arg(long)]
    recording: Option<std::path::PathBuf>,
    /// Serve the live 3D view to Foxglove on this address, as 127.0.0.1:8765 (overrides the
    /// configuration's `foxglove.listen`; port 0: any free port, printed on stderr).
    #[arg(long, value_name = "ADDR")]
    foxglove: Option<String>,
}

fn serve_main(args: ServeArgs) -> Result<(), CliError> {
    let config_path = serve::config::locate_config(args.config.as_deref());
    let (mut cfg, text) = serve::Daemon::read_config(config_path.as_deref())
        .map_err(|e| CliError::input(e.to_string()))?;
    if let Some(p) = args.prefix {
        cfg.prefix = p;
    }
    if let Some(r) = args.recording {
        cfg.recording.path = r;
    }
    if let Some(a) = args.foxglove {
        cfg.foxglove.listen = a;
    }
    cfg.check().map_err(CliError::input)?;
    let daemon =
        serve::Daemon::from_config(cfg, text).map_err(|e| CliError::input(e.to_string()))?;
    eprintln!(
        "ffd: serving under prefix {:?}{}",
        daemon.config().prefix,
        if daemon.config().recording.path.as_os_str().is_empty() {
            String::new()
        } else {
            format!(
                ", recording to {}",
                daemon.config().recording.path.display()
            )
        }
    );
    match serve::run(daemon) {
        Ok(report) => {
            eprintln!("ffd: {}", report.summary());
            if let Some(live) = &report.live {
                eprintln!("ffd: foxglove live view: {live}");
            }
            match (&report.recording, &report.recorder) {
                (Some(p), Some(r)) => {
                    eprintln!(
                        "ffd: stopped; recording {} finished: {} file(s) kept, {} removed beyond keep_files, {} ticks not recorded{}",
                        p.display(),
                        r.files.len(),
                        r.removed_files,
                        r.dropped_ticks,
                        r.stopped
                            .as_ref()
                            .map_or(String::new(), |w| format!(" (it ended early: {w})"))
                    );
                }
                _ => eprintln!("ffd: stopped"),
            }
            Ok(())
        }
        Err(e) => Err(CliError::domain(e.to_string())),
    }
}

/// A failure with its exit status: 1 for a domain answer, 2 for bad input.
#[derive(Debug)]
pub struct CliError {
    /// Process exit status.
    pub status: u8,
    /// One line for stderr.
    pub message: String,
}

impl CliError {
    /// Bad input or usage (exit 2).
    pub fn input(message: impl Into<String>) -> Self {
        Self {
            status: 2,
            message: message.into(),
        }
    }

    /// A well-formed question whose answer is a failure (exit 1).
    pub fn domain(message: impl Into<String>) -> Self {
        Self {
            status: 1,
            message: message.into(),
        }
    }
}

/// Prints one JSON value as a line on stdout. A closed pipe (`ffd … | head`) is not an error.
pub fn print_json(value: &serde_json::Value) -> Result<(), CliError> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{value}").and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(CliError::input(format!("cannot write to stdout: {e}")))
        }
        _ => Ok(()),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Kin(args) => kin::run(args),
        Command::Forces(args) => forces::run(args),
        Command::Polyhedron(args) => polyhedron::run(args),
        Command::Plan(args) => plan::run(args),
        Command::PlanCatalogue(args) => catalogue::run(args),
        Command::Serve(args) => serve_main(args),
        Command::Sim(args) => return ffsim::cli::main_with(args),
        Command::Client(args) => client_cmd::run(args),
        Command::Demo(args) => demo::run(args),
        Command::Replay(args) => replay::run(args),
        Command::BenchLoop(args) => bench_loop::run(args),
        Command::BenchPicks(args) => bench_picks::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ffd: {}", e.message);
            ExitCode::from(e.status)
        }
    }
}
