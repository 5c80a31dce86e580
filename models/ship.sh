#!/usr/bin/env bash
# The shipped agent, end to end: train -> export f32 -> derive int8 -> check.
#
#   bash models/ship.sh            export f32 from runs/vo_agent/best_checkpoint.postcard
#                                  (if present), derive int8, check reproducibility
#   bash models/ship.sh --train    train first (rlvo train --config models/agent_vo.toml
#                                  --max-iterations 240, the shipped run's budget; about
#                                  25 min on 2 cores at 500 env-steps/s)
#   bash models/ship.sh --int8     only re-derive int8 from the shipped f32 blob
#
# Needs no data: the config trains on synthetic worlds and int8 calibrates on
# fixed synthetic training-range sequences. Every step is deterministic:
# re-running it on the same checkpoint gives byte-identical blobs (checked by
# the test at the end).
set -euo pipefail
cd "$(dirname "$0")/.."
# RLVO_PROFILE=dev skips the (long) release build of burn
PROFILE=${RLVO_PROFILE:-release}
RLVO=(cargo run --profile "$PROFILE" -q -p host-train --bin rlvo --)
CONFIG=models/agent_vo.toml
# the validated iteration the selection rule keeps (models/agent_vo.toml)
CKPT=runs/vo_agent/best_checkpoint.postcard
ITERATIONS=240
MODE=${1:-}

if [ "$MODE" = --train ]; then
    "${RLVO[@]}" train --config "$CONFIG" --max-iterations "$ITERATIONS"
fi
if [ "$MODE" != --int8 ] && [ -f "$CKPT" ]; then
    "${RLVO[@]}" export --checkpoint "$CKPT" --quant f32 --out models/agent_vo_f32.postcard
fi
"${RLVO[@]}" export --blob models/agent_vo_f32.postcard --config "$CONFIG" \
    --quant int8 --out models/agent_vo_int8.postcard
# re-export and compare bytes; the parity of host loop / rlvo run (/ QEMU)
cargo test --profile "$PROFILE" -q --test ship --test agent_parity
