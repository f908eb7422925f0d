#!/usr/bin/env bash
# The main job on bundled data: replay the sample bag through the pipeline and
# write features.csv, steering.csv, debug PNGs and summary.json to out/replay.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
. "$root/scripts/bootstrap.sh"
cd "$root"
exec python -m ipt_nav replay bags/sample --out out/replay "$@"
