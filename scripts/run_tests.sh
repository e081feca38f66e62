#!/usr/bin/env bash
# Runs the test suites and ends with one line the CI reads: "N passed, N failed".
#   run_tests.sh all            ruff, unit tests (pytest), then every rostest
#   run_tests.sh unit [ARGS]    ruff and pytest only (ARGS go to pytest)
#   run_tests.sh rostest [NAME] every rostest, or test/rostest/NAME.test
# Needs the workspace sourced (make does it). Exit status non-zero on any failure.
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
mode="${1:-all}"; shift || true
results="$root/.ws/test_results"
mkdir -p "$results"
passed=0; failed=0
recap=$(mktemp)   # one block per failure, printed again just above the last line
trap 'rm -f "$recap"' EXIT

# ruff over the whole package (ruff.toml); a finding counts as one failure
run_lint() {
  echo "=== ruff"
  if (cd "$root" && /usr/bin/python3 -m ruff check --output-format concise .); then
    passed=$((passed + 1))
  else
    failed=$((failed + 1)); echo "ruff: findings above (ruff check --fix fixes most)" >> "$recap"
  fi
}

# the unit tests spread over the cores with pytest-xdist (setup.sh installs it): 158 s
# alone, 88 s on two workers here (session 26); UNIT_WORKERS=0 runs them in one process
run_unit() {
  local xml="$results/pytest.xml" out workers=()
  out=$(mktemp)
  if [ "${UNIT_WORKERS:-auto}" != "0" ] && /usr/bin/python3 -c "import xdist" 2>/dev/null; then
    workers=(-n "${UNIT_WORKERS:-auto}")
  fi
  (cd "$root" && /usr/bin/python3 -m pytest test/unit -q -p no:cacheprovider "${workers[@]}" \
     --junitxml="$xml" "$@") 2>&1 | tee "$out"
  local p f e
  p=$(grep -oE '[0-9]+ passed' "$out" | tail -1 | grep -oE '[0-9]+'); p=${p:-0}
  f=$(grep -oE '[0-9]+ failed' "$out" | tail -1 | grep -oE '[0-9]+'); f=${f:-0}
  e=$(grep -oE '[0-9]+ errors?' "$out" | tail -1 | grep -oE '[0-9]+'); e=${e:-0}
  if ! grep -qE '[0-9]+ (passed|failed)' "$out"; then f=$((f + 1)); fi   # pytest itself broke
  passed=$((passed + p)); failed=$((failed + f + e))
  if [ $((f + e)) -gt 0 ]; then
    { echo "unit tests:"; grep -E '^(FAILED|ERROR) ' "$out" | cut -c1-300; } >> "$recap"
  fi
  rm -f "$out"
}

# one rostest; its console lines go to $dir/console.txt, "passed failed seconds" to
# $dir/counts and its failure block to $dir/recap, read back by collect_rostest
run_one_rostest() {
  local file="$1" name dir start
  name="$(basename "$file" .test)"
  dir="$results/$name"
  rm -rf "$dir"; mkdir -p "$dir"
  start=$(date +%s)
  rostest --results-base-dir "$dir" progetto_esame "$name.test" > "$dir/rostest.log" 2>&1
  local rc=$?
  # test cases from the rosunit-*.xml of each <test> node; a <test> node that died
  # or ran out of time shows only in rostest-*.xml
  local t f
  read -r t f < <(/usr/bin/python3 - "$dir" <<'PY'
import glob, os, sys, xml.etree.ElementTree as ET
t = f = 0
for path in glob.glob(os.path.join(sys.argv[1], '**', '*.xml'), recursive=True):
    try:
        r = ET.parse(path).getroot()
    except ET.ParseError:
        f += 1
        continue
    for s in ([r] if r.tag == 'testsuite' else r.findall('testsuite')):
        bad = int(s.get('failures', 0)) + int(s.get('errors', 0))
        if os.path.basename(path).startswith('rosunit-'):
            t += int(s.get('tests', 0)); f += bad
        elif bad:
            f += bad
print(t, f)
PY
)
  if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then f=1; fi
  if [ "$t" -eq 0 ] && [ "$f" -eq 0 ]; then f=1; fi
  local ok=$((t - f)) secs=$(( $(date +%s) - start )); [ "$ok" -lt 0 ] && ok=0
  if [ "$f" -gt 0 ]; then
    { echo "--- rostest $name FAILED ($ok passed, $f failed, $secs s); its log:"
      grep -v -E '^(GL_|Version =|Vendor =|Renderer =|b3Warning|ven =)' "$dir/rostest.log" | tail -80
    } > "$dir/console.txt"
    { echo "rostest $name ($ok passed, $f failed):"; failure_messages "$dir"; } > "$dir/recap"
  else
    echo "--- rostest $name: $ok passed in $secs s" > "$dir/console.txt"
  fi
  echo "$ok $f $secs" > "$dir/counts"
}

