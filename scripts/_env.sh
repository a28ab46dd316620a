# Sourced by demo.sh and test.sh: create or refresh .venv and install vpec-skills into it.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
PY="${PYTHON:-python3}"
VENV="$ROOT/.venv"
if [ ! -x "$VENV/bin/python" ]; then
  echo "[setup] creating virtual environment in $VENV" >&2
  "$PY" -m venv "$VENV"
fi
# torch first and pinned, so pip takes the CPU wheel on disk instead of a multi-GB CUDA build.
STAMP="$VENV/.vpec-installed"
WANT="$(cat pyproject.toml scripts/_env.sh | sha256sum | cut -d' ' -f1)"
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$WANT" ]; then
  echo "[setup] installing torch==2.13.0 and vpec-skills[dev,sim,trees,ros2] (editable)" >&2
  "$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null 2>&1 || true
  "$VENV/bin/python" -m pip install -q "torch==2.13.0"
  "$VENV/bin/python" -m pip install -q -e ".[dev,sim,trees,ros2]"
  echo "$WANT" > "$STAMP"
fi
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export PATH="$VENV/bin:$PATH"
