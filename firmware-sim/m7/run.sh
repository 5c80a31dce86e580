#!/usr/bin/env bash
# Build the Cortex-M7 firmware image and run it on QEMU (mps2-an500).
#
#   bash firmware-sim/m7/run.sh                    build, report size, run on the CI replay
#   bash firmware-sim/m7/run.sh REPLAY BLOB [OUT]  run on a replay + agent blob; OUT gets
#                                                  the firmware's telemetry (postcard frames)
#   bash firmware-sim/m7/run.sh --build-only       build and report size only
#   bash firmware-sim/m7/run.sh --ci               as without arguments (what .ci/run calls)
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
# shellcheck disable=SC2086
cargo build --release ${RLVO_BUILD_STD:-} --target-dir "$TARGET_DIR"
ELF_BUILT=$TARGET_DIR/thumbv7em-none-eabihf/release/rlvo-m7
mkdir -p "$ROOT/target/m7"
ELF=$ROOT/target/m7/rlvo-m7.elf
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
# exit code 0/1 comes from the firmware's semihosting exit; timeout guards hangs
cd "$ROOT"
timeout 300 "${QEMU[@]}"
