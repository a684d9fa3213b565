#!/usr/bin/env bash
# The simulator's speed as a ratio: the default mission (release, CPU kernels) with this
# checkout's binary against another revision's, run alternately in one hyperfine session so
# both see the same machine. Each run also prints its own real-time factor.
#
#   bash scripts/bench-sim.sh                 # against 716750d (before the rasterizer)
#   bash scripts/bench-sim.sh REV [RUNS]      # against REV, RUNS runs each (default 10)
#   HALO_BENCH_ARGS="--mission forest-hard" bash scripts/bench-sim.sh
#
# Both builds share one target directory (dependencies are built once); the other revision
# is checked out in a git worktree under it. Needs the models (scripts/setup.sh).
set -euo pipefail
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
base="${1:-716750d}"
runs="${2:-10}"
work="${HALO_BENCH_DIR:-$repo_root/target/bench-sim}"
args="${HALO_BENCH_ARGS:-} --backend cpu --no-record --no-progress"
mkdir -p "$work"

if ! command -v hyperfine >/dev/null; then
    sudo_cmd=()
    [[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
    "${sudo_cmd[@]}" apt-get update -qq
    DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq hyperfine >/dev/null
fi

base_tree="$work/base-$base"
if [[ ! -d "$base_tree" ]]; then
    git -C "$repo_root" worktree add --detach "$base_tree" "$base"
fi
export CARGO_TARGET_DIR="$work/target"
(cd "$base_tree" && cargo build --release --locked --bin halo)
cp "$CARGO_TARGET_DIR/release/halo" "$work/halo-$base"
(cd "$repo_root" && cargo build --release --locked --bin halo)
cp "$CARGO_TARGET_DIR/release/halo" "$work/halo-head"

# Both read the models from the checkout's models/.
cd "$repo_root"
for binary in "halo-$base" "halo-head"; do
    echo "== $binary"
    # shellcheck disable=SC2086
    "$work/$binary" sim $args 2>/dev/null | grep -E "real time|feature bytes"
done
# shellcheck disable=SC2086
hyperfine --warmup 1 --runs "$runs" --export-json "$work/hyperfine.json" \
    -n "$base" "$work/halo-$base sim $args" \
    -n head "$work/halo-head sim $args"
