"""decqn-plot FIGURE: learning curves (PNG) and a table of final returns (markdown) from a sweep's evaluator CSVs.

  decqn-plot matrix_games                                  # reads runs/sweeps/matrix_games/...
  decqn-plot matrix_games --root runs/sweeps_quick --out /tmp/matrix

Reads `<root>/<figure>/<variant>/<task>/seed<k>/logs/evaluator/logs.csv` (whatever exists: unfinished runs, missing
seeds and variants are fine) and writes into --out (default experiments/results/<figure>/):

  learning_curves.png   one panel per task, one line per variant: mean +- std over seeds of the greedy evaluation
                        return (--metric, default episode_return) against actor environment steps
  final_returns.md      per task and variant: final return mean +- std over seeds, number of seeds, steps reached
  curves.csv            the plotted numbers (variant, task, actor_steps, mean, std, seeds)

Aggregating runs of different lengths (--align):
  common (default)  the curve of a (task, variant) cell stops at the shortest seed's last evaluation, so every
                    plotted point averages all of that cell's seeds; the x grid is the union of the seeds' eval
                    steps up to there and each seed is linearly interpolated onto it (seeds of one sweep share the
                    eval schedule, so interpolation only fills gaps such as a resumed run's off-grid evaluation).
  any               the curve extends to the longest seed; each point averages the seeds whose evaluations cover
                    it (no extrapolation), so the number of seeds can drop towards the right end (see curves.csv).
The final-return table uses each seed's own last evaluation whatever --align is; "steps reached" shows the range
over seeds and is marked "(partial)" when below the run's budget (the num_steps of its config.json).
Std is the population standard deviation over seeds (numpy's default, 0 for a single seed). Cells that exited with
the DQN joint-action memory error (sweep_status.json) appear in the table as "memory error" and as a note in their
panel, like the paper's dotted "memory error" lines.
"""
import argparse
import csv
import json
import math
import os
import sys
import textwrap
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from experiments import figures as figure_registry
from experiments import spec
from experiments.sweep import DEFAULT_ROOT, EVALUATOR_CSV, SWEEP_STATUS

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class SeedCurve:
  """One run's evaluations: sorted unique actor_steps (the last row wins on duplicates) and the metric."""

  def __init__(self, seed: int, steps: np.ndarray, values: np.ndarray, budget: Optional[int]):
    self.seed, self.steps, self.values, self.budget = seed, steps, values, budget

  @property
  def last_step(self) -> int:
    return int(self.steps[-1])

  @property
  def final(self) -> float:
    return float(self.values[-1])


def read_curve(path: str, metric: str) -> Optional[Tuple[np.ndarray, np.ndarray]]:
  rows: Dict[int, float] = {}
  try:
    with open(path, newline="") as f:
      for row in csv.DictReader(f):
        try:
          step, value = int(float(row["actor_steps"])), float(row[metric])
        except (KeyError, TypeError, ValueError):
          continue
        if math.isfinite(value):
          rows[step] = value
  except OSError:
    return None
  if not rows:
    return None
  steps = np.array(sorted(rows), dtype=np.int64)
  return steps, np.array([rows[s] for s in steps], dtype=np.float64)


def _read_json(path: str) -> dict:
  try:
    with open(path) as f:
      return json.load(f)
  except (OSError, ValueError):
    return {}


def collect(figure: spec.Figure, sweep_dir: str, metric: str = "episode_return",
            tasks: Optional[Sequence[str]] = None, variants: Optional[Sequence[str]] = None):
  """{(task, variant): [SeedCurve]} and {(task, variant): n memory-error seeds}, in the figure's order."""
  by_dir = {spec.task_dirname(t): t for t in figure.tasks}
  variant_dirs = sorted(d for d in os.listdir(sweep_dir) if os.path.isdir(os.path.join(sweep_dir, d)))
  ordered_variants = [v for v in figure.variants if v in variant_dirs] + \
      [v for v in variant_dirs if v not in figure.variants]
  curves: Dict[Tuple[str, str], List[SeedCurve]] = {}
  errors: Dict[Tuple[str, str], int] = {}
  for variant in ordered_variants:
    if variants and variant not in variants:
      continue
    vdir = os.path.join(sweep_dir, variant)
    for tdir in sorted(d for d in os.listdir(vdir) if os.path.isdir(os.path.join(vdir, d))):
      task = by_dir.get(tdir, tdir)
      if tasks and not any(w in (task, task.split(":", 1)[-1], tdir) for w in tasks):
        continue
      seed_dirs = sorted((d for d in os.listdir(os.path.join(vdir, tdir))
                          if d.startswith("seed") and os.path.isdir(os.path.join(vdir, tdir, d))),
                         key=lambda d: int(d[4:]) if d[4:].isdigit() else 10**9)
      for sdir in seed_dirs:
        workdir = os.path.join(vdir, tdir, sdir)
        status = _read_json(os.path.join(workdir, SWEEP_STATUS))
        if status.get("status") == "memory-error":
          errors[(task, variant)] = errors.get((task, variant), 0) + 1
          continue
        data = read_curve(os.path.join(workdir, EVALUATOR_CSV), metric)
        if data is None:
          continue
        budget = _read_json(os.path.join(workdir, "config.json")).get("agent", {}).get("num_steps")
        seed = int(sdir[4:]) if sdir[4:].isdigit() else -1
        curves.setdefault((task, variant), []).append(SeedCurve(seed, data[0], data[1], budget))
  return curves, errors


