//! One module per subcommand; each exposes `Args` (clap) and `run(Args) -> anyhow::Result<i32>`
//! returning the process exit code.

pub mod analyze;
pub mod bench;
pub mod bench_pipeline;
pub mod cache;
pub mod check;
pub mod dag;
pub mod export;
pub mod inspect;
pub mod jam;
pub mod ladder;
pub mod methods;
pub mod plan;
pub mod run;
pub mod shear;
pub mod slurm;

/// Exit code for an error that reached `main`: 2 when it is bad input ([`BadInput`] anywhere
/// in the chain), 1 otherwise.
pub fn exit_code(e: &anyhow::Error) -> i32 {
    if e.chain().any(|c| c.is::<BadInput>()) {
        2
    } else {
        1
    }
}

/// clap's parser of every floating-point argument: a number, and a finite one (NaN and
/// infinities are accepted nowhere, as in the pipeline's YAML). clap names the flag in the
/// error and exits with code 2.
pub fn finite(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err("expected a finite number (NaN and infinities are accepted nowhere)".into()),
        Err(e) => Err(format!("expected a finite number: {e}")),
    }
}

/// Marker error: the user's input (a file or an argument) is malformed. Wrap with
/// `anyhow::Error::new(BadInput(msg))` or `.context(...)` on top of it.
#[derive(Debug)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}
