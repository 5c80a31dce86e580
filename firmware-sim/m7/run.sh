#!/usr/bin/env bash
# Build the Cortex-M7 firmware image and run it on QEMU (mps2-an500).
#
#   bash firmware-sim/m7/run.sh                    build, then the CI check (below)
#   bash firmware-sim/m7/run.sh REPLAY BLOB [OUT]  run on a replay + agent blob; OUT gets
#                                                  the firmware's telemetry (postcard frames)
#   bash firmware-sim/m7/run.sh --build-only       build and report size only
#   bash firmware-sim/m7/run.sh --ci               the CI check: a short replay (the
#       synthetic wall replay, 24 frames at 320x240, which the VO initialises on and
#       tracks, so the agent decides) and the shipped int8 blob
#       (models/agent_vo_int8.postcard) run on the host loop (`rlvo firmware`)
#       and on QEMU; the two telemetry streams must be byte-identical.
#
# The image runs int8 blobs; RLVO_M7_F32=1 builds the folded-f32 image instead
# (cargo feature `f32`, copied to target/m7/rlvo-m7-f32.elf).
#
# Route B (Debian rustc-web, see docs/firmware.md) is used when the caller
# exports RLVO_BUILD_STD / RLVO_EMBEDDED_TARGET_DIR (as .ci/run does).
# The ELF is copied to target/m7/rlvo-m7.elf, where the replay tests find it.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
cd "$HERE"

MODE=run
case "${1:-}" in
    --build-only) MODE=build; shift ;;
    --ci) shift ;;
esac

TARGET_DIR=${RLVO_EMBEDDED_TARGET_DIR:-$ROOT/target/m7}
export RUSTFLAGS="-C link-arg=-Tlink.x ${RLVO_M7_EXTRA_RUSTFLAGS:-}"
FEATURES=()
ELF_NAME=rlvo-m7.elf
if [ "${RLVO_M7_F32:-0}" = 1 ]; then
    FEATURES=(--features f32)
    ELF_NAME=rlvo-m7-f32.elf
fi
# shellcheck disable=SC2086
cargo build --release ${RLVO_BUILD_STD:-} --target-dir "$TARGET_DIR" "${FEATURES[@]}"
ELF_BUILT=$TARGET_DIR/thumbv7em-none-eabihf/release/rlvo-m7
mkdir -p "$ROOT/target/m7"
ELF=$ROOT/target/m7/$ELF_NAME
if [ "$ELF_BUILT" != "$ELF" ]; then
    cp "$ELF_BUILT" "$ELF"
fi

# Flash = what the image stores (vectors, code, read-only data, .data's
# initialiser); RAM = .data + .bss + .uninit (static state), stack excluded.
size -A "$ELF" | awk '
    $1 == ".vector_table" || $1 == ".text" || $1 == ".rodata" { flash += $2 }
    $1 == ".data" { flash += $2; ram += $2 }
    $1 == ".bss" || $1 == ".uninit" { ram += $2 }
    END { printf "firmware image: flash %d bytes (%.1f KiB), static RAM %d bytes (%.1f KiB)\n", flash, flash / 1024, ram, ram / 1024 }'

if [ "$MODE" = build ]; then
    exit 0
fi

QEMU=(qemu-system-arm -cpu cortex-m7 -machine mps2-an500 -nographic
    -semihosting-config enable=on,target=native -kernel "$ELF")
cd "$ROOT"
if [ $# -ge 2 ]; then
    # exit code 0/1 comes from the firmware's semihosting exit; timeout guards hangs
    exec timeout 600 "${QEMU[@]}" -append "$*"
fi

# --- the CI check -------------------------------------------------------------
# host tools run without RUSTC from route B (they are host builds)
HOST_ENV=(env -u RUSTC -u RUSTC_BOOTSTRAP -u LD_LIBRARY_PATH -u RUSTFLAGS)
RLVO=("${HOST_ENV[@]}" cargo run -q -p host-train --bin rlvo --)
CI_DIR=target/m7/ci
mkdir -p "$CI_DIR"
# (KITTI 07 squeezed to 320x240 does not initialise within 30 frames with the
# default VO config, so it would not exercise tracking or the agent)
INPUT=(--synthetic 24)
POLICY=(--blob models/agent_vo_int8.postcard)
if [ "${RLVO_M7_F32:-0}" = 1 ]; then
    POLICY=(--blob models/agent_vo_f32.postcard)
fi
"${RLVO[@]}" firmware "${INPUT[@]}" "${POLICY[@]}" --save-inputs "$CI_DIR" \
    --telemetry "$CI_DIR/host.telemetry" | tail -4
echo "--- QEMU Cortex-M7 ---"
rm -f "$CI_DIR/m7.telemetry"
timeout 600 "${QEMU[@]}" -append "$CI_DIR/seq.replay $CI_DIR/policy.blob $CI_DIR/m7.telemetry"
cmp "$CI_DIR/host.telemetry" "$CI_DIR/m7.telemetry"
echo "host loop and QEMU firmware telemetry are byte-identical ($(wc -c <"$CI_DIR/m7.telemetry") bytes)"
