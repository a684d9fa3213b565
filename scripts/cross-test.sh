#!/usr/bin/env bash
# Builds the workspace for the Jetson Orin (aarch64-unknown-linux-gnu) and runs its tests
# under qemu-user, with the arm64 lavapipe so the WGSL kernels run too. Also run by .ci/run.
#
#   bash scripts/cross-test.sh            # install what is missing, build, test
#   bash scripts/cross-test.sh deps       # only install the cross toolchain and arm64 packages
#   bash scripts/cross-test.sh build      # only build the test binaries (CI: beside another stage)
#   bash scripts/cross-test.sh test       # only run them
#   bash scripts/cross-test.sh --build    # all of the above, then cargo build --release
set -euo pipefail
repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo_root"
target=aarch64-unknown-linux-gnu
mode="${1:-all}"

deps() {
    sudo_cmd=()
    [[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
    missing=()
    # Installed, not merely known (`dpkg -s` also succeeds for a package removed but for its
    # configuration files).
    need() { dpkg-query -W -f='${db:Status-Abbrev}' "$1" 2>/dev/null | grep -q '^ii' || missing+=("$1"); }
    need gcc-aarch64-linux-gnu
    need qemu-user
    need libc6:arm64
    need mesa-vulkan-drivers:arm64
    need libvulkan1:arm64
    # `halo fly --camera` on the Orin (feature `gstreamer`): the arm64 GStreamer, beside the
    # native one. These packages are Multi-Arch: same, so apt installs both architectures.
    need libgstreamer1.0-dev:arm64
    need liborc-0.4-dev:arm64
    need libgstreamer-plugins-base1.0-0:arm64
    need gstreamer1.0-plugins-base:arm64
    if ((${#missing[@]})); then
        echo "cross-test: installing ${missing[*]}"
        dpkg --print-foreign-architectures | grep -qx arm64 || "${sudo_cmd[@]}" dpkg --add-architecture arm64
        "${sudo_cmd[@]}" apt-get update -qq
        DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq "${missing[@]}" >/dev/null
    fi
    rustup target list --installed | grep -qx "$target" || rustup target add "$target"
    gst_dev_unpack
}

# Debian 12's libgstreamer-plugins-base1.0-dev (gstreamer-app-1.0.pc, gstreamer-video-1.0.pc)
# is not Multi-Arch: same: installing its arm64 package removes the native one, and with it
# the native build's live camera. Its arm64 .deb is unpacked into a folder of the target's
# own instead, its .pc files pointed at the arm64 libraries apt installed above.
gst_dev="${CARGO_TARGET_DIR:-$repo_root/target}/$target/gst-plugins-base-dev"
gst_dev_unpack() {
    [[ -f "$gst_dev/pkgconfig/gstreamer-app-1.0.pc" ]] && return
    local scratch
    scratch="$(mktemp -d)"
    # `apt-get download` fetches the version of the arm64 runtime packages above; as root it
    # keeps the download itself (the sandbox user cannot write to a private scratch folder).
    (cd "$scratch" && apt-get download -qq -o APT::Sandbox::User=root libgstreamer-plugins-base1.0-dev:arm64) || {
        echo "cross-test: could not download libgstreamer-plugins-base1.0-dev:arm64" >&2
        return 1
    }
    dpkg-deb -x "$scratch"/libgstreamer-plugins-base1.0-dev_*_arm64.deb "$scratch/root"
    rm -rf "$gst_dev"
    mkdir -p "$gst_dev/pkgconfig" "$gst_dev/lib"
    local multiarch=/usr/lib/aarch64-linux-gnu pc lib
    for pc in "$scratch/root$multiarch"/pkgconfig/*.pc; do
        sed "s|^libdir=.*|libdir=$gst_dev/lib|" "$pc" >"$gst_dev/pkgconfig/$(basename "$pc")"
    done
    # The development links (libgstapp-1.0.so ...) name the runtime libraries apt installed.
    for lib in "$scratch/root$multiarch"/*.so; do
        ln -s "$multiarch/$(readlink "$lib")" "$gst_dev/lib/$(basename "$lib")"
    done
    rm -rf "$scratch"
}

# Linker and runner for the target. `-L /`: the arm64 packages live in Debian's multiarch
# paths under /, where the loader and lavapipe's ICD file are; with -L /usr/aarch64-linux-gnu
# wgpu hangs looking for the Vulkan ICD.
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
# Linked by the toolchain's own lld (through gcc's -fuse-ld, from rustc's gcc-ld folder):
# GNU ld takes about 3.5 s per test binary of ours, lld 0.1 s. The path is the toolchain's,
# the same in every clone, so the build cache stays valid.
gcc_ld="$(rustc --print sysroot)/lib/rustlib/x86_64-unknown-linux-gnu/bin/gcc-ld"
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUSTFLAGS="-C link-arg=-fuse-ld=lld -C link-arg=-B$gcc_ld"
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /"
export CC_aarch64_unknown_linux_gnu=aarch64-linux-gnu-gcc
# The gstreamer crates find the arm64 GStreamer through pkg-config: the unpacked folder above,
# then Debian's multiarch folders, never the host's .pc files.
export PKG_CONFIG_ALLOW_CROSS=1
export PKG_CONFIG_LIBDIR_aarch64_unknown_linux_gnu="$gst_dev/pkgconfig:/usr/lib/aarch64-linux-gnu/pkgconfig:/usr/share/pkgconfig"
# GStreamer scans its plugins in a helper process; an arm64 helper cannot be started from
# inside qemu-user, so it scans in-process.
export GST_REGISTRY_FORK=no
# The Orin's features: the networks on CUDA (tract-cuda builds, and falls back without a
# driver) and the live camera.
features=cuda,gstreamer
# tests/cli.rs spawns the halo binary itself; cargo's runner only wraps test executables.
export HALO_TEST_RUNNER="qemu-aarch64 -L /"
# The geofence property test runs 10^6 planner outputs natively; 10^5 under emulation.
export HALO_GUARD_CASES=100000
# The golden MiniLM test embeds all 44 reference sentences natively (~8 min emulated); under
# emulation 8 of them, spread evenly, and the two short int8-sensitive inputs.
export HALO_GOLDEN_SENTENCES=8

# Too heavy for instruction-by-instruction emulation, each with its reason:
skip=(
    # Six whole Table II missions plus determinism reruns: ~2 min native, hours under qemu.
    # The same code paths run in the unit tests of mapping, frontiers, planning and sim.
    --skip table_ii_missions_end_within_the_time_limit
    --skip the_same_seed_gives_the_same_result
    # Fifteen short missions through the CLI (table2, resume, two shards, merge): ~25 s
    # native, tens of minutes under qemu; the experiment's pieces have unit tests that run.
    --skip a_small_table2_writes_its_tables_and_plots_resumes_and_merges
    # `halo sim --mavlink` against the pymavlink vehicle: the mission is paced to the wall
    # clock, and emulated it runs slower than real time, so the link task gets too few
    # steps in the mission's 12 s for the 100-item upload or several hops. The link's
    # exchange with the same peer runs under qemu in the other mavlink_peer tests.
    --skip sim_sends_its_hops_as_repositions
    --skip sim_holds_its_hops_while_the_vehicle_is_far_from_the_area
    --skip sim_uploads_the_grid_graph_and_switches_mission_items
    # `halo sim --save-replay` (40 s of mission) then `halo fly` replaying it on the real
    # clock through two ONNX models: emulated, the pipeline cannot keep the replay's pace.
    # The replay reader, the tiny encoder and the link run under qemu in their unit tests.
    --skip fly_replays_a_recorded_sequence_against_the_peer
    # `halo recon` over 310 m of forest (156 rendered 640x480 frames, F3DR noise per pixel,
    # ICP per submap): ~40 s native each, an hour under qemu. The geometry's unit tests
    # (batching, scale, ICP, pose graph, reconstructor, simulated F3DR) run under qemu.
    --skip with_gps_the_map_is_metric_and_within_two_metres_chamfer
    --skip without_gps_the_pose_graph_with_icp_beats_the_naive_chain
    # Two `halo recon` out-and-back surveys (106 frames each), with and without loop
    # closure; the loop closer's unit tests run under qemu.
    --skip without_gps_loop_closures_pull_back_the_drift_of_an_out_and_back_survey
    # Two 2-minute missions, one through the whole learned-geometry pipeline: ~1 min
    # native, far longer emulated; the pipeline's pieces run under qemu in their unit tests.
    --skip a_mission_maps_with_the_learned_geometry
    # A whole 2-minute mission asking for the same goal twice, for its second task's score;
    # the scoring function's unit test runs under qemu.
    --skip a_task_that_begins_at_its_goal_scores_one
    # Two 40 s missions on two cost profiles, and two whole missions with and without a GPS
    # bias; the cost model's and the pose estimator's unit tests run under qemu.
    --skip jobs_are_charged_by_the_cost_model_and_late_ones_are_misses
    --skip a_gps_bias_moves_what_the_planner_sees_but_not_the_scores
    # `halo models fetch` from the package index, then a 20 s mission through the CLI from
    # another folder: the same Rust on both targets, and the mission minutes long emulated.
    --skip after_fetch_halo_sim_runs_from_any_folder
    # `halo fly --camera` against the pymavlink vehicle for 23 s on the real clock: emulated,
    # the pipeline cannot keep the camera's pace (the same reason as the replay above). That
    # the live camera builds and links for the Orin is checked by the build; a pipeline that
    # does not parse is still refused under qemu (its test runs).
    --skip fly_with_a_live_camera_then_lose_it
)

# Integration-test binaries every one of whose tests is skipped above are not built at all
# (recon: three `halo recon` surveys; experiment: the table2 CLI run; models: the fetch).
not_built=(recon experiment models)

# cargo's target selection: every library, binary and test binary but those above.
targets() {
    cargo metadata --no-deps --format-version 1 --locked | python3 -c '
import json, sys
skip = set(sys.argv[1:])
names = sorted({t["name"] for p in json.load(sys.stdin)["packages"] for t in p["targets"]
                if "test" in t["kind"] and t["name"] not in skip})
print(" ".join(["--lib", "--bins"] + [f"--test={n}" for n in names]))
' "${not_built[@]}"
}

# The `cross` profile (Cargo.toml): dependencies at a lighter opt-level, for build time.
build() {
    # With `cuda`: tract-cuda must build for the Orin, and (no driver under qemu) fall back;
    # with `gstreamer`: the live camera builds and links against the arm64 GStreamer.
    # shellcheck disable=SC2046
    cargo test --workspace --locked --features "$features" --target "$target" --profile cross --no-run $(targets)
}

# Two test binaries at a time (scripts/ci/run_test_binaries.py): one emulated binary leaves a
# core idle for much of its run. Last run's times, kept in the target folder, order them.
run_tests() {
    local times="${CARGO_TARGET_DIR:-target}/$target/cross-test-times.json"
    # shellcheck disable=SC2046
    cargo test --workspace --locked --features "$features" --target "$target" --profile cross --no-run \
        --message-format=json $(targets) |
        python3 scripts/ci/run_test_binaries.py --jobs 2 --runner "$HALO_TEST_RUNNER" \
            --times "$times" -- "${skip[@]}"
}

case "$mode" in
    deps) deps ;;
    build) build ;;
    test) run_tests ;;
    all | --build)
        deps
        start=$(date +%s)
        build
        built=$(date +%s)
        run_tests
        echo "cross-test: build $(($(date +%s) - start)) s in all, tests under qemu $(($(date +%s) - built)) s"
        if [[ "$mode" == "--build" ]]; then
            cargo build --release --locked --features "$features" --target "$target"
            ls -l "${CARGO_TARGET_DIR:-target}/$target/release/halo"
        fi
        ;;
    *) echo "cross-test: usage: cross-test.sh [deps|build|test|--build]" >&2; exit 2 ;;
esac
