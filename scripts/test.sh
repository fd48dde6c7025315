#!/usr/bin/env bash
# The test command: every test, the recording checks with the real tools included.
#
#   bash scripts/test.sh [CARGO TEST ARGS...]     e.g. bash scripts/test.sh --test recording_rerun
#
# The recording tests (tests/recording_*.rs, tests/py/) read the files back
# with rerun's CLI and the MCAP readers. This script keeps them in a Python
# venv outside the clone ($HOME/.cache/handsim-venv; made on the first run,
# kept while it imports the right versions), points the tests at it
# (HANDSIM_PYTHON), turns rerun's analytics off, and runs
# `cargo test --release` with the arguments given. CARGO_TARGET_DIR is
# respected when set.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

RERUN_VERSION=0.36.3
VENV="$HOME/.cache/handsim-venv"
PY_PACKAGES=("rerun-sdk==$RERUN_VERSION" mcap mcap-protobuf-support protobuf)
CHECK="import rerun, mcap, mcap_protobuf, google.protobuf, importlib.metadata as m; assert m.version('rerun-sdk') == '$RERUN_VERSION'"

fail() {
    echo "scripts/test.sh: error: $*" >&2
    exit 1
}

echo "== python tools for the recording tests ($VENV)"
if "$VENV/bin/python" -c "$CHECK" 2>/dev/null; then
    echo "   kept: it has rerun-sdk==$RERUN_VERSION, mcap, mcap-protobuf-support and protobuf"
else
    command -v python3 >/dev/null ||
        fail "python3 is not on PATH; install Python 3 (Debian/Ubuntu: sudo apt install python3 python3-venv)"
    python3 -c 'import venv, ensurepip' 2>/dev/null ||
        fail "python3 cannot make a venv (no venv/ensurepip module); install it (Debian/Ubuntu: sudo apt install python3-venv)"
    echo "   creating the venv and installing ${PY_PACKAGES[*]} (a few minutes, once)"
    python3 -m venv "$VENV" || fail "python3 -m venv $VENV failed (Debian/Ubuntu: sudo apt install python3-venv)"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "${PY_PACKAGES[@]}" ||
        fail "pip could not install ${PY_PACKAGES[*]} into $VENV (is PyPI reachable?)"
    "$VENV/bin/python" -c "$CHECK" ||
        fail "$VENV still does not import the packages with rerun-sdk==$RERUN_VERSION; remove it and run again"
    echo "   installed"
fi
export HANDSIM_PYTHON="$VENV/bin/python"
if [[ -n "${HANDSIM_SKIP_REAL_TOOLS:-}" ]]; then
    echo "   ignoring HANDSIM_SKIP_REAL_TOOLS=$HANDSIM_SKIP_REAL_TOOLS: this script runs the checks with the real tools"
    unset HANDSIM_SKIP_REAL_TOOLS
fi
"$HANDSIM_PYTHON" -m rerun analytics disable >/dev/null 2>&1 || true

echo "== cargo test --release${*:+ $*}${CARGO_TARGET_DIR:+ (CARGO_TARGET_DIR=$CARGO_TARGET_DIR)}"
exec cargo test --release "$@"
