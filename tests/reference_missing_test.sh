#!/usr/bin/env bash
# A missing reference directory must fail a CI run and name the path, and
# must stay a skip (naming the path) on a developer's machine. Runs one test
# that needs ../shared/reference with VARIABLE (SDDPG_REFERENCE_DIR or
# SDDPG_SHARED_REFERENCE_DIR) pointing at a directory that does not exist, once
# with CI=true and once without CI.
# Usage: reference_missing_test.sh VARIABLE GTEST_BINARY GTEST_FILTER
set -uo pipefail
variable=$1
binary=$2
filter=$3
missing=/nonexistent/sddpg-reference-for-this-test
status=0

out=$(env CI=true "$variable=$missing" "$binary" --gtest_filter="$filter" 2>&1)
code=$?
if [ "$code" -eq 0 ]; then
  echo "FAIL: with CI=true and no reference data, $filter exited 0"
  status=1
fi
if ! grep -q "reference data not found at $missing" <<<"$out"; then
  echo "FAIL: with CI=true the output does not name $missing"
  status=1
fi
if ! grep -q "\[  FAILED  \] $filter" <<<"$out"; then
  echo "FAIL: with CI=true $filter is not reported FAILED"
  status=1
fi

out_dev=$(env -u CI "$variable=$missing" "$binary" --gtest_filter="$filter" 2>&1)
code_dev=$?
if [ "$code_dev" -ne 0 ]; then
  echo "FAIL: without CI a missing reference should skip, but $filter exited $code_dev"
  status=1
fi
if ! grep -q "\[  SKIPPED \] $filter" <<<"$out_dev" ||
  ! grep -q "reference data not found at $missing" <<<"$out_dev"; then
  echo "FAIL: without CI $filter is not a skip naming $missing"
  status=1
fi

if [ "$status" -ne 0 ]; then
  printf -- '--- CI=true output (exit %s)\n%s\n--- output without CI (exit %s)\n%s\n' \
    "$code" "$out" "$code_dev" "$out_dev"
  exit 1
fi
echo "ok: CI=true fails naming $missing; without CI the test skips naming it"
