#!/usr/bin/env bash
# Build the Cortex-M7 firmware image and run it on QEMU (mps2-an500).
#
#   bash firmware-sim/m7/run.sh                    build, then the CI check (below)
#   bash firmware-sim/m7/run.sh REPLAY BLOB [OUT [NAME=VALUE ...]]
#                                                  run on a replay + agent blob; OUT gets
#                                                  the firmware's telemetry (postcard frames);
#                                                  each NAME=VALUE is a VO setting
#                                                  (`Config::set`, e.g. grid_cell_min_px=25)
#   bash firmware-sim/m7/run.sh --build-only       build, report flash / RAM against the
#                                                  STM32H743-class budget
#   bash firmware-sim/m7/run.sh --ci               the CI check: a short replay (the
#       synthetic wall replay, 24 frames at 320x240, which the VO initialises on and
#       tracks, so the agent decides) and the shipped int8 blob
#       (models/agent_vo_int8.postcard) run on the host loop (`rlvo firmware`)
#       and on QEMU; the two telemetry streams must be byte-identical. Prints the
#       memory budget and the instructions per frame and per decision.
#
# The image is linked for an STM32H743-class map (memory-h743.x: 1 MiB image
# flash, 1 MiB model partition, 128 KiB DTCM stack, 512 KiB AXI SRAM, 256 KiB
# D2 SRAM), so the link fails when it does not fit. QEMU runs with
# `-icount shift=0`: 1 ns of virtual time per instruction, so the firmware's
# SysTick readings count instructions (docs/firmware.md, "Cost per frame").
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
# cortex-m7: the FPv5 unit with double precision of STM32H7 parts (and of
# QEMU's cortex-m7), so f64 maths runs on the FPU instead of in software
export RUSTFLAGS="-C link-arg=-Tlink.x -C target-cpu=cortex-m7 ${RLVO_M7_EXTRA_RUSTFLAGS:-}"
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

MAP=$HERE/memory-h743.x
if [ "${RLVO_M7_F32:-0}" = 1 ]; then
    MAP=$HERE/memory-mps2.x
fi
# bytes of a region of the memory map (LENGTH = 1M / 128K / bytes)
region_len() {
    awk -v r="$1" '$1 == r && $2 == ":" {
        l = $0; sub(/.*LENGTH *= */, "", l); sub(/[ ,].*/, "", l)
        n = l + 0; if (l ~ /K$/) n *= 1024; if (l ~ /M$/) n *= 1048576; print n }' "$MAP"
}
FLASH_LEN=$(region_len FLASH)
RAM_LEN=$(region_len RAM)
D2_LEN=$(region_len SRAM12)
DTCM_LEN=$(region_len DTCM)
MODELFLASH_LEN=$(region_len MODELFLASH)

