//! The `jamflow` binary: glue between the library crates and the command line.
//!
//! Exit codes: 0 success, 1 some tasks failed (or a run did not converge where that is an
//! error, or the file system filled up), 2 bad input (unreadable or malformed files, invalid
//! arguments), 3 `run --stop-after` reached its time budget with tasks left (rerun to resume),
//! 130 / 143 `run` stopped by SIGINT (Ctrl-C) / SIGTERM (rerun to resume).

use clap::{Parser, Subcommand};

mod cmd;
mod tasks;

#[derive(Parser)]
#[command(
    name = "jamflow",
    version,
    about = "Stress-controlled jamming of soft polyhedral grains: studies, analysis, figures"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the state of a packing file: N, shape, φ, cell, energy, stress, contacts.
    Inspect(cmd::inspect::Args),
    /// Structure and mechanics observables of a packing (RDF and T, face-face contacts, clusters, S2, stress).
    Analyze(cmd::analyze::Args),
    /// Jam N grains from a dilute random state by minimizing the generalized enthalpy.
    Jam(cmd::jam::Args),
    /// Continue a packing down a pressure ladder and extrapolate the jamming density φ_J.
    Ladder(cmd::ladder::Args),
    /// Apply an oscillatory or ramped shear stress to a jammed packing.
    Shear(cmd::shear::Args),
    /// Compare minimizers (preconditioned L-BFGS, unpreconditioned, FIRE, CG) on the same jams and ladders.
    Methods(cmd::methods::Args),
    /// Benchmarks of the kernels (overlap, evaluation, jam).
    Bench(cmd::bench::Args),
    /// Run the studies of pipeline.yaml (quick profile by default) into reports/, from the cache where possible.
    Run(cmd::run::Args),
    /// List every task of the plan, cached or to run, and why it would run.
    Plan(cmd::plan::Args),
    /// Validate pipeline.yaml and the studies in every profile without running.
    Check(cmd::check::Args),
    /// Write the task DAG as Graphviz (--dot).
    Dag(cmd::dag::Args),
    /// Verify or garbage-collect the content-hash cache.
    Cache(cmd::cache::Args),
    /// Export the data release (reports/data) as CSV or Parquet into a directory.
    Export(cmd::export::Args),
    /// Submit the DAG of pipeline.yaml to Slurm (sbatch, afterok dependencies), skipping what is cached.
    Slurm(cmd::slurm::Args),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect(a) => cmd::inspect::run(a),
        Command::Analyze(a) => cmd::analyze::run(a),
        Command::Jam(a) => cmd::jam::run(a),
        Command::Ladder(a) => cmd::ladder::run(a),
        Command::Shear(a) => cmd::shear::run(a),
        Command::Methods(a) => cmd::methods::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Plan(a) => cmd::plan::run(a),
        Command::Check(a) => cmd::check::run(a),
        Command::Dag(a) => cmd::dag::run(a),
        Command::Cache(a) => cmd::cache::run(a),
        Command::Export(a) => cmd::export::run(a),
        Command::Slurm(a) => cmd::slurm::run(a),
    };
    match result {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(cmd::exit_code(&e));
        }
    }
}
