#!/usr/bin/env bash
# Set up .venv if needed, then run the whole test suite. Extra arguments go to pytest.
source "$(dirname "$0")/_env.sh"
echo "[test] ruff on the whole tree, mypy on the core, the plugins and the drivers" >&2
ruff check .
mypy vpec_skills plugins drivers
echo "[test] pytest" >&2
exec python -m pytest -q "$@"
