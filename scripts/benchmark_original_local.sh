#!/usr/bin/env bash
# The original study's grid (zoo_hyperparams/grid_original.yml: 42 points) on this machine, one run per core.
# Run it again after a stop: finished runs are skipped, interrupted ones resume from their checkpoints.
#   SEEDS=0-4 WORKERS=16 OUT=runs/original scripts/benchmark_original_local.sh [more sb3-lex benchmark options]
set -euo pipefail
exec python -m sb3_lex benchmark original --seeds "${SEEDS:-0-4}" --workers "${WORKERS:-$(nproc)}" \
    -o "${OUT:-runs/original}" "$@"
