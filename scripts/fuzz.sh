#!/usr/bin/env bash
# The libFuzzer targets of fuzz/ (the scene parser, the HTTP layer), built with clang under
# AddressSanitizer + UndefinedBehaviorSanitizer, each run for a bounded time from the committed
# seed corpus (fuzz/corpus/; what a run finds new goes to a scratch copy, not into the tree).
# Prints each target's executions and coverage; exits non-zero on any finding (crash, hang,
# leak, UB, a contract break: see the top of each target), leaving the input in build-fuzz/.
#   bash scripts/fuzz.sh [SECONDS_PER_TARGET]   (default 120; HOPPER_FUZZ_SEED, default 1: CI
#                                               repeats the same search, a finding stays found)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-120}"
export DEBIAN_FRONTEND=noninteractive
missing=()
for p in clang libclang-rt-14-dev libomp-14-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
  -DHOPPER_NATIVE=OFF -DHOPPER_FUZZ=ON -DHOPPER_SANITIZE=address,undefined >/dev/null
cmake --build build-fuzz -j"$(nproc)" --target fuzz_scene fuzz_http
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
export ASAN_OPTIONS=detect_leaks=1
export LSAN_OPTIONS="suppressions=$PWD/.ci/lsan.supp:print_suppressions=0"
export OMP_NUM_THREADS=1
status=0
rm -f build-fuzz/crash-* build-fuzz/timeout-* build-fuzz/leak-* build-fuzz/oom-*
for t in scene http; do
  work="build-fuzz/corpus-$t"
  rm -rf "$work" && mkdir -p "$work" && cp fuzz/corpus/"$t"/* "$work"/
  dict=()
  if [ -f "fuzz/dict_$t.txt" ]; then dict=(-dict="$PWD/fuzz/dict_$t.txt"); fi
  echo "== fuzz_$t for ${seconds} s =="
  if ! (cd build-fuzz && ./fuzz/fuzz_"$t" "${dict[@]}" -max_total_time="$seconds" -seed="${HOPPER_FUZZ_SEED:-1}" \
         -timeout=30 -rss_limit_mb=4096 -print_final_stats=1 "corpus-$t" 2>&1 | tee "fuzz_$t.log" \
         | grep -E "^#[0-9]+ +(INITED|DONE)|ERROR|SUMMARY|stat::number_of_executed_units|stat::peak_rss"); then
    :
  fi
  if grep -qE "ERROR: (libFuzzer|AddressSanitizer|LeakSanitizer)|runtime error:|==[0-9]+==ABORTING" \
       "build-fuzz/fuzz_$t.log"; then
    echo "fuzz_$t: a finding, see build-fuzz/fuzz_$t.log (the input is in build-fuzz/); its report:"
    # What the harness said and the sanitizer's stack, so a CI log shows the finding itself.
    grep -v -E "^#[0-9]+ " "build-fuzz/fuzz_$t.log" | grep -A60 -m1 -E \
      "^(no HTTP answer|status [0-9]+ )|ERROR: |runtime error:" | head -120 || true
    for f in build-fuzz/crash-* build-fuzz/timeout-* build-fuzz/leak-* build-fuzz/oom-*; do
      [ -f "$f" ] && { echo "-- $f (first 600 bytes):"; head -c 600 "$f" | cat -v; echo; }
    done
    status=1
  fi
done
exit $status
