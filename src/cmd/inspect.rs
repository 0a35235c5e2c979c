//! `jamflow inspect FILE` (in construction).

/// Arguments of `jamflow inspect`.
#[derive(clap::Args)]
pub struct Args {
    /// Packing file (extended XYZ).
    pub file: std::path::PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<i32> {
    let _ = args;
    anyhow::bail!("inspect: in construction")
}
