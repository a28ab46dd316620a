#!/usr/bin/env bash
# Set up .venv if needed, then run the whole test suite. Extra arguments go to pytest.
source "$(dirname "$0")/_env.sh"
echo "[test] ruff and mypy on the core" >&2
ruff check vpec_skills
mypy vpec_skills
echo "[test] pytest" >&2
exec python -m pytest -q "$@"