# adds one finished rostest's counts and prints its lines
collect_rostest() {
  local dir="$results/$1" ok=0 f=1 secs
  [ -s "$dir/counts" ] && read -r ok f secs < "$dir/counts"
  [ -s "$dir/console.txt" ] && cat "$dir/console.txt"
  [ -s "$dir/recap" ] && cat "$dir/recap" >> "$recap"
  [ -s "$dir/counts" ] || { echo "--- rostest $1: no result"; echo "rostest $1: no result" >> "$recap"; }
  passed=$((passed + ok)); failed=$((failed + f))
}

# the first lines of each <failure>/<error> message in a rostest's result files
failure_messages() {
  /usr/bin/python3 - "$1" <<'PY'
import glob, os, sys, xml.etree.ElementTree as ET
found = False
for path in sorted(glob.glob(os.path.join(sys.argv[1], '**', '*.xml'), recursive=True)):
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError:
        print('  %s: unreadable result file' % os.path.basename(path))
        found = True
        continue
    for case in root.iter('testcase'):
        for bad in list(case.findall('failure')) + list(case.findall('error')):
            text = (bad.get('message') or bad.text or '').strip().splitlines()
            text = [line.strip() for line in text if line.strip()][:2]   # the assertion
            print('  %s: %s' % (case.get('name'), ' | '.join(text)[:400]))
            found = True
if not found:
    print('  no failure message in the result files (the node died or timed out?)')
PY
}

# The rostests, ROSTEST_JOBS at a time (default: one per core). Each has its own
# master on a free port, its own /tmp folder and Xvfb display, and the missions are
# lockstepped to the simulator's clock, so what they assert does not depend on the
# load (the determinism rostest checks exactly that). A .test file holding the comment
# "run_tests: alone" runs by itself first (determinism: its quiet run must be quiet).
# The rest start longest time-limit first, so that the long missions do not end last.
run_rostests() {
  local only="${1:-}" jobs="${ROSTEST_JOBS:-$(nproc)}" f name
  local alone=() rest=()
  for f in "$root"/test/rostest/*.test; do
    [ -e "$f" ] || continue
    name="$(basename "$f" .test)"
    if [ -n "$only" ] && [ "$name" != "$only" ]; then continue; fi
    if grep -q 'run_tests: alone' "$f"; then alone+=("$f"); else rest+=("$f"); fi
  done
  for f in "${alone[@]}"; do
    echo "=== rostest $(basename "$f" .test) (alone)"
    run_one_rostest "$f"; collect_rostest "$(basename "$f" .test)"
  done
  [ "${#rest[@]}" -eq 0 ] && return
  mapfile -t rest < <(for f in "${rest[@]}"; do
    local limit; limit=$(grep -oE 'time-limit="[0-9.]+"' "$f" | grep -oE '[0-9]+' | head -1)
    echo "${limit:-60} $f"; done | sort -k1,1nr -k2,2 | cut -d' ' -f2-)
  [ "$jobs" -ge 1 ] 2>/dev/null || jobs=1
  echo "=== rostests, $jobs at a time: $(for f in "${rest[@]}"; do basename "$f" .test; done | tr '\n' ' ')"
  local -A running=()
  local pid
  for f in "${rest[@]}"; do
    while [ "${#running[@]}" -ge "$jobs" ]; do
      wait -n -p pid "${!running[@]}"
      collect_rostest "${running[$pid]}"; unset "running[$pid]"
    done
    run_one_rostest "$f" &
    running[$!]="$(basename "$f" .test)"
  done
  while [ "${#running[@]}" -gt 0 ]; do
    wait -n -p pid "${!running[@]}"
    collect_rostest "${running[$pid]}"; unset "running[$pid]"
  done
}

case "$mode" in
  unit) run_lint; run_unit "$@" ;;
  rostest) run_rostests "${1:-}" ;;
  all) run_lint; run_unit; run_rostests ;;
  *) echo "usage: run_tests.sh all|unit|rostest [NAME]"; exit 2 ;;
esac
if [ -s "$recap" ]; then
  echo "=== failures"
  cat "$recap"
fi
echo "${passed} passed, ${failed} failed"
[ "$failed" -eq 0 ] && [ "$passed" -gt 0 ]
