#!/usr/bin/env bash
# Reproduces one paper figure: runs its sweep, then plots it. The Docker image's default command.
#
#   scripts/docker_reproduce.sh [FIGURE] [decqn-sweep flags...]
#
#   FIGURE   a figure of experiments/figures/ (default matrix_games, the cheapest on CPU)
#   flags    passed through to decqn-sweep (`python -m experiments.sweep --help`), e.g. --seeds=3,
#            --steps_scale=0.01, --max_parallel=4, --tasks=dmc:walker_walk, --variants=decqn; --tasks and
#            --variants also restrict the plot. With --dry_run the sweep only prints its commands and nothing is
#            plotted.
#
# Writes into $DECQN_RUNS_DIR (default: runs/ next to this script's repo, i.e. /app/runs in the image, the mounted
# volume): the runs under <runs>/sweeps/FIGURE/, the plots and tables under <runs>/results/FIGURE/. Re-running resumes:
# the sweep skips finished runs. The exit code is the sweep's (the plot of whatever finished is written regardless),
# or the plot's if the sweep succeeded.
#
#   docker run --rm -v "$PWD/runs:/app/runs" decqn-acme
#   docker run --rm -v "$PWD/runs:/app/runs" decqn-acme scripts/docker_reproduce.sh state_benchmark --tasks=dmc:walker_walk --seeds=3
set -uo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"

FIGURE=matrix_games
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then
  FIGURE="$1"
  shift
fi
RUNS="${DECQN_RUNS_DIR:-$ROOT/runs}"
PY="$ROOT/.venv/bin/python"
if [ ! -x "$PY" ]; then
  echo "error: $PY is missing; run 'bash scripts/setup_env.sh' (or 'make setup') first." >&2
  exit 2
fi

dry_run=0
plot_args=()
prev=""
for arg in "$@"; do
  case "$prev" in
    --tasks|--variants) plot_args+=("$prev" "$arg") ;;
  esac
  case "$arg" in
    --dry_run|--dry_run=*) dry_run=1 ;;
    --tasks=*|--variants=*) plot_args+=("$arg") ;;
  esac
  prev="$arg"
done

echo "[reproduce] $FIGURE: sweep into $RUNS/sweeps"
"$PY" -m experiments.sweep "$FIGURE" --root="$RUNS/sweeps" "$@"
sweep_rc=$?
if [ "$dry_run" = 1 ]; then
  echo "[reproduce] --dry_run: nothing was run, nothing is plotted"
  exit "$sweep_rc"
fi
[ "$sweep_rc" = 0 ] || echo "[reproduce] the sweep exited with $sweep_rc; plotting whatever finished" >&2

echo "[reproduce] $FIGURE: plots and tables into $RUNS/results/$FIGURE"
"$PY" -m experiments.plot "$FIGURE" --root="$RUNS/sweeps" --out="$RUNS/results/$FIGURE" \
  "${plot_args[@]+"${plot_args[@]}"}"
plot_rc=$?
if [ "$sweep_rc" != 0 ]; then
  exit "$sweep_rc"
fi
exit "$plot_rc"
