#!/usr/bin/env bash
# The cargo-fuzz target on the inbound MAVLink path (fuzz/fuzz_targets/inbound.rs), with
# AddressSanitizer, from the committed seeds. CI runs it briefly; for a long run:
#   FUZZ_SECONDS=3600 bash scripts/fuzz.sh
# `bash scripts/fuzz.sh build` only installs cargo-fuzz and builds; `run` only runs (CI builds
# beside another stage and runs later). A crash fails the script and leaves its input in
# fuzz/artifacts/inbound/.
# The toolchain here is stable: RUSTC_BOOTSTRAP lets it take the -Z sanitizer flag that
# cargo-fuzz passes (no nightly can be fetched on these machines).
# HALO_CI_TOOLS (where cargo-fuzz is installed) and HALO_FUZZ_TARGET_DIR come from CI's build
# cache (scripts/ci/build_cache.py); without them: ~/.cargo/bin and fuzz/target.
set -euo pipefail
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
seconds="${FUZZ_SECONDS:-20}"
mode="${1:-all}"
if [[ -n "${HALO_CI_TOOLS:-}" ]]; then
    export PATH="$HALO_CI_TOOLS/bin:$PATH"
fi
export RUSTC_BOOTSTRAP=1
cd "$repo_root/fuzz"

build() {
    if ! cargo fuzz --version >/dev/null 2>&1; then
        echo "fuzz: installing cargo-fuzz"
        local root=()
        [[ -n "${HALO_CI_TOOLS:-}" ]] && root=(--root "$HALO_CI_TOOLS")
        # Its own temporary target dir, not the workspace's.
        env -u CARGO_TARGET_DIR cargo install --quiet --locked "${root[@]}" cargo-fuzz --version 0.13.2
    fi
    CARGO_TARGET_DIR="${HALO_FUZZ_TARGET_DIR:-$repo_root/fuzz/target}" cargo fuzz build inbound
}

run() {
    local corpus="corpus/inbound"
    mkdir -p "$corpus"
    # The first corpus folder takes what the run finds; the seeds stay as committed.
    local log status=0
    log="$(mktemp)"
    CARGO_TARGET_DIR="${HALO_FUZZ_TARGET_DIR:-$repo_root/fuzz/target}" \
        cargo fuzz run inbound "$corpus" seeds/inbound -- \
        -max_total_time="$seconds" -print_final_stats=1 -rss_limit_mb=2048 >"$log" 2>&1 || status=$?
    if ((status != 0)); then
        tail -60 "$log"
        echo "fuzz: the inbound target failed (exit $status); its input is in fuzz/artifacts/inbound/"
        exit "$status"
    fi
    grep -E "^(Done|stat::number_of_executed_units|stat::average_exec_per_sec)" "$log"
    echo "fuzz: inbound ran ${seconds} s without a failure"
}

case "$mode" in
    build) build ;;
    run) run ;;
    all) build && run ;;
    *) echo "fuzz: usage: fuzz.sh [build|run|all]" >&2; exit 2 ;;
esac
