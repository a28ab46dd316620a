#!/usr/bin/env bash
# Set up .venv if needed, then run the whole test suite. Extra arguments go to pytest.
source "$(dirname "$0")/_env.sh"
echo "[test] ruff and mypy on the whole tree (the core, the plugins, the drivers, the tests and the docs' scripts and example)" >&2
ruff check .
mypy vpec_skills plugins drivers tests docs
echo "[test] pytest" >&2
# One worker per core (at most four): the suite is CPU-bound, and CI has two cores.
exec python -m pytest -q -n auto --maxprocesses=4 "$@"
