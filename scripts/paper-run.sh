#!/usr/bin/env bash
# Run (or resume) the paper profile on a pinned binary, in pieces, against a cache outside the
# work tree (ARCHITECTURE.md, "Long studies and code changes").
#
#   scripts/paper-run.sh COMMIT [BUDGET] [TARGET...]     e.g. scripts/paper-run.sh 1a2b3c4 2h
#
# COMMIT is checked out into $PAPER_ROOT/src-COMMIT (a git worktree), built once into
# $PAPER_ROOT/bin/jamflow-COMMIT, and run there with JAMFLOW_CACHE_DIR=$PAPER_ROOT/cache, so
# later commits on main neither rebuild nor re-key the run. BUDGET (default 2h) is passed to
# `--stop-after`: no task starts after it; the run exits 3 while work remains, 0 when done.
# TARGETs (studies or task names), if any, limit the piece to what they need: leave out studies
# whose task code changed after COMMIT, which the release's binary will rerun anyway.
# Every piece appends to $PAPER_ROOT/logs/run.log. Rerun the same command to resume.
set -euo pipefail
commit=${1:?usage: scripts/paper-run.sh COMMIT [BUDGET]}
budget=${2:-2h}
targets=()
for t in "${@:3}"; do targets+=(--target "$t"); done
root=${PAPER_ROOT:-/work/paper}
repo=$(cd "$(dirname "$0")/.." && pwd)
full=$(git -C "$repo" rev-parse --short=7 "$commit")
src=$root/src-$full
bin=$root/bin/jamflow-$full
mkdir -p "$root/bin" "$root/logs" "$root/cache"
if [ ! -d "$src" ]; then
  git -C "$repo" worktree add --detach "$src" "$full"
fi
if [ ! -x "$bin" ]; then
  # The worktree gets its own target directory (never shared between checkouts); reuse the
  # dependencies already built in the main checkout's target by copying it in whole.
  if [ ! -d "$src/target" ] && [ -d "$repo/target" ]; then cp -a "$repo/target" "$src/target"; fi
  (cd "$src" && cargo build --release --bin jamflow)
  cp "$src/target/release/jamflow" "$bin"
fi
cd "$src"
echo "== $(date -u +%FT%TZ) piece start: $bin --profile paper --stop-after $budget ${targets[*]}" >> "$root/logs/run.log"
set +e
JAMFLOW_CACHE_DIR=$root/cache "$bin" run --profile paper -j 2 --quiet --stop-after "$budget" "${targets[@]}" >> "$root/logs/run.log" 2>&1
rc=$?
set -e
echo "== $(date -u +%FT%TZ) piece end: exit $rc" >> "$root/logs/run.log"
exit $rc
