#!/usr/bin/env bash
# Runs every suite and ends with one line "N passed, N failed[, N skipped]" over all of them.
# Usage: run-suites.sh CMOCKA_BINARY... -- PYTHON [PYTEST_PATH...]
# The cmocka binaries run JOBS at a time (default 1); their reports print in order. The
# pytest paths default to tests/python.
# A suite that crashes or whose output cannot be read counts as one failure.
set -u
passed=0 failed=0 skipped=0
log=$(mktemp)

count() { # pattern file -> first integer in the matching line, 0 if none
    grep -Eo "$1" "$2" | grep -Eo '[0-9]+' | head -n1 || true
}

run_cmocka() {
    local bin=$1 out=$2 rc
    rc=$(cat "$out.rc")
    cp "$out" "$log"
    local p f
    p=$(count '\[  PASSED  \] [0-9]+' "$log")
    f=$(count '\[  FAILED  \] [0-9]+' "$log")
    p=${p:-0} f=${f:-0}
    if ((rc != 0 && f == 0)); then f=1; fi
    if ((p == 0 && f == 0)); then f=1; fi
    passed=$((passed + p)) failed=$((failed + f))
    if ((f > 0)); then
        cat "$log"
    fi
    local label
    label=$(basename "$bin")
    # The same suite built over the fixed-point estimator (the Makefile's host-fixed trees).
    [[ $bin == */host-fixed*/* ]] && label+=" (fixed point)"
    printf '%-48s %4d passed, %d failed\n' "$label" "$p" "$f"
}

run_pytest() {
    local python=$1
    shift
    PYTHONPATH=scripts "$python" -m pytest "$@" -q -rs -p no:cacheprovider >"$log" 2>&1
    local rc=$?
    local summary p f e s
    summary=$(grep -E '^(=+ )?[0-9]+ (passed|failed|error|skipped)|no tests ran' "$log" | tail -n1)
    p=$(grep -Eo '[0-9]+ passed' <<<"$summary" | grep -Eo '[0-9]+' || true)
    f=$(grep -Eo '[0-9]+ failed' <<<"$summary" | grep -Eo '[0-9]+' || true)
    e=$(grep -Eo '[0-9]+ errors?' <<<"$summary" | grep -Eo '[0-9]+' || true)
    s=$(grep -Eo '[0-9]+ skipped' <<<"$summary" | grep -Eo '[0-9]+' || true)
    p=${p:-0} f=$((${f:-0} + ${e:-0})) s=${s:-0}
    if ((rc != 0 && f == 0)); then f=1; fi
    passed=$((passed + p)) failed=$((failed + f)) skipped=$((skipped + s))
    if ((f > 0 || s > 0)); then
        cat "$log"
    fi
    local label="pytest $1"
    (($# > 1)) && label="pytest ($# files)"
    printf '%-48s %4d passed, %d failed, %d skipped\n' "$label" "$p" "$f" "$s"
}

cmocka=()
while (($#)) && [[ $1 != -- ]]; do cmocka+=("$1"); shift; done
shift || true
python=${1:-.venv/bin/python}
shift || true
pytest_paths=("$@")
((${#pytest_paths[@]})) || pytest_paths=(tests/python)

outputs=$(mktemp -d)
trap 'rm -f "$log"; rm -rf "$outputs"' EXIT
run_one() { "$1" >"$2" 2>&1; echo $? >"$2.rc"; }
running=0
for i in "${!cmocka[@]}"; do
    run_one "${cmocka[$i]}" "$outputs/$i" &
    running=$((running + 1))
    if ((running >= ${JOBS:-1})); then
        wait -n || true
        running=$((running - 1))
    fi
done
wait
for i in "${!cmocka[@]}"; do run_cmocka "${cmocka[$i]}" "$outputs/$i"; done
run_pytest "$python" "${pytest_paths[@]}"

if ((skipped > 0)); then
    echo "$passed passed, $failed failed, $skipped skipped"
else
    echo "$passed passed, $failed failed"
fi
((failed == 0))
