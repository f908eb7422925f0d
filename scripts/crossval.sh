#!/usr/bin/env bash
# Leave-one-recording-out scoring of trained betas (evaluation issue, "Quality"):
# for each scenario bag, `ipt_nav train` on the three other bundled bags, then
# `ipt_nav eval` on the held-out one with that overlay. Extra arguments go to
# both commands (e.g. --margin-px 3) or to train only when they are train's
# (--balanced, --zone-split, --delta D, --band-percentile P, --band-method M). Prints
# one Table 1 row per held-out bag, of all features and of those below the horizon.
# Usage: scripts/crossval.sh [--balanced] [--zone-split] [--delta D] [--band-percentile P]
#        [--band-method M] [--margin-px N]
#        [--params YAML]... (e.g. an overlay with detector: klt)
# (sets itself up through scripts/bootstrap.sh; outputs in $CROSSVAL_OUT, default out/crossval)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
. "$root/scripts/bootstrap.sh"
cd "$root"
train_args=() common_args=()
while (($#)); do
    case "$1" in
        --balanced|--zone-split) train_args+=("$1"); shift ;;
        --delta|--band-percentile|--band-method) train_args+=("$1" "$2"); shift 2 ;;
        *) common_args+=("$1"); shift ;;
    esac
done
out="${CROSSVAL_OUT:-out/crossval}"
mkdir -p "$out"
all=(bags/scenario1 bags/scenario2 bags/scenario3 bags/sample)
for held in bags/scenario1 bags/scenario2 bags/scenario3; do
    name="$(basename "$held")"
    rest=()
    for b in "${all[@]}"; do [[ "$b" == "$held" ]] || rest+=("$b"); done
    python -m ipt_nav train "${rest[@]}" "${train_args[@]}" "${common_args[@]}" \
        --out "$out/$name.yaml" > "$out/$name.train.txt"
    python -m ipt_nav eval "$held" "${common_args[@]}" --params "$out/$name.yaml" \
        --out "$out/$name" > "$out/$name.eval.txt"
done
python - "$out" <<'PY'
import json, sys
from pathlib import Path
from ipt_nav.metrics import format_table, table1_row
out = Path(sys.argv[1])
results = {name: json.loads((out / name / 'eval.json').read_text())
           for name in ('scenario1', 'scenario2', 'scenario3')}
print(format_table({name: r['overall_table'] for name, r in results.items()}))
print('below the horizon (zones 0-2):')
print(format_table({name: table1_row(r['overall']['below_horizon'])
                    for name, r in results.items()}))
PY
