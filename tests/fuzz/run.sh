#!/usr/bin/env bash
# Build the libFuzzer harnesses (clang, ASan + UBSan) and run each for a
# fixed number of executions.
#   tests/fuzz/run.sh [NAME...]        all harnesses (or the named ones)
# Environment: HIL_FUZZ_RUNS (default 20000 executions each), HIL_BUILD_DIR
# (default build; binaries go to $HIL_BUILD_DIR/fuzz), HIL_FUZZ_SEED (1),
# HIL_FUZZ_BUILD_ONLY=1 to only build. A harness whose firmware sources do
# not exist yet is reported as "skip" (exit status stays 0 for those).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
OUT=${HIL_BUILD_DIR:-build}
[[ $OUT = /* ]] || OUT=$ROOT/$OUT
OUT=$OUT/fuzz
RUNS=${HIL_FUZZ_RUNS:-20000}
SEED=${HIL_FUZZ_SEED:-1}
CC=${HIL_FUZZ_CC:-clang}
mkdir -p "$OUT"
command -v "$CC" >/dev/null || { echo "run.sh: error: $CC not found (apt-get install clang)" >&2; exit 2; }

CFLAGS=(-std=c11 -D_GNU_SOURCE -g -O1 -fno-omit-frame-pointer
        -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
        -Wall -Wextra -Werror -Wno-unused-function)
F=$ROOT/firmware

# The generated codecs' message list, taken from the header so a new DBC
# message is fuzzed without editing this file.
grep -o '^int hil_dbc_[a-z0-9_]*_unpack' "$F/proto/hil_dbc.h" \
  | sed 's/^int hil_dbc_/X(/; s/_unpack$/)/' > "$OUT/proto_msgs.def"

# name | sources (all must exist) | extra flags
HARNESSES=(
  "proto|$F/proto/hil_dbc.c|-I$F/proto -I$OUT"
  "isotp|$F/isotp/isotp.c|-I$F/isotp -I$F/hal/include"
  "fcl|$F/flight_ctrl/fc_fcl.c $F/core/fx_q16.c $F/core/fx.c|-I$F/flight_ctrl -I$F/core -I$F/hal/include"
  "hcan_decode|$ROOT/tools/lib/hcan/hcan_wire.c|-I$ROOT/tools/lib/hcan -I$F/hal/include $(pkg-config --cflags msgpack 2>/dev/null) LIBS:$(pkg-config --libs msgpack 2>/dev/null)"
  "faults_rules|$ROOT/plant/faults.c|-I$ROOT/plant -I$F/hal/include LIBS:-lm"
)
# Harnesses of parts that land later: each file tests/fuzz/fuzz_NAME.c may
# carry a line "// fuzz-build: SOURCES | FLAGS" (paths relative to the repo).
for h in "$ROOT"/tests/fuzz/fuzz_*.c; do
  n=$(basename "$h" .c); n=${n#fuzz_}
  spec=$(grep -m1 '^// fuzz-build:' "$h" || true)
  [ -n "$spec" ] || continue
  spec=${spec#// fuzz-build: }
  srcs=$(echo "${spec%%|*}" | xargs -n1 | sed "s|^|$ROOT/|" | xargs)
  flags=$(echo "${spec#*|}" | sed "s|-I\([^/ ]\)|-I$ROOT/\1|g")
  HARNESSES+=("$n|$srcs|$flags")
done

want=("$@")
status=0
for row in "${HARNESSES[@]}"; do
  IFS='|' read -r name srcs flags <<<"$row"
  if [ ${#want[@]} -gt 0 ] && [[ ! " ${want[*]} " =~ " $name " ]]; then continue; fi
  missing=""
  for s in $srcs; do [ -f "$s" ] || missing="$missing $s"; done
  if [ -n "$missing" ]; then echo "fuzz $name: skip (not built yet:$missing)"; continue; fi
  libs=""
  if [[ $flags == *LIBS:* ]]; then libs=${flags#*LIBS:}; flags=${flags%%LIBS:*}; fi
  bin=$OUT/fuzz_$name
  # shellcheck disable=SC2086
  if ! "$CC" "${CFLAGS[@]}" $flags -o "$bin" "$ROOT/tests/fuzz/fuzz_$name.c" $srcs $libs 2>"$OUT/$name.build.log"; then
    echo "fuzz $name: BUILD FAILED ($OUT/$name.build.log)"; cat "$OUT/$name.build.log" >&2; status=1; continue
  fi
  [ "${HIL_FUZZ_BUILD_ONLY:-0}" = 1 ] && { echo "fuzz $name: built $bin"; continue; }
  corpus=$OUT/corpus_$name
  rm -rf "$corpus"; mkdir -p "$corpus"
  seeds=()
  [ -d "$ROOT/tests/fuzz/corpus/$name" ] && seeds=("$ROOT/tests/fuzz/corpus/$name")
  # per-harness libFuzzer options: a line "// fuzz-opts: -max_len=128" in the harness
  opts=$(grep -m1 '^// fuzz-opts:' "$ROOT/tests/fuzz/fuzz_$name.c" | sed 's|^// fuzz-opts:||' || true)
  t0=$(date +%s.%N)
  # shellcheck disable=SC2086
  if "$bin" -runs="$RUNS" -seed="$SEED" -max_len=512 -timeout=10 -rss_limit_mb=1024 -malloc_limit_mb=256 \
       $opts -artifact_prefix="$OUT/crash_${name}_" "$corpus" "${seeds[@]}" >"$OUT/$name.log" 2>&1; then
    t1=$(date +%s.%N)
    cov=$(grep -a -o 'cov: [0-9]*' "$OUT/$name.log" | tail -1 || true)
    printf 'fuzz %s: ok %s runs, %s, %.1f s\n' "$name" "$RUNS" "${cov:-cov: ?}" "$(echo "$t1 - $t0" | bc)"
  else
    echo "fuzz $name: FAILED (log $OUT/$name.log; crash input $OUT/crash_${name}_*)"
    tail -30 "$OUT/$name.log" >&2
    status=1
  fi
done
exit $status
