#!/usr/bin/env bash
# Leave one city out: for each of the paper's ten cities, a general parser trained on the other
# nine (and the synthetic patterns), written to OUT/<city>; then the table of each city scored by
# the model that never saw it, beside its own model. The same recipe as models/general, with a
# smaller budget per run (ten runs on a shared 2-core machine).
#   bash scripts/leave_one_out.sh [OUT] [PARALLEL] [MINUTES] [PATTERNS]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/loo}
PARALLEL=${2:-2}
MINUTES=${3:-8}
PATTERNS=${4:-2000}
DATA=../shared/data/rss2020-osm
[ -f runs/patterns/patterns.jsonl ] || .venv/bin/ltl-annotate --patterns 16000 --seed 0 --out runs/patterns
mkdir -p "$OUT"
ls "$DATA" | xargs -P "$PARALLEL" -I{} sh -c \
  "[ -f '$OUT/{}/config.json' ] || nice -n 10 .venv/bin/ltl-train-general --data $DATA \
     --patterns runs/patterns --max-patterns $PATTERNS --exclude {} --out '$OUT/{}' \
     --epochs 2 --max-minutes $MINUTES --beam 8 > '$OUT/{}.log' 2>&1"
.venv/bin/ltl-eval --all "$DATA" --model "$OUT" --leave-one-out --split dev --json "$OUT/loo.json"