# Flash = what the image stores (vectors, code, read-only data, .data's
# initialiser); AXI RAM = .data + .bss + .uninit (VO state and pyramids);
# D2 SRAM = .sram12 (the int8 model's f32 constants); the stack is DTCM (its
# peak comes from a run).
read -r FLASH_USED AXI_USED D2_USED < <(size -A "$ELF" | awk '
    $1 == ".vector_table" || $1 == ".text" || $1 == ".rodata" { flash += $2 }
    $1 == ".data" { flash += $2; ram += $2 }
    $1 == ".bss" || $1 == ".uninit" { ram += $2 }
    $1 == ".sram12" { d2 += $2 }
    END { print flash + 0, ram + 0, d2 + 0 }')
STATIC_RAM=$((AXI_USED + D2_USED))
pct() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%5.1f%%", 100 * a / b }'; }
kib() { awk -v a="$1" 'BEGIN { printf "%7.1f KiB", a / 1024 }'; }
echo "memory map: $(basename "$MAP") (the linker refuses an image that does not fit)"
printf '  %-26s %s of %s (%s)\n' "flash (image, bank 1)" "$(kib "$FLASH_USED")" "$(kib "$FLASH_LEN")" "$(pct "$FLASH_USED" "$FLASH_LEN")"
printf '  %-26s %s of %s (%s)\n' "AXI SRAM (.data, .bss)" "$(kib "$AXI_USED")" "$(kib "$RAM_LEN")" "$(pct "$AXI_USED" "$RAM_LEN")"
printf '  %-26s %s of %s (%s)\n' "D2 SRAM (.sram12)" "$(kib "$D2_USED")" "$(kib "$D2_LEN")" "$(pct "$D2_USED" "$D2_LEN")"
printf '  %-26s %s (stack peak: from a run)\n' "DTCM (stack)" "$(kib "$DTCM_LEN")"
echo "firmware image: flash $FLASH_USED bytes ($(kib "$FLASH_USED" | tr -s ' ')), static RAM $STATIC_RAM bytes ($(kib "$STATIC_RAM" | tr -s ' '))"

if [ "$MODE" = build ]; then
    exit 0
fi

# the budget against a run's report (the firmware's `memory:` line: stack peak)
budget_report() {
    local log=$1 stack
    stack=$(sed -n 's/.* \([0-9]*\) B at start-up, \([0-9]*\) B in the loop.*/\1 \2/p' "$log")
    read -r stack_init stack_loop <<<"$stack"
    local peak=$((stack_init > stack_loop ? stack_init : stack_loop))
    local total=$((STATIC_RAM + peak))
    printf '  %-26s %s of %s (%s); %d B in the loop\n' "DTCM stack peak" "$(kib "$peak")" "$(kib "$DTCM_LEN")" "$(pct "$peak" "$DTCM_LEN")" "$stack_loop"
    printf '  %-26s %s of the 512 KiB target (%s)\n' "static RAM + peak stack" "$(kib "$total")" "$(pct "$total" 524288)"
    printf '  %-26s %s of the 1 MiB target (%s)\n' "flash (image)" "$(kib "$FLASH_USED")" "$(pct "$FLASH_USED" 1048576)"
}

# instructions per frame and per decision from the firmware's report lines
insn_report() {
    local log=$1
    grep '^frame ' "$log" | sed -n 's/.* insn=\([0-9]*\) .*/\1/p' | sort -n | awk '
        { v[NR] = $1; s += $1 }
        END { if (NR == 0) exit; i = int(0.95 * NR + 0.999999); if (i < 1) i = 1
              printf "  VO + agent per frame:      mean %10.0f  p95 %10d  max %10d instructions (%d frames)\n", s / NR, v[i], v[NR], NR
              printf "  at 480 MHz, CPI 1:         mean %6.1f fps  p95 %6.1f fps  (targets: 16M mean = 30 fps, 32M p95 = 15 fps)\n", 480e6 / (s / NR), 480e6 / v[i] }'
    grep '^frame .*decision=agent' "$log" | sed -n 's/.* decide_insn=\([0-9]*\) forward_insn=\([0-9]*\) .*/\1 \2/p' | sort -n | awk '
        { d[NR] = $1; f[NR] = $2; s += $1; sf += $2; if ($2 > fm) fm = $2 }
        END { if (NR == 0) { print "  no agent decisions"; exit }
              i = int(0.95 * NR + 0.999999); if (i < 1) i = 1
              printf "  agent per decision:        mean %10.0f  p95 %10d  max %10d instructions (%d decisions; forward pass alone: mean %.0f, max %d; target 1M)\n", s / NR, d[i], d[NR], NR, sf / NR, fm }'
    grep '^frame ' "$log" | sed -n 's/.* track_insn=\([0-9]*\) .* finish_insn=\([0-9]*\).*/\1 \2/p' | awk '
        { t += $1; if ($1 > tm) tm = $1; f += $2; if ($2 > fm) fm = $2 }
        END { if (NR == 0) exit
              printf "  by stage, mean (max):      track %.0f (%d), finish/keyframe %.0f (%d)\n", t / NR, tm, f / NR, fm }'
}

# QEMU with instruction counting: virtual time = 1 ns per instruction, not
# paced by the host (so counts do not depend on the host's load)
QEMU=(qemu-system-arm -cpu cortex-m7 -machine mps2-an500 -nographic
    -icount shift=0,align=off,sleep=off
    -semihosting-config enable=on,target=native -kernel "$ELF")
cd "$ROOT"
if [ $# -ge 2 ]; then
    # exit code 0/1 comes from the firmware's semihosting exit; timeout guards hangs
    LOG=$(mktemp)
    trap 'rm -f "$LOG"' EXIT
    rc=0
    timeout 600 "${QEMU[@]}" -append "$*" | tee "$LOG" || rc=$?
    if [ "$rc" = 0 ]; then
        echo "--- budget (STM32H743 class) ---"
        budget_report "$LOG"
        echo "--- instructions (QEMU -icount) ---"
        insn_report "$LOG"
    fi
    exit "$rc"
fi

# --- the CI check -------------------------------------------------------------
# host tools run without RUSTC from route B (they are host builds)
HOST_ENV=(env -u RUSTC -u RUSTC_BOOTSTRAP -u LD_LIBRARY_PATH -u RUSTFLAGS)
# the demo build of rlvo (no `train` feature: `firmware` needs no burn, and a
# `-p host-train` build with burn would not reuse the workspace test build)
RLVO=("${HOST_ENV[@]}" cargo run -q -p host-train --no-default-features --bin rlvo --)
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
timeout 600 "${QEMU[@]}" -append "$CI_DIR/seq.replay $CI_DIR/policy.blob $CI_DIR/m7.telemetry" |
    tee "$CI_DIR/m7.log" | grep -v '^frame ' || true
grep -q '^ok$' "$CI_DIR/m7.log" || { echo "the firmware failed (log: $CI_DIR/m7.log)"; exit 1; }
# the method's self-check: a loop of known length counted through SysTick
awk '/^clock:/ { sub(/.*loop counted /, ""); sub(/\)/, ""); c = $1 }
     /^clock:/ { n = $0 } END { if (c == "" || c < 1999000 || c > 2001000) { print "instruction counting off: " n; exit 1 } }' "$CI_DIR/m7.log"
cmp "$CI_DIR/host.telemetry" "$CI_DIR/m7.telemetry"
echo "host loop and QEMU firmware telemetry are byte-identical ($(wc -c <"$CI_DIR/m7.telemetry") bytes)"
echo "--- budget (STM32H743 class) ---"
budget_report "$CI_DIR/m7.log"
echo "--- instructions (QEMU -icount, synthetic wall replay 320x240) ---"
insn_report "$CI_DIR/m7.log"
