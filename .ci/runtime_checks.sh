#!/usr/bin/env bash
# The C control runtime (runtime_c/, issue 5) around a generated folder:
#   1. configure + build + ctest, double and float (gcc, strict flags, test vectors from the
#      Python model: MULTIARM_REQUIRE_VECTORS=ON);
#   2. ASan + UBSan build: ctest, then the seeded fuzz driver for FUZZ_STEPS steps
#      (default 1 000 000); with clang also a libFuzzer run of FUZZ_SECONDS (default 20);
#   3. Cortex-M4F (float) and Cortex-M7 (double) cross-compiles of the runtime + generated code
#      with the same strict flags (arm-none-eabi-gcc -Os), nm checks of the runtime objects (no
#      heap / stdio, no mutable data, prefixed symbols, float build: single-precision libm
#      only), arm-none-eabi-size of the objects and of a linked firmware image
#      (examples/embedded_step.c, --gc-sections);
#   4. rt_loop: RT_CYCLES (default 1000) cycles at 7 ms, printing its figures.
#
# Usage: .ci/runtime_checks.sh [GENERATED_DIR]   (default generated/dual_puma560_rod)
# Env: PYTHON (default .venv/bin/python), FUZZ_STEPS, FUZZ_SECONDS, RT_CYCLES, JOBS.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
gen=$(cd "${1:-$root/generated/dual_puma560_rod}" && pwd)
python=${PYTHON:-$root/.venv/bin/python}
fuzz_steps=${FUZZ_STEPS:-1000000}
fuzz_seconds=${FUZZ_SECONDS:-20}
rt_cycles=${RT_CYCLES:-1000}
jobs=${JOBS:-$(nproc 2>/dev/null || echo 2)}
build=$(mktemp -d)
trap 'rm -rf "$build"' EXIT

manifest="$gen/manifest.json"
prefix=$("$python" -c 'import json,sys; print(json.load(open(sys.argv[1]))["prefix"])' "$manifest")
header=$("$python" -c 'import json,sys; print(json.load(open(sys.argv[1]))["files"]["header"])' "$manifest")
PREFIX=$(printf '%s' "$prefix" | tr '[:lower:]' '[:upper:]')
macro=${PREFIX}_SINGLE_PRECISION
mapfile -t gen_sources < <("$python" -c 'import json,sys; print("\n".join(json.load(open(sys.argv[1]))["files"]["sources"]))' "$manifest")
strict=(-std=c99 -Wall -Wextra -Wpedantic -Werror -Wdouble-promotion -Wconversion -Wshadow
        -Wcast-qual -Wstrict-prototypes -Wmissing-prototypes)

section() { printf '\n==== runtime_checks: %s\n' "$*"; }

# configure_build_test LABEL CMAKE_ARGS...
configure_build_test() {
    local label=$1; shift
    section "$label: configure, build, ctest"
    cmake -S "$root/runtime_c" -B "$build/$label" -DMULTIARM_GENERATED_DIR="$gen" \
        -DMULTIARM_PYTHON="$python" -DMULTIARM_REQUIRE_VECTORS=ON "$@" >"$build/$label.log"
    cmake --build "$build/$label" -j "$jobs" >>"$build/$label.log" 2>&1 \
        || { cat "$build/$label.log"; return 1; }
    (cd "$build/$label" && ctest --output-on-failure -j "$jobs")
}

configure_build_test double
"$build/double/test_law" | tail -2
configure_build_test float "-D$macro=ON"
"$build/float/test_law" | tail -2

configure_build_test asan -DMULTIARM_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo
section "asan: fuzz_step $fuzz_steps steps under ASan + UBSan"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$build/asan/fuzz_step" "$fuzz_steps" 2024

if command -v clang >/dev/null 2>&1; then
    section "clang asan + libFuzzer: ctest, fuzz_libfuzzer ${fuzz_seconds}s"
    CC=clang configure_build_test clang-asan -DMULTIARM_SANITIZE=ON \
        -DCMAKE_BUILD_TYPE=RelWithDebInfo
    mkdir -p "$build/corpus"
    (cd "$build" && ASAN_OPTIONS=detect_leaks=1 "$build/clang-asan/fuzz_libfuzzer" \
        -max_total_time="$fuzz_seconds" -seed=1 "$build/corpus" 2>&1 | tail -3)
else
    echo "runtime_checks: clang not found, libFuzzer run skipped"
fi

