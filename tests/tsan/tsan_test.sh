#!/usr/bin/env bash
# glide's ThreadSanitizer tests (registered by tests/tsan/CMakeLists.txt, label tsan):
#   tsan_test.sh batch GLIDE WORK CHECK a small dataset (two synth captures, two top-level
#                                       contacts CSVs) through `glide process -j 2` (items in
#                                       worker processes) and through CHECK --batch (the same
#                                       work with items on two threads of one process), then
#                                       `glide run` on one capture
#   tsan_test.sh library CHECK WORK     the in-process check (two fits, two mesh queries at once)
#   tsan_test.sh canary CHECK WORK      the check's deliberate race (CHECK --race): passes only
#                                       when TSan reports it, so the harness is known to catch one
# GLIDE is the TSan-built glide binary, CHECK the TSan-built check, WORK a scratch folder
# (emptied first). Every process writes its TSan reports to WORK/tsan-reports/report.<pid>
# (log_path: a report in any process counts, whatever happens to its stderr); the first
# report ends that process with exit code 66 (halt_on_error). Fails when a command fails or
# any report was written; passes otherwise. Suppressions: tests/tsan/tsan.supp.
#
# Every command runs pinned to one CPU (taskset), so that TBB starts no worker threads:
# Debian's libtbb is not built with TSan, which then cannot see how TBB hands a task to a
# worker and back, and reports every tbb::parallel_for (its own task objects, the caller's
# stack reused after the loop) as races. glide's own threads (the batch's items, the
# check's) still run, interleaved on the one CPU: TSan finds races from the order of
# synchronisation, not from timing. docs/install.md, "Sanitizers and fuzzing".
set -euo pipefail

mode=${1:?mode: batch, library or canary}
binary=${2:?the TSan-built binary}
work=${3:?a scratch folder}
check=${4:-}  # batch: the TSan-built check
here=$(cd "$(dirname "$0")" && pwd)

rm -rf "$work"
mkdir -p "$work/tsan-reports"
export TSAN_OPTIONS="halt_on_error=1 exitcode=66 second_deadlock_stack=1 suppressions=$here/tsan.supp log_path=$work/tsan-reports/report"
# The first CPU this process may run on.
cpu=$(taskset -pc $$ | sed 's/.*: //; s/[,-].*//')

# Prints every report and fails when there is one.
check_reports() {
  local reports=("$work"/tsan-reports/report.*)
  if [ -e "${reports[0]}" ]; then
    for report in "${reports[@]}"; do
      echo "=== $report"
      cat "$report"
    done
    echo "tsan_test: ThreadSanitizer reported (${#reports[@]} report file(s)) after: $1" >&2
    exit 1
  fi
}

# step DESCRIPTION COMMAND...: runs the command under the options above; any failure or
# report ends the test.
step() {
  local what=$1 start rc=0
  shift
  start=$(date +%s)
  taskset -c "$cpu" "$@" || rc=$?
  check_reports "$what"
  if [ "$rc" -ne 0 ]; then
    echo "tsan_test: $what failed with exit code $rc" >&2
    exit 1
  fi
  echo "tsan_test: $what: ok ($(($(date +%s) - start)) s)"
}

case $mode in
  library)
    step "concurrent library check" "$binary"
    ;;
  canary)
    rc=0
    taskset -c "$cpu" "$binary" --race || rc=$?
    reports=("$work"/tsan-reports/report.*)
    if [ "$rc" -ne 66 ] || [ ! -e "${reports[0]}" ]; then
      echo "tsan_test: the deliberate race went unreported (exit code $rc, expected 66 and a report)" >&2
      exit 1
    fi
    echo "tsan_test: the deliberate race was reported: ok"
    ;;
  batch)
    dataset=$work/dataset
    step "synth plane" "$binary" synth plane --seed 1 --out "$dataset/plane" -q
    step "synth wave" "$binary" synth wave --seed 2 --out "$dataset/wave" -q
    cp "$dataset/plane/contacts.csv" "$dataset/plane_contacts.csv"
    cp "$dataset/wave/contacts.csv" "$dataset/wave_contacts.csv"
    step "glide process -j 2" "$binary" process "$dataset" --out "$work/process" -j 2 --time-budget 0.2
    step "the batch's items on two threads" "$check" --batch "$dataset" "$work/threads"
    # Every item ok in both (an item that failed makes the exit code 1, but be explicit).
    for summary in "$work/process/summary.json" "$work/threads/summary.json"; do
      python3 - "$summary" <<'EOF'
import json, sys
items = json.load(open(sys.argv[1]))["items"]
bad = [i["name"] for i in items if not i["ok"]]
if len(items) != 4 or bad:
    sys.exit(f"tsan_test: {sys.argv[1]}: expected 4 items, all ok; got {len(items)}, failed: {bad}")
EOF
    done
    # Every stage of a run (the gate's Embree queries, the plan, the closed loop, the report).
    step "glide run" "$binary" run "$dataset/plane" --out "$work/run" --time-budget 0.2 --hold 0.2 -q
    ;;
  *)
    echo "tsan_test: unknown mode '$mode' (expected batch, library or canary)" >&2
    exit 2
    ;;
esac
