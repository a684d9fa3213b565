# Sourced by .ci/run: `stage NAME COMMAND...` runs one CI stage and records its time;
# `stage_background NAME COMMAND...` starts one beside the next stages, and `stage_wait NAME`
# joins it. The table of stage times is printed when the run ends, passed or failed, so the
# next slow stage is seen at once.

ci_start=$(date +%s)
ci_stage_names=()
ci_stage_seconds=()
ci_stage_results=()
declare -A ci_background_pid=()
declare -A ci_background_start=()
declare -A ci_background_log=()

ci_record() {
    ci_stage_names+=("$1")
    ci_stage_seconds+=("$2")
    ci_stage_results+=("$3")
}

stage() {
    local name="$1"
    shift
    echo "::: stage $name: $*"
    local start status=0
    start=$(date +%s)
    "$@" || status=$?
    ci_record "$name" "$(($(date +%s) - start))" "$([[ $status -eq 0 ]] && echo ok || echo "FAILED ($status)")"
    return "$status"
}

stage_background() {
    local name="$1"
    shift
    local log
    log="$(mktemp -t "ci-$name.XXXXXX")"
    echo "::: stage $name (beside the next stages, log $log): $*"
    ci_background_start[$name]=$(date +%s)
    ci_background_log[$name]="$log"
    # Its own process group, so stopping it stops the builds it started too; not its own
    # session (setsid): with the kernel's autogroup scheduling a new session is a new CPU
    # group with an equal share, and the stage's `nice -n 19` would then no longer yield the
    # cores to the native build and tests.
    python3 -c 'import os, sys; os.setpgid(0, 0); os.execvp(sys.argv[1], sys.argv[1:])' \
        "$@" >"$log" 2>&1 &
    ci_background_pid[$name]=$!
}

stage_wait() {
    local name="$1" status=0
    wait "${ci_background_pid[$name]}" || status=$?
    echo "::: stage $name output:"
    cat "${ci_background_log[$name]}"
    ci_record "$name (beside)" "$(($(date +%s) - ci_background_start[$name]))" \
        "$([[ $status -eq 0 ]] && echo ok || echo "FAILED ($status)")"
    unset "ci_background_pid[$name]"
    return "$status"
}

ci_report() {
    local status=$?
    # A stage still running beside the others when one failed: stop it, it cannot land.
    local name
    for name in "${!ci_background_pid[@]}"; do
        kill -- "-${ci_background_pid[$name]}" 2>/dev/null || kill "${ci_background_pid[$name]}" 2>/dev/null || true
        ci_record "$name (beside)" "$(($(date +%s) - ci_background_start[$name]))" "stopped"
    done
    echo
    echo "ci: stage times"
    local i
    for i in "${!ci_stage_names[@]}"; do
        printf '  %-22s %6d s  %s\n' "${ci_stage_names[$i]}" "${ci_stage_seconds[$i]}" "${ci_stage_results[$i]}"
    done
    printf '  %-22s %6d s  %s\n' "total" "$(($(date +%s) - ci_start))" \
        "$([[ $status -eq 0 ]] && echo ok || echo "FAILED ($status)")"
    return "$status"
}
trap ci_report EXIT
