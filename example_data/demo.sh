#!/usr/bin/env bash
# `make demo`: everything semmap can do, on the committed example scan. Each stage joins when it lands.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/demo}
SEMMAP=${SEMMAP:-.venv/bin/semmap}
SCAN=example_data/home3
mkdir -p "$OUT"

echo "== semmap validate $SCAN"
"$SEMMAP" validate "$SCAN"
