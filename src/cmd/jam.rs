//! `jamflow jam` (in construction).

/// Arguments of `jamflow jam`.
#[derive(clap::Args)]
pub struct Args {}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<i32> {
    let _ = args;
    anyhow::bail!("jam: in construction")
}