def aggregate(seeds: Sequence[SeedCurve], align: str = "common") -> Tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                            np.ndarray]:
  """(x, mean, std, n) over seeds; see the module docstring for `align`."""
  if align not in ("common", "any"):
    raise ValueError(f"align={align!r}: use common or any")
  end = min(s.last_step for s in seeds) if align == "common" else max(s.last_step for s in seeds)
  x = np.unique(np.concatenate([s.steps[s.steps <= end] for s in seeds]))
  values = np.full((len(seeds), len(x)), np.nan)
  for i, s in enumerate(seeds):
    inside = (x >= s.steps[0]) & (x <= s.last_step)
    values[i, inside] = np.interp(x[inside], s.steps, s.values)
  n = np.sum(~np.isnan(values), axis=0)
  keep = n > 0
  x, values, n = x[keep], values[:, keep], n[keep]
  mean = np.nanmean(values, axis=0)
  std = np.nanstd(values, axis=0)
  return x, mean, std, n


def _fmt(value: float) -> str:
  return f"{value:.1f}" if abs(value) >= 1 or value == 0 else f"{value:.3g}"


def final_table(figure: spec.Figure, curves, errors, metric: str) -> str:
  lines = [f"# {figure.title}", "",
           f"Figure `{figure.name}` ({figure.paper_ref or 'paper figure'}). Final greedy evaluation `{metric}`: "
           f"each seed's last evaluation, mean ± std (population) over seeds.", "",
           "| task | variant | final return (mean ± std) | seeds | steps reached | budget |",
           "|---|---|---|---|---|---|"]
  cells = list(dict.fromkeys([*figure.cells(), *curves, *errors]))
  for task, variant in cells:
    seeds = curves.get((task, variant))
    if seeds:
      finals = np.array([s.final for s in seeds])
      reached = [s.last_step for s in seeds]
      budgets = [s.budget or figure.tasks.get(task) for s in seeds]
      budget = max(b for b in budgets if b) if any(budgets) else None
      span = f"{min(reached)}" if min(reached) == max(reached) else f"{min(reached)}–{max(reached)}"
      partial = budget is not None and any(r < b for r, b in zip(reached, budgets) if b)
      lines.append(f"| {task} | {variant} | {_fmt(finals.mean())} ± {_fmt(finals.std())} | {len(seeds)} | "
                   f"{span}{' (partial)' if partial else ''} | {budget if budget else '-'} |")
    elif (task, variant) in errors:
      lines.append(f"| {task} | {variant} | memory error | {errors[(task, variant)]} | - | - |")
  return "\n".join(lines) + "\n"


