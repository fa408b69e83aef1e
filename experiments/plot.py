"""decqn-plot FIGURE: learning curves (PNG), a table of final returns (markdown) and aggregate statistics from a
sweep's evaluator CSVs.

  decqn-plot matrix_games                                  # reads runs/sweeps/matrix_games/...
  decqn-plot matrix_games --root runs/sweeps_quick --out /tmp/matrix

Reads `<root>/<figure>/<variant>/<task>/seed<k>/logs/evaluator/logs.csv` (whatever exists: unfinished runs, missing
seeds and variants are fine) and writes into --out (default experiments/results/<figure>/):

  learning_curves.png   one panel per task, one line per variant: IQM over seeds of the greedy evaluation return
                        (--metric, default episode_return) against actor environment steps, shaded with its 95%
                        stratified-bootstrap confidence interval at every evaluation step (no band where only one
                        seed covers a step)
  final_returns.md      per task and variant: final return mean +- std over seeds, number of seeds, steps reached,
                        budget, then IQM of the final returns with its 95% stratified-bootstrap CI ("n/a" for one
                        seed); when the figure spans >= 2 tasks, a second table "Aggregate over tasks": per variant
                        the IQM over (seeds x tasks) of normalized final scores (SCORE_MAX) with its 95% CI
  curves.csv            the plotted numbers (variant, task, actor_steps, mean, std, seeds, iqm, ci_low, ci_high;
                        ci_low/ci_high empty where one seed covers the step)
  performance_profile.png  (figures with >= 2 tasks) rliable performance profile: per variant the fraction of runs
                        (seeds x tasks) whose normalized final score exceeds tau, with 95% stratified-bootstrap bands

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
panel, like the paper's dotted "memory error" lines; the aggregates leave them out.

Statistics (rliable, Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice"): IQM = the mean of
the middle 50% of the scores (rliable.metrics.aggregate_iqm, scipy's 25% trimmed mean); confidence intervals are
95% percentile intervals of a stratified bootstrap (rliable.library.get_interval_estimates: runs are resampled with
replacement within each task) with BOOTSTRAP_REPS resamples, numpy's global RNG seeded with BOOTSTRAP_SEED before
every estimate (rliable draws its indices from it), so the outputs are reproducible. The aggregate uses the same
number of seeds for every task of a variant: when seed counts differ across tasks, the minimum common number (the
lowest-numbered seeds of each task), which the table says. Normalized score = final value / SCORE_MAX of the task;
tasks without a SCORE_MAX entry for --metric are aggregated as raw values only if no task of the figure has one,
and are otherwise left out of the aggregate (the table says which).
"""
import argparse
import csv
import json
import math
import os
import sys
import textwrap
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from experiments import figures as figure_registry
from experiments import spec
from experiments.sweep import DEFAULT_ROOT, EVALUATOR_CSV, SWEEP_STATUS

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

BOOTSTRAP_REPS = 2000  # stratified-bootstrap resamples per estimate (rliable's default is 50000; 2000 keeps it fast)
BOOTSTRAP_SEED = 0     # numpy's global RNG is seeded with this before every estimate: reproducible CIs
CONFIDENCE = 0.95

# Best possible score for normalization (normalized score = final value / max), by (task or suite, metric): a
# task's own entry wins over its suite's ("dmc" for "dmc:walker_walk"). Metrics or suites without an entry are not
# normalized (MetaWorld episode returns have no fixed maximum).
SCORE_MAX: Dict[Tuple[str, str], float] = {
    ("dmc", "episode_return"): 1000.0,                  # Control Suite: 1000 steps x reward in [0, 1]
    ("metaworld", "success"): 1.0,                      # MetaWorld success rate (--metric=success), already in [0, 1]
    ("matrix:two_step", "episode_return"): 8.0,         # matrix games: the optimal return (decqn_acme.environments
    ("matrix:penalty", "episode_return"): 10.0,         # .matrix_games); penalty optimum 10 for every k <= 0
    ("matrix:penalty_1step", "episode_return"): 10.0,
    ("matrix:climbing", "episode_return"): 11.0,
    ("matrix:climbing_1step", "episode_return"): 11.0,
    ("matrix:penalty_1kstep", "episode_return"): 10.0 * 1000,  # 1K-step: the best payoff at each of 1000 steps
    ("matrix:climbing_1kstep", "episode_return"): 11.0 * 1000,
    ("matrix:climbing_1kstep_state", "episode_return"): 11.0 * 1000,
}


