#!/usr/bin/env bash
# The benchmark on a machine with a real GPU, through its Vulkan driver; keeps the reports.
#
#   bash benches/gpu.sh [RANGESIM] [OUT_DIR]
#
# RANGESIM defaults to target/release/rangesim (build it with `cargo build --release`), OUT_DIR
# to $OUT or bench-out/. Run from the repository root (the bench reads scenes/). It fails when
# the adapter wgpu would choose is a software rasteriser, so a run that silently fell back to
# lavapipe is never taken for a GPU figure.
set -euo pipefail
bin=${1:-target/release/rangesim}
out=${2:-${OUT:-bench-out}}
mkdir -p "$out"
export WGPU_BACKEND=${WGPU_BACKEND:-vulkan}
unset WGPU_ADAPTER_NAME
"$bin" adapters | tee "$out/adapters.txt"
if grep -Eiq '^\* .*(llvmpipe|lavapipe|swiftshader|software)' "$out/adapters.txt"; then
    echo "benches/gpu.sh: the chosen adapter is a software rasteriser; no GPU is visible" >&2
    exit 1
fi
"$bin" bench --verbose | tee "$out/bench.txt"
"$bin" bench --scaling | tee "$out/scaling.txt"
