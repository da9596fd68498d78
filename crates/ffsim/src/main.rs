//! `ffsim`: the servo-bus simulator process (see `ffsim --help`).

use clap::Parser;

fn main() -> std::process::ExitCode {
    ffsim::cli::main_with(ffsim::cli::Args::parse())
}
