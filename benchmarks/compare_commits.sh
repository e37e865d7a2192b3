#!/usr/bin/env bash
# Run the speed benchmarks for an older commit and for this checkout, alternating, ROUNDS times.
#
# Usage: benchmarks/compare_commits.sh OLD_COMMIT [ROUNDS] [OUT_DIR]
# Each benchmark's output goes to OUT_DIR/<bench>.<old|new>.<round>.txt (default /tmp/uavsearch-bench);
# the two checkouts run one after the other in every round, so machine drift hits both alike.
# Compare the figures side by side (ratios old/new); the old commit is checked out in a temporary
# git worktree and run with this checkout's virtual environment.
set -euo pipefail
old=${1:?usage: $0 OLD_COMMIT [ROUNDS] [OUT_DIR]}
rounds=${2:-2}
out=${3:-/tmp/uavsearch-bench}
here=$(cd "$(dirname "$0")/.." && pwd)
py="$here/.venv/bin/python"
tree=$(mktemp -d)/old
git -C "$here" worktree add -q --detach "$tree" "$old"
trap 'git -C "$here" worktree remove --force "$tree"' EXIT
mkdir -p "$out"
for round in $(seq 1 "$rounds"); do
  for side in old new; do
    dir=$tree; [ "$side" = new ] && dir=$here
    for b in planner_speed trajectory_solve tracking; do
      (cd "$dir" && PYTHONPATH=$dir "$py" -P "benchmarks/$b.py" > "$out/$b.$side.$round.txt" 2>&1)
    done
    (cd "$dir" && PYTHONPATH=$dir "$py" -P benchmarks/closed_loop.py --steps 40 --workers 1 2 \
      --bare-seconds 60 > "$out/closed_loop.$side.$round.txt" 2>&1)
    echo "round $round $side done"
  done
done
echo "outputs in $out"
