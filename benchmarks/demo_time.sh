#!/usr/bin/env bash
# The two commands of `make demo`, timed, on the code of TREE (this checkout by default) with an
# empty output folder and a cold drjit kernel cache, using this checkout's built .venv.
# Usage: benchmarks/demo_time.sh [TREE] ; compare with a worktree of another revision:
#   git worktree add --detach /tmp/old REV && benchmarks/demo_time.sh /tmp/old && benchmarks/demo_time.sh
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
tree=$(cd "${1:-$here}" && pwd)
rig="$here/.venv/bin/rig"
out=$(mktemp -d)
export PYTHONPATH=$tree HOME=$(mktemp -d)
cd "$tree"
start=$(date +%s.%N)
"$rig" validate --component table1-4pin --rig default --trials 30 --out "$out/demo-4pin" --json "$out/demo.json" >"$out/4pin.log" 2>&1
mid=$(date +%s.%N)
"$rig" validate --component dp15 --rig default --trials 30 --angles auto --out "$out/demo-dp15" \
    --json "$out/demo-dp15.json" >"$out/dp15.log" 2>&1
end=$(date +%s.%N)
python3 -c "print('$tree: 4-pin %.1f s, dp15 %.1f s, total %.1f s (outputs in $out)' % ($mid - $start, $end - $mid, $end - $start))"
