//! A fake Slurm for tests: a bash `sbatch` written into a temporary directory that records its
//! arguments, assigns job ids and queues jobs; `sbatch --fake-run` then runs the queue like a
//! one-node cluster, in waves: every job whose `afterok` jobs all succeeded runs, all of a wave
//! at once (so concurrent jobs share the cache); a job with a failed or cancelled upstream is
//! cancelled (`--kill-on-invalid-dep=yes`). Shared by the pipeline crate's and the root's tests.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

const SCRIPT: &str = r##"#!/bin/bash
# Fake sbatch (tests only). State lives in STATE:
#   calls     one line per submission: its arguments, tab-separated
#   queue     id, upstream ids (comma-separated, or -), script; tab-separated
#   status/ID exit code of a job that ran, or `cancelled`
#   ran       `start ID` and `end ID STATUS` lines, in the order they happened
#   fail_at   (optional) number of the call that fails
#   stdout    (optional) what a successful call prints instead of the id
set -u
state=@STATE@
mkdir -p "$state/status"
touch "$state/queue" "$state/calls"

if [ "${1:-}" = "--fake-run" ]; then
  # Jobs finished by an earlier --fake-run do not count towards this one's exit status.
  before=" $(ls "$state/status" | tr '\n' ' ') "
  while :; do
    ids=(); pids=(); changed=0
    while IFS=$'\t' read -r id deps script; do
      [ -e "$state/status/$id" ] && continue
      ready=1
      if [ "$deps" != "-" ]; then
        for d in ${deps//,/ }; do
          s=$(cat "$state/status/$d" 2>/dev/null || echo pending)
          if [ "$s" = pending ]; then ready=0
          elif [ "$s" != 0 ]; then ready=cancel; break
          fi
        done
      fi
      if [ "$ready" = cancel ]; then echo cancelled > "$state/status/$id"; echo "cancel $id" >> "$state/ran"; changed=1; continue; fi
      [ "$ready" = 1 ] || continue
      out=$(sed -n 's/^#SBATCH --output=//p' "$script" | head -n 1)
      dir=$(sed -n 's/^#SBATCH --chdir=//p' "$script" | head -n 1)
      cpus=$(sed -n 's/^#SBATCH --cpus-per-task=//p' "$script" | head -n 1)
      echo "start $id" >> "$state/ran"
      ( cd "${dir:-.}" && SLURM_JOB_ID=$id SLURM_CPUS_PER_TASK=${cpus:-1} exec bash "$script" ) > "${out:-$state/slurm-$id.out}" 2>&1 < /dev/null &
      ids+=("$id"); pids+=($!)
    done < "$state/queue"
    for k in "${!pids[@]}"; do
      wait "${pids[$k]}"; rc=$?
      echo "$rc" > "$state/status/${ids[$k]}"
      echo "end ${ids[$k]} $rc" >> "$state/ran"
      changed=1
    done
    [ "$changed" = 1 ] || break
  done
  bad=0
  while IFS=$'\t' read -r id deps script; do
    case "$before" in *" $id "*) continue ;; esac
    s=$(cat "$state/status/$id" 2>/dev/null || echo pending)
    echo "$id $s"
    [ "$s" = 0 ] || bad=1
  done < "$state/queue"
  exit $bad
fi

printf '%s\t' "$@" >> "$state/calls"; echo >> "$state/calls"
calls=$(wc -l < "$state/calls")
if [ -f "$state/fail_at" ] && [ "$calls" -eq "$(cat "$state/fail_at")" ]; then
  echo "sbatch: error: Batch job submission failed: Invalid account or account/partition combination specified" >&2
  exit 1
fi
deps=-; script=""; parsable=0
for a in "$@"; do
  case "$a" in
    --dependency=afterok:*) deps=${a#--dependency=afterok:}; deps=${deps//:/,} ;;
    --parsable) parsable=1 ;;
    -*) ;;
    *) script=$a ;;
  esac
done
if [ ! -f "$script" ] || [ "$(head -c 2 "$script")" != "#!" ]; then
  echo "sbatch: error: Unable to open file $script (or not a batch script)" >&2; exit 1
fi
if [ "$deps" != "-" ]; then
  for d in ${deps//,/ }; do
    if ! cut -f1 "$state/queue" | grep -qx "$d"; then
      echo "sbatch: error: Batch job submission failed: Job dependency problem" >&2; exit 1
    fi
  done
fi
id=$((1000 + calls))
printf '%s\t%s\t%s\n' "$id" "$deps" "$script" >> "$state/queue"
if [ -f "$state/stdout" ]; then cat "$state/stdout"
elif [ "$parsable" = 1 ]; then echo "$id;fake"
else echo "Submitted batch job $id"
fi
"##;

/// A fake cluster's `sbatch` and state directory.
pub struct FakeSlurm {
    /// The `sbatch` script.
    pub sbatch: PathBuf,
    /// Its state directory.
    pub state: PathBuf,
}

/// One recorded sbatch call.
#[derive(Debug, Clone)]
pub struct Call {
    /// Its arguments.
    pub args: Vec<String>,
}

impl Call {
    /// The script argument (the last one).
    pub fn script(&self) -> &str {
        self.args.last().map(String::as_str).unwrap_or("")
    }

    /// The ids of `--dependency=afterok:`, in order.
    pub fn afterok(&self) -> Vec<String> {
        self.args
            .iter()
            .find_map(|a| a.strip_prefix("--dependency=afterok:"))
            .map(|d| d.split(':').map(String::from).collect())
            .unwrap_or_default()
    }
}

impl FakeSlurm {
    /// Write the fake `sbatch` into `dir/bin` with its state in `dir/state`.
    pub fn new(dir: &Path) -> FakeSlurm {
        let bin = dir.join("bin");
        let state = dir.join("state");
        std::fs::create_dir_all(&bin).unwrap();
        std::fs::create_dir_all(&state).unwrap();
        let sbatch = bin.join("sbatch");
        let quoted = format!("'{}'", state.to_string_lossy().replace('\'', "'\\''"));
        std::fs::write(&sbatch, SCRIPT.replace("@STATE@", &quoted)).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&sbatch, std::fs::Permissions::from_mode(0o755)).unwrap();
        FakeSlurm { sbatch, state }
    }

    /// Make the `n`-th call (1-based) fail like a rejected submission.
    pub fn fail_at(&self, n: usize) {
        std::fs::write(self.state.join("fail_at"), format!("{n}\n")).unwrap();
    }

    /// Make every successful call print `text` instead of the job id.
    pub fn print(&self, text: &str) {
        std::fs::write(self.state.join("stdout"), text).unwrap();
    }

    /// The calls so far.
    pub fn calls(&self) -> Vec<Call> {
        let s = std::fs::read_to_string(self.state.join("calls")).unwrap_or_default();
        s.lines()
            .map(|l| Call {
                args: l.trim_end_matches('\t').split('\t').map(String::from).collect(),
            })
            .collect()
    }

    /// Run every queued job in dependency order; returns (success, per-job `id status` lines).
    pub fn run(&self, envs: &[(&str, &Path)]) -> (bool, String) {
        let mut c = Command::new(&self.sbatch);
        c.arg("--fake-run");
        for (k, v) in envs {
            c.env(k, v);
        }
        let out = c.output().unwrap();
        (
            out.status.success(),
            format!(
                "{}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ),
        )
    }

    /// The `ran` log: `start ID`, `end ID STATUS`, `cancel ID` lines in order.
    pub fn ran(&self) -> String {
        std::fs::read_to_string(self.state.join("ran")).unwrap_or_default()
    }
}
