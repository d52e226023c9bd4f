#!/usr/bin/env bash
# Set up .venv idempotently: the pinned requirements (only when requirements.txt changed), then
# this package itself, non-editable, so that the `ros2 run` layout (.venv/lib/ncs_testbed/<exe>,
# shipped as data files) is installed too. Needs only Python >= 3.11 and pip.
set -euo pipefail
cd "$(dirname "$0")/.."

PY="${PYTHON:-python3}"
"$PY" -c 'import sys; sys.exit(sys.version_info < (3, 11))' \
  || { echo "bootstrap: Python >= 3.11 is required ($("$PY" --version 2>&1))" >&2; exit 1; }

if [ ! -x .venv/bin/python ]; then
  # Debian's python3 has no ensurepip without the python3-venv package: fall back to virtualenv.
  if ! "$PY" -m venv .venv 2>/dev/null; then
    rm -rf .venv
    "$PY" -m pip install --quiet --user "virtualenv==21.17.4"
    "$PY" -m virtualenv --quiet .venv
  fi
fi

stamp=.venv/.requirements.sha256
want="$(sha256sum requirements.txt | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  .venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
  echo "$want" > "$stamp"
fi

# Reinstall the package on every run (a few seconds): the installed copy must match the tree.
.venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps \
  --no-build-isolation --force-reinstall .
rm -rf build ./*.egg-info
