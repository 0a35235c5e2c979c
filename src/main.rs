//! The `jamflow` binary: glue between the library crates and the command line.
//!
//! Exit codes: 0 success, 1 some tasks failed (or a run did not converge where that is an
//! error), 2 bad input (unreadable or malformed files, invalid arguments).

use clap::{Parser, Subcommand};

mod cmd;

#[derive(Parser)]
#[command(name = "jamflow", version, about = "Stress-controlled jamming of soft polyhedral grains: studies, analysis, figures")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the state of a packing file: N, shape, φ, cell, energy, stress, contacts.
    Inspect(cmd::inspect::Args),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect(a) => cmd::inspect::run(a),
    };
    match result {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(cmd::exit_code(&e));
        }
    }
}
