//! `frenetshift`: the command-line front end. Glue only: every algorithm lives in
//! a library crate.

mod bench;
mod frenet_cmd;
mod io;

use anyhow::Result;
use clap::{Parser, Subcommand};

/// Trajectory prediction that generalizes to unseen road layouts: Frenét+
/// normalization and the shift benchmark.
#[derive(Debug, Parser)]
#[command(name = "frenetshift", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Measure performance; prints figures against a baseline measured in the same run.
    Bench {
        #[command(subcommand)]
        what: bench::BenchCommand,
    },
    /// Transform points between city and Frenét coordinates along a reference path.
    Frenet(frenet_cmd::FrenetArgs),
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Bench { what } => bench::run(what),
        Command::Frenet(args) => frenet_cmd::run(&args),
    }
}
