#!/usr/bin/env bash
# Creates (or reuses) the project's virtualenv in .venv/ with the locked stack and decqn-acme installed editable.
# Idempotent: a second run with an unchanged lock does nothing and takes well under a second.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=.venv
# ACCEL=cuda12 (make setup ACCEL=cuda12): the CUDA 12 lock, identical but for the accelerator packages.
case "${ACCEL:-cpu}" in
  cpu) LOCK=requirements/lock.txt ;;
  cuda12) LOCK=requirements/lock-cuda12.txt ;;
  *) echo "error: ACCEL=${ACCEL} is not supported; allowed: cpu, cuda12" >&2; exit 2 ;;
esac
ACME_PIN="dm-acme==0.4.0"
UV_PIN="uv==0.13.14"
STAMP="$VENV/.decqn-installed"
want="$(cat "$LOCK" setup.py | sha256sum | cut -d' ' -f1) $ACME_PIN"

if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ] && [ -x "$VENV/bin/python" ]; then
  exit 0
fi

find_python310() {
  local candidates=()
  [ -n "${DECQN_PYTHON:-}" ] && candidates+=("$DECQN_PYTHON")
  candidates+=(python3.10)
  if command -v pyenv >/dev/null 2>&1; then
    local prefix
    prefix="$(pyenv prefix 3.10.13 2>/dev/null || true)"
    [ -n "$prefix" ] && candidates+=("$prefix/bin/python")
    for v in $(pyenv versions --bare 2>/dev/null | grep '^3\.10\.' || true); do
      candidates+=("$(pyenv prefix "$v")/bin/python")
    done
  fi
  local c
  for c in "${candidates[@]}"; do
    if command -v "$c" >/dev/null 2>&1 && "$c" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 10))' 2>/dev/null; then
      command -v "$c"
      return 0
    fi
  done
  return 1
}

if [ ! -x "$VENV/bin/python" ]; then
  if ! PY="$(find_python310)"; then
    echo "error: decqn-acme needs Python 3.10 (dm-launchpad ships wheels for cp37-cp310 only) and none was found." >&2
    echo "       Install one (e.g. 'pyenv install 3.10.13' or 'apt-get install python3.10 python3.10-venv')," >&2
    echo "       or point DECQN_PYTHON at a 3.10 interpreter, then re-run this command." >&2
    exit 2
  fi
  echo "[setup] creating $VENV with $PY"
  "$PY" -m venv "$VENV"
fi

echo "[setup] installing the locked stack into $VENV (first run takes a few minutes)"
"$VENV/bin/python" -m pip install -q --disable-pip-version-check "$UV_PIN"
"$VENV/bin/python" -m uv pip install -q --python "$VENV/bin/python" -r "$LOCK"
"$VENV/bin/python" -m uv pip install -q --python "$VENV/bin/python" --no-deps "$ACME_PIN"
"$VENV/bin/python" -m uv pip install -q --python "$VENV/bin/python" --no-deps -e .
echo "$want" > "$STAMP"
echo "[setup] done"
