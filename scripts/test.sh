#!/usr/bin/env bash
# The one test command. Installs coopctl from this checkout into the current python3
# (building the release extension with maturin), then runs the pure-Rust core tests,
# every Python test and the stub check against the built module. Any failure exits
# non-zero. Honours CARGO_TARGET_DIR; PYTHON selects another interpreter.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PYTHON="${PYTHON:-python3}"

step() { printf '\n==> %s\n' "$*"; }

step "install coopctl[test] from the checkout"
"$PYTHON" -m pip install ".[test]"

step "cargo test --release (pure-Rust core, no python feature)"
cargo test --release

step "pytest"
# pytest exits 5 when it collects no test: that is a broken suite, not a pass.
status=0
"$PYTHON" -m pytest -q || status=$?
if [ "$status" -eq 5 ]; then
    echo "scripts/test.sh: pytest collected no tests" >&2
    exit 1
elif [ "$status" -ne 0 ]; then
    exit "$status"
fi

step "mypy.stubtest coopctl._core"
# Run outside the checkout so that the installed package (runtime and stubs) is checked.
allowlist="$PWD/scripts/stubtest-allowlist.txt"
(cd "${TMPDIR:-/tmp}" && "$PYTHON" -m mypy.stubtest coopctl._core --allowlist "$allowlist")

step "all tests passed"