def plot(figure: spec.Figure, curves, errors, path: str, align: str, metric: str) -> List[Tuple]:
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use("Agg")
  from matplotlib import pyplot as plt  # pylint: disable=g-import-not-at-top

  tasks = list(dict.fromkeys([t for t, _ in [*figure.cells(), *curves, *errors]
                              if any(k[0] == t for k in [*curves, *errors])]))
  variants = list(dict.fromkeys([v for _, v in [*figure.cells(), *curves, *errors]
                                 if any(k[1] == v for k in [*curves, *errors])]))
  colors = {v: plt.get_cmap("tab10")(i % 10) for i, v in enumerate(variants)}
  nrows = int(math.ceil(len(tasks) / 4))
  ncols = int(math.ceil(len(tasks) / nrows))  # at most 4 panels a row, rows balanced
  width = max(4.2 * ncols, 6.4)
  fig, axes = plt.subplots(nrows, ncols, figsize=(width, 3.0 * nrows + 1.0), squeeze=False, layout="constrained")
  rows = []
  for ax, task in zip(axes.flat, tasks):
    notes, drawn = [], False
    for variant in variants:
      seeds = curves.get((task, variant))
      if seeds:
        x, mean, std, n = aggregate(seeds, align)
        ax.plot(x, mean, color=colors[variant], label=variant, lw=1.6)
        ax.fill_between(x, mean - std, mean + std, color=colors[variant], alpha=0.2, lw=0)
        rows += [(variant, task, int(a), float(b), float(c), int(d)) for a, b, c, d in zip(x, mean, std, n)]
        drawn = True
      elif (task, variant) in errors:
        ax.plot([], [], color=colors[variant], ls=":", label=variant)
        notes.append(f"{variant}: memory error")
    if notes:
      ax.text(0.02, 0.98, "\n".join(notes), transform=ax.transAxes, va="top", fontsize=8, color="0.3")
    if not drawn:
      ax.set_xticks([])
      ax.set_yticks([])
    ax.set_title(task, fontsize=10)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(metric.replace("_", " "))
    ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 3))
    ax.grid(alpha=0.3)
  for ax in list(axes.flat)[len(tasks):]:
    ax.axis("off")
  handles, labels = {}, []
  for ax in axes.flat:
    for h, l in zip(*ax.get_legend_handles_labels()):
      if l not in handles:
        handles[l] = h
        labels.append(l)
  fig.legend([handles[l] for l in labels], labels, loc="outside lower center", ncol=min(len(labels), 6),
             frameon=False)
  title = textwrap.fill(f"{figure.title} (mean ± std over seeds)", width=int(width * 11))
  fig.suptitle(title, fontsize=11)
  fig.savefig(path, dpi=110)
  plt.close(fig)
  return rows


def _parser() -> argparse.ArgumentParser:
  parser = argparse.ArgumentParser(prog="decqn-plot", description="Plot a sweep's learning curves and final returns.",
                                   epilog=f"figures: {', '.join(figure_registry.names())}")
  parser.add_argument("figure", help="figure name or path of its module")
  parser.add_argument("--root", default=DEFAULT_ROOT, help=f"sweep root (default {DEFAULT_ROOT})")
  parser.add_argument("--out", default=None, help="output directory (default experiments/results/<figure>/)")
  parser.add_argument("--align", default="common", choices=("common", "any"), help="see decqn-plot's docstring")
  parser.add_argument("--metric", default="episode_return", help="evaluator column (e.g. success for MetaWorld)")
  parser.add_argument("--tasks", default=None, help="comma-separated tasks to include")
  parser.add_argument("--variants", default=None, help="comma-separated variants to include")
  return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
  args = _parser().parse_args(argv)
  try:
    figure = figure_registry.load(args.figure)
  except (figure_registry.UnknownFigure, ValueError) as error:
    print(f"decqn-plot: error: {error}", file=sys.stderr)
    return 2
  sweep_dir = os.path.join(os.path.abspath(args.root), figure.name)
  if not os.path.isdir(sweep_dir):
    print(f"decqn-plot: error: no sweep directory {sweep_dir} (run decqn-sweep {figure.name} first, or pass --root)",
          file=sys.stderr)
    return 2
  split = lambda s: [v.strip() for v in s.split(",") if v.strip()] if s else None  # noqa: E731
  curves, errors = collect(figure, sweep_dir, args.metric, split(args.tasks), split(args.variants))
  if not curves and not errors:
    print(f"decqn-plot: error: no evaluator logs ({EVALUATOR_CSV}) with column {args.metric!r} under {sweep_dir}",
          file=sys.stderr)
    return 1
  out = args.out or os.path.join(REPO_ROOT, "experiments", "results", figure.name)
  os.makedirs(out, exist_ok=True)
  png = os.path.join(out, "learning_curves.png")
  rows = plot(figure, curves, errors, png, args.align, args.metric)
  md = os.path.join(out, "final_returns.md")
  with open(md, "w") as f:
    f.write(final_table(figure, curves, errors, args.metric))
  with open(os.path.join(out, "curves.csv"), "w", newline="") as f:
    writer = csv.writer(f)
    writer.writerow(["variant", "task", "actor_steps", "mean", "std", "seeds"])
    writer.writerows(rows)
  runs = sum(len(v) for v in curves.values())
  print(f"[plot] {figure.name}: {runs} runs in {len(curves)} cells -> {png}, {md}")
  with open(md) as f:
    print(f.read(), end="")
  return 0


def run() -> None:
  sys.exit(main())


if __name__ == "__main__":
  run()
