#!/usr/bin/env bash
# The lint gates of issue #17, run from scripts/setup.sh's test step (and by hand):
#   ruff check     style and bug patterns      (rules: ruff.toml)
#   lint-imports   the layering contracts      (.importlinter; picture: tools/import_graph.py)
#   mypy           types on toho_core          (mypy.ini)
# Every gate runs; the script exits non-zero if any of them failed.
set -uo pipefail
cd "$(dirname "$0")/.."
BIN=.venv/bin
[ -x "$BIN/ruff" ] || BIN="$(dirname "$(command -v ruff || echo /usr/bin/ruff)")"
export XDG_CACHE_HOME="${XDG_CACHE_HOME:-$PWD/.cache}"
failed=()
run() {
  local name=$1; shift
  echo "== $name"
  if "$@"; then echo "== $name: ok"; else echo "== $name: FAILED" >&2; failed+=("$name"); fi
}
run ruff "$BIN/ruff" check .
run import-linter "$BIN/lint-imports" --cache-dir "$XDG_CACHE_HOME/import_linter"
run mypy "$BIN/mypy"
if [ ${#failed[@]} -gt 0 ]; then
  echo "== lint failed: ${failed[*]}" >&2
  exit 1
fi
echo "== lint: all gates passed"
