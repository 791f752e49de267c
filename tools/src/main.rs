//! `servo-tools`: host-side rig, babbling data collection, training, export and evaluation.
use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod babble;
mod collect;
mod dataset;
mod export;
mod lm;
mod output;
mod plot;
mod rig;
mod train;

#[derive(Parser)]
#[command(
    name = "servo-tools",
    version,
    about = "Host-side tools of the servo firmware"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Start the simulated rig standalone (fake Movemaster on a PTY + sim camera socket).
    Rig(rig::Args),
    /// Collect babbling data (simulated rig in-process, or a serial port + camera).
    Collect(collect::Args),
    /// Train the networks from a data file and export them as Rust source.
    Train(train::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Rig(a) => rig::run(a),
        Command::Collect(a) => collect::run(a),
        Command::Train(a) => train::run(a),
    }
}