def score_max(task: str, metric: str) -> Optional[float]:
  """SCORE_MAX of `task` for `metric` (its own entry, else its suite's), None if it is not normalized."""
  return SCORE_MAX.get((task, metric), SCORE_MAX.get((task.split(":", 1)[0], metric)))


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
  """(sorted unique actor_steps, metric) of an evaluator CSV; rows whose step or value does not parse or is not
  finite are skipped, the last row wins on a duplicated step; None without such rows (or without the file)."""
  import pandas as pd  # pylint: disable=g-import-not-at-top
  try:
    frame = pd.read_csv(path, dtype=str, keep_default_na=False, on_bad_lines="skip")
  except (OSError, ValueError):  # missing/unreadable file; pandas' EmptyDataError and ParserError are ValueErrors
    return None
  if "actor_steps" not in frame.columns or metric not in frame.columns:
    return None
  steps = pd.to_numeric(frame["actor_steps"], errors="coerce").to_numpy(dtype=np.float64)
  values = pd.to_numeric(frame[metric], errors="coerce").to_numpy(dtype=np.float64)
  ok = np.isfinite(steps) & np.isfinite(values)
  if not ok.any():
    return None
  last = pd.Series(values[ok]).groupby(steps[ok].astype(np.int64)).last()  # sorted by step, last row wins
  return last.index.to_numpy(dtype=np.int64), last.to_numpy(dtype=np.float64)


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


def seed_matrix(seeds: Sequence[SeedCurve], align: str = "common") -> Tuple[np.ndarray, np.ndarray]:
  """(x, values[seed, x]) with NaN where a seed does not cover x; see the module docstring for `align`."""
  if align not in ("common", "any"):
    raise ValueError(f"align={align!r}: use common or any")
  end = min(s.last_step for s in seeds) if align == "common" else max(s.last_step for s in seeds)
  x = np.unique(np.concatenate([s.steps[s.steps <= end] for s in seeds]))
  values = np.full((len(seeds), len(x)), np.nan)
  for i, s in enumerate(seeds):
    inside = (x >= s.steps[0]) & (x <= s.last_step)
    values[i, inside] = np.interp(x[inside], s.steps, s.values)
  keep = np.any(~np.isnan(values), axis=0)
  return x[keep], values[:, keep]


def aggregate(seeds: Sequence[SeedCurve], align: str = "common") -> Tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                            np.ndarray]:
  """(x, mean, std, n) over seeds; see the module docstring for `align`."""
  x, values = seed_matrix(seeds, align)
  n = np.sum(~np.isnan(values), axis=0)
  mean = np.nanmean(values, axis=0)
  std = np.nanstd(values, axis=0)
  return x, mean, std, n


# --- rliable statistics. -------------------------------------------------------------------------------------------

def _iqm_columns(scores: np.ndarray) -> np.ndarray:
  """IQM of every column of scores[runs, (tasks,) columns]: rliable.metrics.aggregate_iqm (scipy's 25% trimmed
  mean over runs x tasks) per column, vectorized (one call per bootstrap resample instead of one per column)."""
  from scipy import stats  # pylint: disable=g-import-not-at-top
  return np.atleast_1d(stats.trim_mean(scores.reshape(-1, scores.shape[-1]), proportiontocut=0.25, axis=0))


def bootstrap(scores: Dict[str, np.ndarray], func: Callable[[np.ndarray], np.ndarray]):
  """rliable.library.get_interval_estimates (stratified bootstrap, percentile 95% CI) with BOOTSTRAP_REPS resamples
  and numpy's global RNG seeded with BOOTSTRAP_SEED (rliable draws its indices from it; the caller's RNG state is
  restored): {key: point estimates}, {key: array[2 (low, high), ...]}."""
  from rliable import library  # pylint: disable=g-import-not-at-top
  state = np.random.get_state()
  np.random.seed(BOOTSTRAP_SEED)
  try:
    return library.get_interval_estimates(scores, func, reps=BOOTSTRAP_REPS, confidence_interval_size=CONFIDENCE)
  finally:
    np.random.set_state(state)


