#!/usr/bin/env bash
# Run the whole test suite on a fresh or prepared machine (sets everything up first).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
. "$root/scripts/bootstrap.sh"
cd "$root"
exec python -m pytest test -q -p no:cacheprovider "$@"
