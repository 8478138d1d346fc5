#!/usr/bin/env bash
# Main job: reproduce the five seed papers into results/index.html (bootstraps .venv first).
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/bootstrap.sh
exec .venv/bin/hybridnav reproduce all --out results/ "$@"
