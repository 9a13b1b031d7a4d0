#!/usr/bin/env bash
# The original study's grid on a Ray cluster: one Ray task per run (1 CPU each), retried when its worker dies.
# Start the cluster first (the package installed on every machine, the output folder on storage they all share):
#   head:    ray start --head --port=6379
#   workers: ray start --address=HEAD_IP:6379
# then, on the head:
#   SEEDS=0-4 OUT=/shared/runs/original scripts/benchmark_original_ray.sh [more sb3-lex benchmark options]
set -euo pipefail
exec python -m sb3_lex benchmark original --seeds "${SEEDS:-0-4}" --executor ray --address "${RAY_ADDRESS:-auto}" \
    -o "${OUT:?set OUT to a folder on storage that every machine of the cluster shares}" "$@"