runtime_sources=("$root"/runtime_c/src/*.c)
section "host compiles of the runtime with the strict flags (${strict[*]})"
for cc in gcc clang; do
    command -v "$cc" >/dev/null 2>&1 || { echo "SKIP  $cc not found"; continue; }
    for sp in 0 1; do
        for src in "${runtime_sources[@]}"; do
            "$cc" "${strict[@]}" -O2 -DMULTIARM_PREFIX="$prefix" -DMULTIARM_PREFIX_UPPER="$PREFIX" \
                "-DMULTIARM_MODEL_HEADER=\"$header\"" -I"$gen" -I"$root/runtime_c/include" \
                "-D$macro=$sp" -c "$src" -o "$build/runtime_host.o"
        done
        echo "OK    $cc, $macro=$sp (${#runtime_sources[@]} sources)"
    done
done

section "Cortex-M cross-compiles (arm-none-eabi-gcc -Os, ${strict[*]})"
if ! command -v arm-none-eabi-gcc >/dev/null 2>&1; then
    if [ "${MULTIARM_ALLOW_MISSING_COMPILERS:-0}" = 1 ]; then
        echo "SKIP  arm-none-eabi-gcc not found (MULTIARM_ALLOW_MISSING_COMPILERS=1)"
    else
        echo "FAIL  arm-none-eabi-gcc not found" >&2
        exit 1
    fi
else
    defs=(-DMULTIARM_PREFIX="$prefix" -DMULTIARM_PREFIX_UPPER="$PREFIX"
          "-DMULTIARM_MODEL_HEADER=\"$header\"" -I"$gen" -I"$root/runtime_c/include")
    m4f=(-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb "-D$macro=1")
    m7=(-mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb "-D$macro=0")
    forbidden='^(malloc|free|calloc|realloc|printf|fprintf|sprintf|snprintf|puts|fputs|putchar|fwrite|fopen|fclose|_?_?stdio.*|stdout|stderr|_impure_ptr)$'
    failures=0
    for label in cortex-m4f-float cortex-m7-double; do
        if [ "$label" = cortex-m4f-float ]; then arch=("${m4f[@]}"); else arch=("${m7[@]}"); fi
        out="$build/$label"
        mkdir -p "$out"
        objs=()
        rt=()
        for src in "${runtime_sources[@]}" "${gen_sources[@]/#/$gen/}"; do
            obj="$out/$(basename "$src" .c).o"
            arm-none-eabi-gcc "${strict[@]}" -Os -ffunction-sections -fdata-sections \
                "${arch[@]}" "${defs[@]}" -c "$src" -o "$obj"
            objs+=("$obj")
            case "$src" in "$root"/runtime_c/src/*) rt+=("$obj") ;; esac
        done
        # the runtime's objects together (undefined: what they need from outside the runtime)
        rt_undefined=$(comm -23 <(arm-none-eabi-nm -u "${rt[@]}" | awk 'NF == 2 {print $2}' | sort -u) \
                                <(arm-none-eabi-nm --defined-only "${rt[@]}" | awk 'NF == 3 {print $3}' | sort -u))
        bad=$(printf '%s\n' "$rt_undefined" | grep -E "$forbidden" || true)
        [ -z "$bad" ] || { echo "FAIL  $label: runtime references $bad" >&2; failures=$((failures + 1)); }
        bad=$(arm-none-eabi-nm "${rt[@]}" | awk 'NF == 3 && $2 ~ /^[dDbBcCgGsS]$/ {print $3}' || true)
        [ -z "$bad" ] || { echo "FAIL  $label: runtime has mutable data $bad" >&2; failures=$((failures + 1)); }
        bad=$(arm-none-eabi-nm -g --defined-only "${rt[@]}" | awk 'NF == 3 {print $3}' | grep -v "^${prefix}_" || true)
        [ -z "$bad" ] || { echo "FAIL  $label: unprefixed symbols $bad" >&2; failures=$((failures + 1)); }
        if [ "$label" = cortex-m4f-float ]; then
            bad=$(arm-none-eabi-nm -u "${objs[@]}" | awk '{print $NF}' \
                  | grep -E '^(sin|cos|tan|asin|acos|atan|atan2|exp|log|sqrt|pow|fabs|fmax|fmin|fmod|floor|ceil|hypot)$' | sort -u || true)
            [ -z "$bad" ] || { echo "FAIL  float build calls double libm: $bad" >&2; failures=$((failures + 1)); }
        fi
        echo "OK    $label: runtime undefined: $(printf '%s\n' "$rt_undefined" | tr '\n' ' ')"
        echo "      arm-none-eabi-size ($label, -Os, objects):"
        arm-none-eabi-size "${objs[@]}" | sed "s|$out/||"
        arm-none-eabi-gcc "${strict[@]}" -Os -ffunction-sections -fdata-sections "${arch[@]}" \
            "${defs[@]}" "$root/runtime_c/examples/embedded_step.c" "${objs[@]}" \
            -specs=nano.specs -specs=nosys.specs -Wl,--gc-sections -lm -o "$out/embedded_step.elf"
        echo "      arm-none-eabi-size ($label, linked firmware image embedded_step.elf, --gc-sections):"
        arm-none-eabi-size "$out/embedded_step.elf" | sed "s|$out/||"
    done
    [ "$failures" -eq 0 ] || { echo "runtime_checks: $failures cross-compile failure(s)" >&2; exit 1; }
fi

section "rt_loop: $rt_cycles cycles at the 7 ms period (double, Release)"
"$build/double/rt_loop" "$rt_cycles"

echo
echo "runtime_checks: OK"
