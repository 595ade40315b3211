#!/usr/bin/env bash
# Compile a folder emitted by `multiarm generate` the way embedded users will, and check it is
# embedded grade (issue 4):
#   * gcc and clang, -std=c99 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow
#     -Wcast-qual -Wstrict-prototypes -Wmissing-prototypes, double and float
#     (float adds -Wdouble-promotion), -O2 (gcc also -O1 float and -O3 double);
#   * arm-none-eabi-gcc -Os for Cortex-M7 double (-mcpu=cortex-m7 -mfpu=fpv5-d16
#     -mfloat-abi=hard) and Cortex-M4F float (-mcpu=cortex-m4 -mfpu=fpv4-sp-d16
#     -mfloat-abi=hard), printing arm-none-eabi-size;
#   * nm on every object: no heap or stdio symbol (malloc, free, calloc, realloc, printf,
#     fprintf, puts, ...), no mutable data (no .data/.bss symbols), and every defined
#     external symbol carries the prefix.
# A folder written by `multiarm generate --runtime` also has the control runtime's sources
# (runtime/src/*.c): they are compiled and checked with the model in every
# configuration above (its example, example/main.c, prints and is not checked here).
#
# Usage: .ci/compile_generated.sh [DIR]       (DIR default: generated/dual_puma560_rod)
# A missing compiler is an error, unless MULTIARM_ALLOW_MISSING_COMPILERS=1, which skips it
# with a notice (for machines without the cross toolchain; CI must not set it).
set -euo pipefail
if [ $# -ge 1 ]; then
    dir=$(cd "$1" && pwd)
else
    dir=$(cd "$(dirname "$0")/.." && pwd)/generated/dual_puma560_rod
fi
allow_missing=${MULTIARM_ALLOW_MISSING_COMPILERS:-0}
headers=("$dir"/*.h)
if [ ${#headers[@]} -ne 1 ] || [ ! -f "${headers[0]}" ]; then
    echo "compile_generated: expected exactly one header in $dir" >&2
    exit 1
fi
prefix=$(basename "${headers[0]}" .h)
macro=$(printf '%s' "$prefix" | tr '[:lower:]' '[:upper:]')_SINGLE_PRECISION
sources=("$dir"/*.c)
runtime_flags=()
if [ -d "$dir/runtime/src" ]; then
    sources+=("$dir"/runtime/src/*.c)
    runtime_flags=(-I"$dir" -I"$dir/runtime/include" -DMULTIARM_PREFIX="$prefix"
                   -DMULTIARM_PREFIX_UPPER="${macro%_SINGLE_PRECISION}"
                   "-DMULTIARM_MODEL_HEADER=\"$prefix.h\"")
fi
build=$(mktemp -d)
trap 'rm -rf "$build"' EXIT

strict=(-std=c99 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wcast-qual
        -Wstrict-prototypes -Wmissing-prototypes)
forbidden='^(malloc|free|calloc|realloc|printf|fprintf|sprintf|snprintf|vprintf|vfprintf|puts|fputs|putchar|fwrite|fopen|fclose|_?_?stdio.*|stdout|stderr|_impure_ptr)$'
failures=0

have() {
    if command -v "$1" >/dev/null 2>&1; then
        return 0
    fi
    if [ "$allow_missing" = "1" ]; then
        echo "SKIP  $1 not found (MULTIARM_ALLOW_MISSING_COMPILERS=1)"
        return 1
    fi
    echo "FAIL  $1 not found (set MULTIARM_ALLOW_MISSING_COMPILERS=1 to skip it)" >&2
    exit 1
}

# check_symbols NM OBJECT...: heap/stdio references, mutable data, unprefixed externals.
check_symbols() {
    local nm=$1; shift
    local obj bad
    for obj in "$@"; do
        bad=$("$nm" -u "$obj" | awk '{print $NF}' | grep -E "$forbidden" || true)
        if [ -n "$bad" ]; then
            echo "FAIL  $obj references heap/stdio symbols: $bad" >&2
            failures=$((failures + 1))
        fi
        # .data.rel.ro (a const table of function pointers in position-independent code) is
        # read-only once relocated, not state.
        bad=$("$nm" -f sysv "$obj" | awk -F'|' '$3 ~ /^ *[dDbBcCgGsS] *$/ && $7 !~ /data\.rel\.ro/ {
              gsub(/ /, "", $1); print $1}' || true)
        if [ -n "$bad" ]; then
            echo "FAIL  $obj has mutable data symbols: $bad" >&2
            failures=$((failures + 1))
        fi
        bad=$("$nm" -g --defined-only "$obj" | awk 'NF == 3 {print $3}' \
              | grep -v "^${prefix}_" || true)
        if [ -n "$bad" ]; then
            echo "FAIL  $obj exports symbols without the prefix ${prefix}_: $bad" >&2
            failures=$((failures + 1))
        fi
        echo "      undefined in $(basename "$obj"): $("$nm" -u "$obj" | awk '{print $NF}' | sort -u | tr '\n' ' ')"
    done
}

# compile LABEL CC FLAGS...: one object per source into $build/LABEL/
compile() {
    local label=$1 cc=$2; shift 2
    local out="$build/$label" src objs=()
    mkdir -p "$out"
    for src in "${sources[@]}"; do
        local obj="$out/$(basename "$src" .c).o"
        if ! "$cc" "$@" "${runtime_flags[@]}" -c "$src" -o "$obj"; then
            echo "FAIL  $label: $cc $* -c $src" >&2
            failures=$((failures + 1))
            return 0
        fi
        objs+=("$obj")
    done
    echo "OK    $label: $cc $*"
    printf '%s\n' "${objs[@]}" > "$out/objects"
}

objects() { cat "$build/$1/objects" 2>/dev/null || true; }

for cc in gcc clang; do
    have "$cc" || continue
    compile "$cc-double" "$cc" "${strict[@]}" -O2 "-D$macro=0"
    compile "$cc-float" "$cc" "${strict[@]}" -Wdouble-promotion -O2 "-D$macro=1"
    if [ "$cc" = gcc ]; then
        # gcc's flow-dependent warnings (-Wmaybe-uninitialized) differ between levels
        compile "gcc-O1-float" gcc "${strict[@]}" -Wdouble-promotion -O1 "-D$macro=1"
        compile "gcc-O3-double" gcc "${strict[@]}" -O3 "-D$macro=0"
    fi
    for p in double float; do
        mapfile -t objs < <(objects "$cc-$p")
        [ ${#objs[@]} -gt 0 ] || continue
        check_symbols nm "${objs[@]}"
        size "${objs[@]}" | sed "s|$build/||"
    done
done

if have arm-none-eabi-gcc; then
    m7=(-mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb)
    m4f=(-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb)
    compile "cortex-m7-double" arm-none-eabi-gcc "${strict[@]}" -Os "${m7[@]}" "-D$macro=0"
    compile "cortex-m4f-float" arm-none-eabi-gcc "${strict[@]}" -Wdouble-promotion -Os \
        "${m4f[@]}" "-D$macro=1"
    for label in cortex-m7-double cortex-m4f-float; do
        mapfile -t objs < <(objects "$label")
        [ ${#objs[@]} -gt 0 ] || continue
        check_symbols arm-none-eabi-nm "${objs[@]}"
        echo "      arm-none-eabi-size ($label, -Os):"
        arm-none-eabi-size "${objs[@]}" | sed "s|$build/||"
    done
    # The float build must call only single-precision libm functions.
    mapfile -t objs < <(objects cortex-m4f-float)
    if [ ${#objs[@]} -gt 0 ]; then
        dbl=$(arm-none-eabi-nm -u "${objs[@]}" | awk '{print $NF}' \
              | grep -E '^(sin|cos|tan|asin|acos|atan|atan2|sinh|cosh|tanh|exp|log|sqrt|pow|fabs|fmax|fmin|fmod|floor|ceil|hypot)$' || true)
        if [ -n "$dbl" ]; then
            echo "FAIL  float build calls double libm functions: $dbl" >&2
            failures=$((failures + 1))
        fi
    fi
fi

if [ "$failures" -ne 0 ]; then
    echo "compile_generated: $failures failure(s) in $dir" >&2
    exit 1
fi
echo "compile_generated: $dir OK"
