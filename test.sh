#!/usr/bin/env bash
# Test suite (bootstraps .venv first). Extra arguments go to pytest, e.g. `./test.sh -m "not slow"`.
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/bootstrap.sh
exec .venv/bin/python -m pytest "$@"
