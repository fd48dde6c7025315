#!/usr/bin/env bash
# Side-by-side benchmark: the same quasistatic problem (lab/examples/peer_problem.rs)
# solved by handsim and by pbatoolkit 0.0.11 + CHOLMOD (pbat_peer.py), in
# alternating rounds; prints the table of docs/performance.md (a peer side by side).
#
# Usage: lab/peers/run.sh [ROUNDS]   (default 3 rounds of each)
#   CARGO_TARGET_DIR   where cargo builds (default: target)
#   PEER_OUT           output folder (default: lab/peers/out)
#
# Installs what it needs: Debian's libsuitesparse-dev (apt-get, as root) for
# scikit-sparse, a venv in lab/peers/.venv with pbatoolkit==0.0.11, scipy
# and scikit-sparse==0.4.15, and Debian's OpenBLAS unpacked (not installed)
# into lab/peers/.openblas for CHOLMOD, whose system BLAS is the
# unoptimized reference BLAS (CHOLMOD factorizes 2.5-3x slower with it).
set -euo pipefail
cd "$(dirname "$0")/../.."
PEERS=lab/peers
VENV=$PEERS/.venv
PY=$VENV/bin/python
OUT=${PEER_OUT:-$PEERS/out}
ROUNDS=${1:-3}
TARGET=${CARGO_TARGET_DIR:-target}

if ! [ -e /usr/include/suitesparse/cholmod.h ]; then
    apt-get update
    DEBIAN_FRONTEND=noninteractive apt-get install -y libsuitesparse-dev
fi
if ! [ -x "$PY" ]; then
    python3 -m venv "$VENV"
fi
if ! "$PY" -c "import pbatoolkit, scipy, sksparse.cholmod" 2>/dev/null; then
    "$VENV/bin/pip" install -q pbatoolkit==0.0.11 scipy scikit-sparse==0.4.15
fi
BLAS_DIR=$PEERS/.openblas/usr/lib/x86_64-linux-gnu/openblas-pthread
if ! [ -e "$BLAS_DIR/libblas.so.3" ]; then
    mkdir -p "$PEERS/.openblas"
    (cd "$PEERS/.openblas" && apt-get download libopenblas0-pthread && dpkg -x libopenblas0-pthread_*.deb .) ||
        echo "warning: no OpenBLAS; CHOLMOD uses the system BLAS"
fi
if [ -e "$BLAS_DIR/libblas.so.3" ]; then
    export LD_LIBRARY_PATH="$PWD/$BLAS_DIR${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
fi

CARGO_TARGET_DIR=$TARGET cargo build --release --no-default-features -p handsim-lab --example peer_problem
EX=$TARGET/release/examples/peer_problem

rm -rf "$OUT"
"$EX" write "$OUT"
"$PY" $PEERS/pbat_peer.py check "$OUT"
for ((r = 0; r < ROUNDS; r++)); do
    "$EX" solve "$OUT" "$r"
    "$PY" $PEERS/pbat_peer.py solve "$OUT" "$r"
done
echo
"$PY" $PEERS/pbat_peer.py report "$OUT" | tee "$OUT/report.md"
