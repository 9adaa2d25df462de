#!/bin/bash
# The paper at its scale, timed: the build with its defaults, then evaluate of the four strategies.
# usage: docs/results/sim/paper_run.sh TREE OUT [PYTHON]
#   TREE: a checkout of the tree to time (a fresh worktree: numba's cache starts cold, as on a
#   new machine); OUT: a folder for the database and the figures; PYTHON: an interpreter with
#   the project's dependencies (default: python3). Then docs/results/sim/paper_figures.py OUT.
set -u
TREE=$(cd "$1" && pwd); OUT=$2; PY=${3:-python3}
mkdir -p "$OUT"; cd "$OUT" || exit 1; rm -f paper.db paper.db-*
( while true; do cat /proc/loadavg >> load.txt; sleep 30; done ) & LOADS=$!
export PYTHONPATH=$TREE
RUN="import sys; sys.argv = ['fleetrec'] + sys.argv[1:]; from fleetrec.cli import main; sys.exit(main())"
date +%T > started
/usr/bin/time -v -o build.time "$PY" -c "$RUN" build --db sqlite:///paper.db --workers 2 --json \
    --quiet > build.json 2> build.err
/usr/bin/time -v -o eval.time "$PY" -c "$RUN" evaluate --db sqlite:///paper.db \
    --strategies random,ucb,recommender,neo --workers 2 --json eval.json --quiet > eval.out 2> eval.err
kill $LOADS; date +%T > finished
