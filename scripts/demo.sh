#!/usr/bin/env bash
# The main job on bundled data: a closed-loop run in the simulated scenario-1 room, the
# simulator and ipt_nav_node talking over real ROS 2 topics on this machine only.
# Writes out/demo/report.json, trajectory.png (top view) and frames.png (debug frames).
# Extra arguments go to `ipt_nav sim drive` (e.g. --duration 180, --world scenario3).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
. "$root/scripts/bootstrap.sh"
cd "$root"
exec python -m ipt_nav sim drive --world scenario1 --duration 60 --out out/demo "$@"
