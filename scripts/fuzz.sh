#!/usr/bin/env bash
# The cargo-fuzz target on the inbound MAVLink path (fuzz/fuzz_targets/inbound.rs), with
# AddressSanitizer, from the committed seeds. CI runs it briefly; for a long run:
#   FUZZ_SECONDS=3600 bash scripts/fuzz.sh
# A crash fails the script and leaves its input in fuzz/artifacts/inbound/.
# The toolchain here is stable: RUSTC_BOOTSTRAP lets it take the -Z sanitizer flag that
# cargo-fuzz passes (no nightly can be fetched on these machines).
set -euo pipefail
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
seconds="${FUZZ_SECONDS:-20}"

if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "fuzz: installing cargo-fuzz"
    cargo install --quiet --locked cargo-fuzz --version 0.13.2
fi
cd "$repo_root/fuzz"
corpus="corpus/inbound"
mkdir -p "$corpus"
export RUSTC_BOOTSTRAP=1
cargo fuzz build inbound
# The first corpus folder takes what the run finds; the seeds stay as committed.
log="$(mktemp)"
status=0
cargo fuzz run inbound "$corpus" seeds/inbound -- \
    -max_total_time="$seconds" -print_final_stats=1 -rss_limit_mb=2048 >"$log" 2>&1 || status=$?
if ((status != 0)); then
    tail -60 "$log"
    echo "fuzz: the inbound target failed (exit $status); its input is in fuzz/artifacts/inbound/"
    exit "$status"
fi
grep -E "^(Done|stat::number_of_executed_units|stat::average_exec_per_sec)" "$log"
echo "fuzz: inbound ran ${seconds} s without a failure"
