#!/usr/bin/env bash
# Mission upload time against the pymavlink vehicle (tests/peers/mavlink_vehicle.py): `halo
# sim --mavlink` in mission mode uploads the waypoint graph; the grid spacing sets how many
# items. Prints the items and the upload's time from MISSION_COUNT to MISSION_ACK as the
# vehicle saw it (its report's upload_s; any halo build) and as halo did (result.json's
# link.link.last_upload_ms, in builds that have it).
# Usage: scripts/bench-upload.sh [SPACING_M...]   (default: 28 9, about 100 and 1000 items)
#        HALO=path/to/halo scripts/bench-upload.sh   (another build, for a side-by-side run)
#        TIME_LIMIT_S=150 ...   (mission seconds, paced to the wall; default 40)
set -euo pipefail
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
halo="${HALO:-$repo_root/target/release/halo}"
[[ -x "$halo" ]] || { echo "bench-upload: no $halo (cargo build --release, or set HALO)" >&2; exit 1; }
spacings=("$@")
((${#spacings[@]})) || spacings=(28 9)
time_limit="${TIME_LIMIT_S:-40}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

for spacing in "${spacings[@]}"; do
    cat >"$tmp/link.toml" <<TOML
[link]
mode = "mission"
grid_spacing_m = $spacing
[link.signing]
enabled = false
TOML
    # The vehicle 100 m inside the default world's south-west corner; no request dropped.
    PYTHONPATH="$repo_root/.py-peers" MAVLINK20=1 python3 "$repo_root/tests/peers/mavlink_vehicle.py" \
        --drop-request -1 --silence-after 1000000 --duration-s "$((time_limit + 50))" \
        --lat-e7 399505000 --lon-e7 -751850300 >"$tmp/peer.out" &
    peer=$!
    for _ in $(seq 50); do [[ -s "$tmp/peer.out" ]] && break; sleep 0.1; done
    port="$(head -n1 "$tmp/peer.out")"
    "$halo" -q sim --config "$tmp/link.toml" --time-limit "$time_limit" --no-progress --no-record \
        --mavlink "udpout:127.0.0.1:$port" --out "$tmp/out" >/dev/null 2>"$tmp/halo.err" || true
    wait "$peer" || true
    python3 - "$tmp/out/result.json" "$tmp/peer.out" "$spacing" <<'PY'
import json, sys
link = json.load(open(sys.argv[1]))["link"]
peer = json.loads(open(sys.argv[2]).read().splitlines()[1])
seen = peer["upload_s"]
print(f"grid {sys.argv[3]} m: {link['graph_nodes']} items; vehicle saw "
      f"{'no finished upload' if seen is None else f'{seen * 1000:.0f} ms'}, "
      f"halo {link['link'].get('last_upload_ms')} ms; uploads failed {link['uploads_failed']}")
PY
done
