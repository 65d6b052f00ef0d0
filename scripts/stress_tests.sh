#!/usr/bin/env bash
# Run the whole test suite N times in a row (default 10) while a CPU-burning process occupies
# every core, to show that the suite does not flake on a loaded machine.
#
#   scripts/stress_tests.sh [N]
#
# The burners are started and stopped here, by PID. Each run's output is kept in a temporary
# folder, named at the end; the exit status is 0 only if every run passed.
set -u
n=${1:-10}
case "$n" in ''|*[!0-9]*) echo "usage: $0 [N]  (N a positive whole number)" >&2; exit 2;; esac
cd "$(dirname "$0")/.." || exit 2
py=.venv/bin/python
if [ ! -x "$py" ]; then
    echo "$0: no .venv here: run 'make setup' first" >&2
    exit 2
fi
logs=$(mktemp -d -t hydroelastic_stress.XXXXXX)
pids=()
stop_burners() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done
    for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
    pids=()
}
trap stop_burners EXIT
trap 'stop_burners; exit 130' INT TERM
cores=$(nproc)
for _ in $(seq "$cores"); do
    "$py" -c 'while True: pass' &
    pids+=("$!")
done
echo "stress: $n runs of the whole suite with $cores CPU burners (pids ${pids[*]}); logs in $logs"
passed=0
failed=0
for i in $(seq "$n"); do
    start=$(date +%s)
    if "$py" -m pytest -q -p no:cacheprovider test > "$logs/run$i.log" 2>&1; then
        passed=$((passed + 1))
        verdict=passed
    else
        failed=$((failed + 1))
        verdict=FAILED
    fi
    echo "run $i/$n: $verdict in $(( $(date +%s) - start )) s: $(tail -n 1 "$logs/run$i.log")"
    if [ "$verdict" = FAILED ]; then
        grep -E '^(FAILED|ERROR) ' "$logs/run$i.log" | sed 's/^/    /'
    fi
done
stop_burners
echo "stress: $passed of $n runs passed, $failed failed (logs in $logs)"
[ "$failed" -eq 0 ]
