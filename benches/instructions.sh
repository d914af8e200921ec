#!/usr/bin/env bash
# Instructions per unit of work (callgrind: the same count on a busy machine as on a quiet
# one, for the same build), for the figures the README quotes beside criterion's times:
#   bash benches/instructions.sh            every case
#   bash benches/instructions.sh step       the cases named
# Needs valgrind (Debian: apt-get install valgrind). Counts only inside the example's
# `measured` (setup excluded); a loop case's unit is a plant step, its path check and log
# rows included.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
command -v valgrind >/dev/null || { echo "benches/instructions.sh: valgrind not found" >&2; exit 1; }
cargo build --release -q --example instructions
bin=target/release/examples/instructions
cases=("$@")
if [ ${#cases[@]} -eq 0 ]; then
    cases=(evaluation step loop-pd loop-pd-logs-1khz loop-adaptive-robust loop-adaptive
           sample-pd sample-computed_torque sample-robust sample-adaptive
           sample-adaptive_robust sample-adaptive_robust_discrete sample-adaptive_robust_sampled)
fi
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
printf '| case | instructions per unit |\n|---|---|\n'
for case in "${cases[@]}"; do
    case "$case" in
        loop-*) n=2000 ;;  # two 1 s runs
        step) n=1000 ;;
        *) n=20000 ;;
    esac
    valgrind --tool=callgrind --toggle-collect='instructions::measured' \
        --callgrind-out-file="$out/$case.out" "$bin" "$case" "$n" 2>"$out/$case.err" >/dev/null
    total=$(awk '/^(summary|totals):/ {print $2; exit}' "$out/$case.out")
    units=$(awk '/^units:/ {print $2; exit}' "$out/$case.err")
    units=${units:-$n}
    printf '| %s | %s |\n' "$case" "$((total / units))"
done
