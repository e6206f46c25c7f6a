#!/usr/bin/env bash
# Build and run the plain-C reference loop (amfc_loop.c) for issue 15 ("Lanes").
#
#   benches/c/run.sh                 # all builds, 5 repeats of ~0.3 s per variant (~30 s in all)
#   REPS=7 TARGET=0.5 benches/c/run.sh
#   CC=gcc-13 benches/c/run.sh       # another gcc (gcc >= 12; the checks use gcc's -fopt-info-vec)
#
# Binaries and logs go to $OUT (default /tmp/amfc_c_bench), never into the repository.
# Exit status is non-zero if a correctness check fails or the lane loop did not vectorise.
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
src="$here/amfc_loop.c"
CC="${CC:-gcc}"
REPS="${REPS:-5}"
TARGET="${TARGET:-0.3}"
OUT="${OUT:-/tmp/amfc_c_bench}"
mkdir -p "$OUT"

# Value-preserving flags shared by every build (README.md, "Flags"):
#   -ffp-contract=off   no fused multiply-add (the Rust engine fuses none; bit-identity needs it;
#                       -std=c11 implies it in gcc, the flag makes it explicit)
#   -fno-math-errno     sqrt is the bare instruction, as Rust's f64::sqrt
#   -fno-trapping-math  FP exceptions are not observed (LLVM's default for Rust); lets gcc
#                       if-convert the lane loop's selects
common="-std=c11 -Wall -Wextra -ffp-contract=off -fno-math-errno -fno-trapping-math"

flags_of() {
    grep -m1 '^flags' /proc/cpuinfo | tr ' ' '\n' | grep -x -E 'sse2|avx|avx2|fma|avx512f|avx512vl' |
        sort -u | tr '\n' ' '
}
cpu_flags="$(flags_of)"
has() { case " $cpu_flags " in *" $1 "*) return 0 ;; *) return 1 ;; esac; }

# label | optimisation flags
builds=("O2|-O2")
if has avx2; then
    if has avx512f; then
        builds+=("O3-avx2|-O3 -march=native -mno-avx512f")
    fi
    builds+=("O3-native|-O3 -march=native")
    if has avx512f; then
        builds+=("O3-native-zmm|-O3 -march=native -mprefer-vector-width=512")
    fi
else
    builds+=("O3-native|-O3 -march=native")
fi

echo "== machine"
echo "model name : $(lscpu | sed -n 's/^Model name: *//p' | head -1)"
echo "cpus       : $(nproc)   MHz (now): $(grep -m1 'cpu MHz' /proc/cpuinfo | sed 's/.*: //')"
echo "flags      : $cpu_flags"
echo "compiler   : $($CC --version | head -1)"
if $CC -march=native -Q --help=target >/dev/null 2>&1; then
    echo "native     : $($CC -march=native -Q --help=target 2>/dev/null |
        awk '$1=="-march=" {a=$2} $1=="-mprefer-vector-width=" {w=$2} END {print "-march=" a ", prefer-vector-width=" w}')"
fi
echo "load before: $(uptime)"
echo

lane_line="$(grep -n 'the lane loop: vectorised' "$src" | head -1 | cut -d: -f1)"
status=0
summary=()
for b in "${builds[@]}"; do
    label="${b%%|*}"
    opt="${b#*|}"
    bin="$OUT/amfc_loop_$label"
    echo "== build $label: $CC $opt $common"
    $CC $common $opt -DBUILD_LABEL="\"$label\"" "$src" -o "$bin" -lm \
        -fopt-info-vec-optimized="$OUT/$label.vec" 2>"$OUT/$label.cc.log" || {
        cat "$OUT/$label.cc.log"; exit 1; }
    # 1. the compiler's own report for the lane loop (one line per L = 4, 8, 16)
    vec="$(grep -E "amfc_loop\.c:$lane_line:[0-9]+: optimized: loop vectorized" "$OUT/$label.vec" |
        sed 's/.*using //' | sort -u | paste -sd ',' -)"
    # 2. the square roots in run_batch_8's machine code (packed = vectorised)
    objdump -d --no-show-raw-insn "$bin" >"$OUT/$label.dis"
    dis="$(awk '/<run_batch_8>:$/ {p=1; next} p && /^$/ {exit} p' "$OUT/$label.dis")"
    nx="$(grep -E 'v?sqrtpd' <<<"$dis" | grep -c -v -E 'ymm|zmm' || true)"
    ny="$(grep -E 'vsqrtpd' <<<"$dis" | grep -c 'ymm' || true)"
    nz="$(grep -E 'vsqrtpd' <<<"$dis" | grep -c 'zmm' || true)"
    ns="$(grep -c -E 'v?sqrtsd' <<<"$dis" || true)"
    nk="$(grep -c -E '%k[1-7]' <<<"$dis" || true)"
    echo "gcc -fopt-info-vec, lane loop (amfc_loop.c:$lane_line): ${vec:+loop vectorized using }${vec:-NOT VECTORISED}"
    echo "run_batch_8: sqrtpd xmm $nx, vsqrtpd ymm $ny, vsqrtpd zmm $nz, scalar sqrtsd $ns; AVX-512 mask-register uses $nk"
    if [ -z "$vec" ] || [ $((nx + ny + nz)) -eq 0 ]; then status=1; fi
    case "$nz:$ny:$nx" in
        0:0:0) isa="scalar" ;;
        0:0:*) isa="SSE2 2xf64" ;;
        0:*) if [ "$nk" -gt 0 ]; then isa="AVX-512VL 4xf64 (ymm)"; else isa="AVX2 4xf64"; fi ;;
        *) isa="AVX-512 8xf64 (zmm)" ;;
    esac
    "$bin" "$REPS" "$TARGET" | tee "$OUT/$label.txt" || status=1
    row="| $label | \`$opt\` | $isa"
    for v in "scalar" "batch L=4" "batch L=8" "batch L=16"; do
        cell="$(awk -v v="$v" -v l="$label" '$1==l && ($2" "$3==v || $2==v) {
            n=NF; printf "%.1f (%.1f)", $(n-3), $(n-2)}' "$OUT/$label.txt")"
        row="$row | ${cell:-?}"
    done
    summary+=("$row |")
    echo
done

echo "load after : $(uptime)"
echo
echo "== ns per run-step, median (min) of $REPS measurements of ~${TARGET} s each; 4000 RK4 steps per run"
echo "| build | flags (+ common) | lane loop (run_batch_8) | scalar | batch L=4 | batch L=8 | batch L=16 |"
echo "|---|---|---|---|---|---|---|"
printf '%s\n' "${summary[@]}"
echo
echo "common flags: $common"
[ "$status" -eq 0 ] && echo "all checks PASS" || echo "SOME CHECK FAILED (see above)"
exit "$status"