def iqm_band(values: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
  """(iqm, ci_low, ci_high) over seeds of values[seed, step] (NaN = the seed does not cover the step): at each step
  the IQM of the seeds covering it and its 95% stratified-bootstrap CI, NaN CI where only one seed covers it.
  Steps covered by the same seeds are bootstrapped together (one rliable estimate per set of seeds)."""
  values = np.asarray(values, dtype=np.float64)
  iqm, low, high = (np.full(values.shape[1], np.nan) for _ in range(3))
  present = ~np.isnan(values)
  patterns, group = np.unique(present.T, axis=0, return_inverse=True)
  for g, pattern in enumerate(patterns):
    columns = np.flatnonzero(group.reshape(-1) == g)
    block = values[np.ix_(pattern, columns)]  # [seeds covering these steps, steps]
    if block.shape[0] == 0:
      continue
    iqm[columns] = _iqm_columns(block)
    if block.shape[0] >= 2:
      _, interval = bootstrap({"x": block[:, None, :]}, _iqm_columns)  # rliable layout [runs, tasks=1, steps]
      low[columns], high[columns] = interval["x"]
  return iqm, low, high


def iqm_ci(finals: Sequence[float]) -> Tuple[float, float, float]:
  """(IQM, ci_low, ci_high) of one cell's final returns over seeds; NaN CI for a single seed."""
  iqm, low, high = iqm_band(np.asarray(finals, dtype=np.float64)[:, None])
  return float(iqm[0]), float(low[0]), float(high[0])


class Aggregate:
  """One variant's normalized final scores over tasks: scores[run, task] (rliable's layout) and their IQM + CI."""

  def __init__(self, variant: str, tasks: List[str], scores: np.ndarray, seed_counts: List[int]):
    self.variant, self.tasks, self.scores, self.seed_counts = variant, tasks, scores, seed_counts
    self.iqm, self.low, self.high = float("nan"), float("nan"), float("nan")

  @property
  def seeds(self) -> int:
    return self.scores.shape[0]


def aggregate_over_tasks(curves, metric: str) -> Tuple[List[Aggregate], List[str]]:
  """Per variant (in order of appearance): the [runs, tasks] matrix of normalized final scores over the tasks it
  has data on, with the minimum common number of seeds per task (the lowest-numbered seeds), and rliable's IQM with
  a stratified-bootstrap 95% CI; plus notes for the table. Empty if the data spans fewer than 2 tasks."""
  from rliable import metrics  # pylint: disable=g-import-not-at-top
  tasks = list(dict.fromkeys(t for t, _ in curves))
  if len(tasks) < 2:
    return [], []
  notes = []
  maxima = {t: score_max(t, metric) for t in tasks}
  if all(m is None for m in maxima.values()):
    maxima = {t: 1.0 for t in tasks}
    notes.append(f"No normalization is defined for `{metric}` on these tasks: raw values are aggregated.")
  elif any(m is None for m in maxima.values()):
    left_out = [t for t in tasks if maxima[t] is None]
    notes.append(f"Left out (no normalization for `{metric}`): {', '.join(left_out)}.")
    tasks = [t for t in tasks if maxima[t] is not None]
  else:
    shown = dict.fromkeys(f"{t} {maxima[t]:g}" if (t, metric) in SCORE_MAX else
                          f"{t.split(':', 1)[0]}:* {maxima[t]:g}" for t in tasks)
    notes.append(f"Normalized score = final `{metric}` / max score: {'; '.join(shown)}.")
  results: List[Aggregate] = []
  for variant in dict.fromkeys(v for _, v in curves):
    cells = [(t, sorted(curves[(t, variant)], key=lambda s: s.seed)) for t in tasks if (t, variant) in curves]
    if not cells:
      continue
    counts = [len(seeds) for _, seeds in cells]
    k = min(counts)
    scores = np.array([[seeds[i].final / maxima[t] for t, seeds in cells] for i in range(k)])
    results.append(Aggregate(variant, [t for t, _ in cells], scores, counts))
  if not results:
    return [], notes
  point, interval = bootstrap({a.variant: a.scores for a in results}, lambda s: np.array([metrics.aggregate_iqm(s)]))
  for a in results:
    a.iqm = float(point[a.variant][0])
    if a.seeds >= 2:
      a.low, a.high = (float(v) for v in interval[a.variant][:, 0])
  uneven = [a for a in results if len(set(a.seed_counts)) > 1]
  if uneven:
    notes.append("Seed counts differ across tasks for " + ", ".join(
        f"{a.variant} ({min(a.seed_counts)}–{max(a.seed_counts)})" for a in uneven) +
        ": the aggregate uses the minimum common number of seeds per task (the lowest-numbered seeds).")
  if len({tuple(a.tasks) for a in results}) > 1:
    notes.append("Variants cover different tasks (see the tasks column): their aggregates are not directly "
                 "comparable.")
  return results, notes


def _fmt(value: float) -> str:
  return f"{value:.1f}" if abs(value) >= 1 or value == 0 else f"{value:.3g}"


def _fmt_ci(low: float, high: float, fmt: Callable[[float], str] = _fmt) -> str:
  return "n/a" if math.isnan(low) or math.isnan(high) else f"[{fmt(low)}, {fmt(high)}]"


def final_table(figure: spec.Figure, curves, errors, metric: str) -> str:
  ci = f"{CONFIDENCE:.0%} stratified-bootstrap CI ({BOOTSTRAP_REPS} resamples, seed {BOOTSTRAP_SEED})"
  lines = [f"# {figure.title}", "",
           f"Figure `{figure.name}` ({figure.paper_ref or 'paper figure'}). Final greedy evaluation `{metric}`: "
           f"each seed's last evaluation, mean ± std (population) over seeds; IQM (interquartile mean, rliable) "
           f"over seeds with its {ci}, n/a for one seed.", "",
           "| task | variant | final return (mean ± std) | seeds | steps reached | budget | final IQM | IQM 95% CI |",
           "|---|---|---|---|---|---|---|---|"]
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
      iqm, low, high = iqm_ci(finals)
      lines.append(f"| {task} | {variant} | {_fmt(finals.mean())} ± {_fmt(finals.std())} | {len(seeds)} | "
                   f"{span}{' (partial)' if partial else ''} | {budget if budget else '-'} | {_fmt(iqm)} | "
                   f"{_fmt_ci(low, high)} |")
    elif (task, variant) in errors:
      lines.append(f"| {task} | {variant} | memory error | {errors[(task, variant)]} | - | - | - | - |")
  results, notes = aggregate_over_tasks(curves, metric)
  if results or notes:
    fmt3 = lambda v: f"{v:.3f}"  # noqa: E731
    lines += ["", "## Aggregate over tasks", "",
              f"Per variant: IQM over (seeds x tasks) of the normalized final score with its {ci}; the bootstrap "
              f"resamples runs within each task. Seeds per task = the runs of each task in the aggregate.", ""]
    if results:
      lines += ["| variant | normalized IQM | IQM 95% CI | tasks | seeds per task |", "|---|---|---|---|---|"]
      lines += [f"| {a.variant} | {fmt3(a.iqm)} | {_fmt_ci(a.low, a.high, fmt3)} | {len(a.tasks)} | {a.seeds} |"
                for a in results]
      lines.append("")
    if any((t, v) in errors for v in [a.variant for a in results] for t in figure.tasks):
      notes.append("Memory-error cells are left out.")
    lines += [f"* {n}" for n in notes]
  return "\n".join(lines) + "\n"


def _colors(variants: Sequence[str]):
  from matplotlib import pyplot as plt  # pylint: disable=g-import-not-at-top
  return {v: plt.get_cmap("tab10")(i % 10) for i, v in enumerate(variants)}


def plot(figure: spec.Figure, curves, errors, path: str, align: str, metric: str) -> List[Tuple]:
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use("Agg")
  from matplotlib import pyplot as plt  # pylint: disable=g-import-not-at-top

  tasks = list(dict.fromkeys([t for t, _ in [*figure.cells(), *curves, *errors]
                              if any(k[0] == t for k in [*curves, *errors])]))
  variants = list(dict.fromkeys([v for _, v in [*figure.cells(), *curves, *errors]
                                 if any(k[1] == v for k in [*curves, *errors])]))
  colors = _colors(variants)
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
        x, values = seed_matrix(seeds, align)
        n = np.sum(~np.isnan(values), axis=0)
        mean, std = np.nanmean(values, axis=0), np.nanstd(values, axis=0)
        iqm, low, high = iqm_band(values)
        ax.plot(x, iqm, color=colors[variant], label=variant, lw=1.6)
        ax.fill_between(x, low, high, color=colors[variant], alpha=0.2, lw=0)
        rows += [(variant, task, int(a), float(b), float(c), int(d), float(e), float(f), float(g))
                 for a, b, c, d, e, f, g in zip(x, mean, std, n, iqm, low, high)]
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
  title = textwrap.fill(f"{figure.title} (IQM over seeds, shaded: {CONFIDENCE:.0%} stratified-bootstrap CI)",
                        width=int(width * 11))
  fig.suptitle(title, fontsize=11)
  fig.savefig(path, dpi=110)
  plt.close(fig)
  return rows


def performance_profile(figure: spec.Figure, curves, metric: str, path: str) -> bool:
  """performance_profile.png (rliable.library.create_performance_profile + rliable.plot_utils) of the normalized
  final scores of aggregate_over_tasks; False (nothing written) when the data spans fewer than 2 tasks."""
  results, _ = aggregate_over_tasks(curves, metric)
  if len({t for a in results for t in a.tasks}) < 2:
    return False
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use("Agg")
  from matplotlib import pyplot as plt  # pylint: disable=g-import-not-at-top
  from rliable import library, plot_utils  # pylint: disable=g-import-not-at-top

  scores = {a.variant: a.scores for a in results}
  every = np.concatenate([s.reshape(-1) for s in scores.values()])
  tau = np.linspace(min(0.0, float(every.min())), max(1.0, float(every.max())), 101)
  state = np.random.get_state()
  np.random.seed(BOOTSTRAP_SEED)  # rliable's stratified bootstrap draws from numpy's global RNG
  try:
    profiles, cis = library.create_performance_profile(scores, tau, reps=BOOTSTRAP_REPS,
                                                       confidence_interval_size=CONFIDENCE)
  finally:
    np.random.set_state(state)
  fig, ax = plt.subplots(figsize=(7.0, 4.6), layout="constrained")
  variants = list(dict.fromkeys([v for _, v in figure.cells()] + [a.variant for a in results]))
  colors = {v: c for v, c in _colors(variants).items() if v in scores}
  plot_utils.plot_performance_profiles(profiles, tau, performance_profile_cis=cis, colors=colors, ax=ax,
                                       xlabel=r"normalized final score $\tau$",
                                       ylabel=r"fraction of runs with score $> \tau$", labelsize="medium",
                                       ticklabelsize="medium")
  labels = [f"{a.variant} ({len(a.tasks)} tasks x {a.seeds} seeds)" for a in results]
  ax.legend(ax.get_lines()[:len(labels)], labels, fontsize="small", frameon=False, loc="upper right")
  ax.set_title(textwrap.fill(f"{figure.title}: performance profile over runs (seeds x tasks), shaded: "
                             f"{CONFIDENCE:.0%} stratified-bootstrap CI", width=80), fontsize=10)
  fig.savefig(path, dpi=110)
  plt.close(fig)
  return True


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


def _csv_value(value):
  return "" if isinstance(value, float) and math.isnan(value) else value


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
    writer.writerow(["variant", "task", "actor_steps", "mean", "std", "seeds", "iqm", "ci_low", "ci_high"])
    writer.writerows([_csv_value(v) for v in row] for row in rows)
  profile = os.path.join(out, "performance_profile.png")
  if performance_profile(figure, curves, args.metric, profile):
    written = f", {profile}"
  else:
    written = ""
    if os.path.exists(profile):  # a previous run's profile of more tasks would no longer match these outputs
      os.remove(profile)
  runs = sum(len(v) for v in curves.values())
  print(f"[plot] {figure.name}: {runs} runs in {len(curves)} cells -> {png}, {md}{written}")
  with open(md) as f:
    print(f.read(), end="")
  return 0


def run() -> None:
  sys.exit(main())


if __name__ == "__main__":
  run()
