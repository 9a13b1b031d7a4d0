#!/usr/bin/env bash
# The README's main job: BinnedDQN on 5FWD+HLT+CST against LexDQN on [5FWD,HLT,CST] and [HLT,5FWD,CST] on Ant-v4,
# two seeds, 300k steps each, two at a time (about 30 minutes on 2 cores), ending in the report in OUT/report/.
#   OUT=runs/main scripts/benchmark_main.sh [more sb3-lex benchmark options]
set -euo pipefail
exec python -m sb3_lex benchmark main --seeds 0-1 --workers "${WORKERS:-2}" --train-args "--eval-freq 50000" \
    -o "${OUT:-runs/main}" "$@"
