"""decqn-plot's rliable statistics on hand-checkable data: IQM, stratified-bootstrap CIs, normalization, the
aggregate over tasks of a fake sweep, the performance profile, curves.csv's new columns, pandas CSV reading."""
import json
import os

import numpy as np
import pandas as pd
import pytest

from experiments import plot


def _write_eval_csv(workdir, steps, returns):
  os.makedirs(os.path.join(workdir, "logs", "evaluator"), exist_ok=True)
  with open(os.path.join(workdir, "logs", "evaluator", "logs.csv"), "w") as f:
    f.write("actor_steps,episode_return,episode_return_std\n")
    f.writelines(f"{s},{r},0.0\n" for s, r in zip(steps, returns))


def _curve(seed, final, steps=(0, 100)):
  return plot.SeedCurve(seed, np.array(steps), np.array([0.0] * (len(steps) - 1) + [float(final)]), steps[-1])


# --- IQM and confidence intervals. -----------------------------------------------------------------------------------

def test_iqm_is_the_mean_of_the_middle_half_and_its_ci_contains_it():
  from rliable import metrics
  scores = np.arange(1.0, 9.0)  # 1..8: the middle 50% is 3, 4, 5, 6
  iqm, low, high = plot.iqm_ci(scores)
  assert iqm == pytest.approx(4.5) == metrics.aggregate_iqm(scores[:, None])
  assert low < 4.5 < high and 1.0 <= low and high <= 8.0
  assert plot.iqm_ci(scores) == (iqm, low, high)  # fixed bootstrap seed: reproducible
  # The vectorized per-step IQM is rliable's aggregate_iqm column by column.
  values = np.random.RandomState(1).normal(size=(7, 5))
  assert np.allclose(plot._iqm_columns(values), [metrics.aggregate_iqm(values[:, j]) for j in range(5)])


def test_ci_shrinks_with_more_seeds_and_leaves_the_callers_rng_alone():
  few = np.arange(10.0)              # 10 seeds
  many = np.tile(np.arange(10.0), 8)  # the same distribution, 80 seeds
  _, low_few, high_few = plot.iqm_ci(few)
  _, low_many, high_many = plot.iqm_ci(many)
  assert high_many - low_many < 0.6 * (high_few - low_few)
  np.random.seed(123)
  expected = np.random.rand()
  np.random.seed(123)
  plot.iqm_ci(few)
  assert np.random.rand() == expected


def test_one_seed_has_a_value_and_no_ci():
  iqm, low, high = plot.iqm_ci([3.0])
  assert iqm == 3.0 and np.isnan(low) and np.isnan(high)
  assert plot._fmt_ci(low, high) == "n/a"


def test_band_per_step_with_seeds_dropping_out():
  values = np.array([[0.0, 1.0, 2.0], [2.0, 3.0, np.nan], [4.0, 5.0, np.nan]])  # --align=any: 3, 3, 1 seeds
  iqm, low, high = plot.iqm_band(values)
  assert iqm.tolist() == [2.0, 3.0, 2.0]  # 3 seeds: trimmed mean cuts int(0.75) = 0 -> the mean
  assert np.all(low[:2] < iqm[:2]) and np.all(iqm[:2] < high[:2])
  assert np.isnan(low[2]) and np.isnan(high[2])


# --- Normalization and the aggregate over tasks. ---------------------------------------------------------------------

def test_normalization_table():
  assert plot.score_max("dmc:walker_walk", "episode_return") == 1000.0
  assert plot.score_max("metaworld:door-open-v3", "success") == 1.0
  assert plot.score_max("metaworld:door-open-v3", "episode_return") is None
  assert plot.score_max("matrix:two_step", "episode_return") == 8.0
  assert plot.score_max("matrix:penalty_1step", "episode_return") == 10.0
  assert plot.score_max("matrix:climbing_1step", "episode_return") == 11.0
  assert plot.score_max("matrix:penalty_1kstep", "episode_return") == 10_000.0
  assert plot.score_max("matrix:climbing_1kstep_state", "episode_return") == 11_000.0
  assert plot.score_max("dmc:walker_walk", "episode_length") is None


def test_dmc_scores_are_normalized_by_1000():
  curves = {("dmc:walker_walk", "decqn"): [_curve(0, 500.0), _curve(1, 700.0)],
            ("dmc:cheetah_run", "decqn"): [_curve(0, 250.0), _curve(1, 50.0)]}
  (result,), notes = plot.aggregate_over_tasks(curves, "episode_return")
  assert result.tasks == ["dmc:walker_walk", "dmc:cheetah_run"] and result.seeds == 2
  assert np.allclose(result.scores, [[0.5, 0.25], [0.7, 0.05]])  # [runs, tasks]
  assert result.iqm == pytest.approx(np.mean([0.25, 0.5]))  # 4 scores: the middle two
  assert result.low <= result.iqm <= result.high
  assert any("dmc:* 1000" in n for n in notes)


def test_matrix_games_normalized_by_the_optimal_return():
  curves = {("matrix:two_step", "decqn"): [_curve(0, 8.0), _curve(1, 7.0)],
            ("matrix:climbing_1kstep", "decqn"): [_curve(0, 11_000.0), _curve(1, 5_500.0)]}
  (result,), _ = plot.aggregate_over_tasks(curves, "episode_return")
  assert np.allclose(result.scores, [[1.0, 1.0], [7.0 / 8.0, 0.5]])


def test_tasks_without_normalization_are_left_out_or_all_raw():
  mixed = {("dmc:walker_walk", "decqn"): [_curve(0, 500.0)], ("dmc:cheetah_run", "decqn"): [_curve(0, 300.0)],
           ("metaworld:door-open-v3", "decqn"): [_curve(0, 4000.0)]}
  (result,), notes = plot.aggregate_over_tasks(mixed, "episode_return")
  assert result.tasks == ["dmc:walker_walk", "dmc:cheetah_run"]
  assert any("Left out" in n and "metaworld:door-open-v3" in n for n in notes)
  raw = {("metaworld:door-open-v3", "decqn"): [_curve(0, 4000.0)], ("metaworld:hammer-v3", "decqn"): [_curve(0, 2.0)]}
  (result,), notes = plot.aggregate_over_tasks(raw, "episode_return")
  assert np.allclose(result.scores, [[4000.0, 2.0]]) and any("raw values" in n for n in notes)
  assert plot.aggregate_over_tasks({("dmc:walker_walk", "decqn"): [_curve(0, 1.0)]}, "episode_return") == ([], [])


# --- A fake sweep of two tasks through decqn-plot. -------------------------------------------------------------------

def _fake_sweep(root):
  """rainbow_ablations on walker_walk and cheetah_run; final returns chosen so the normalized aggregate is easy:
  decqn: walker 100..400 (4 seeds), cheetah 500..800 (4 seeds) -> 0.1..0.8, IQM = mean(0.3, 0.4, 0.5, 0.6) = 0.45;
  no_per: walker 100..400 (4 seeds), cheetah 500, 600 (2 seeds) -> 2 seeds per task: 0.1, 0.2, 0.5, 0.6 -> 0.35."""
  base = root / "rainbow_ablations"
  finals = {("decqn", "dmc_walker_walk"): [100, 200, 300, 400], ("decqn", "dmc_cheetah_run"): [500, 600, 700, 800],
            ("no_per", "dmc_walker_walk"): [100, 200, 300, 400], ("no_per", "dmc_cheetah_run"): [500, 600]}
  for (variant, task), values in finals.items():
    for seed, final in enumerate(values):
      workdir = base / variant / task / f"seed{seed}"
      _write_eval_csv(str(workdir), [0, 500_000, 1_000_000], [0.0, final / 2, float(final)])
      (workdir / "config.json").write_text(json.dumps({"agent": {"num_steps": 1_000_000}}))


def _rows(table, prefix):
  return [[c.strip() for c in line.strip("|").split("|")] for line in table.splitlines() if line.startswith(prefix)]


def test_fake_sweep_of_two_tasks_aggregate_profile_and_curves(tmp_path):
  root, out = tmp_path / "sweeps", tmp_path / "out"
  _fake_sweep(root)
  assert plot.main(["rainbow_ablations", f"--root={root}", f"--out={out}"]) == 0
  table = (out / "final_returns.md").read_text()
  assert ("| task | variant | final return (mean ± std) | seeds | steps reached | budget | final IQM | IQM 95% CI |"
          in table)  # the old columns first, in their order; the new ones appended
  walker = _rows(table, "| dmc:walker_walk | decqn |")[0]
  assert walker[:6] == ["dmc:walker_walk", "decqn", "250.0 ± 111.8", "4", "1000000", "1000000"]
  assert walker[6] == "250.0"  # IQM of 100..400 = mean(200, 300)
  walker_low, walker_high = (float(v) for v in walker[7].strip("[]").split(", "))
  assert 100.0 <= walker_low < 250.0 < walker_high <= 400.0
  cheetah = _rows(table, "| dmc:cheetah_run | no_per |")[0]
  assert cheetah[3] == "2" and cheetah[6] == "550.0"
  assert "## Aggregate over tasks" in table
  decqn, no_per = _rows(table, "| decqn |"), _rows(table, "| no_per |")
  assert decqn[0][:2] == ["decqn", "0.450"] and decqn[0][3:] == ["2", "4"]
  assert no_per[0][:2] == ["no_per", "0.350"] and no_per[0][3:] == ["2", "2"]
  low, high = (float(v) for v in decqn[0][2].strip("[]").split(", "))
  assert low < 0.45 < high
  assert "no_per (2–4)" in table and "minimum common number of seeds" in table
  assert "decqn (" not in table.split("Seed counts differ")[1]  # decqn has 4 seeds on both tasks

  assert (out / "performance_profile.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
  assert (out / "learning_curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

  curves = pd.read_csv(out / "curves.csv")
  assert list(curves.columns) == ["variant", "task", "actor_steps", "mean", "std", "seeds", "iqm", "ci_low",
                                  "ci_high"]
  last = curves[(curves.variant == "decqn") & (curves.task == "dmc:walker_walk") & (curves.actor_steps == 1_000_000)]
  assert last.iloc[0]["mean"] == 250.0 and last.iloc[0]["iqm"] == 250.0
  assert last.iloc[0]["ci_low"] == pytest.approx(walker_low, abs=0.05)  # the table rounds to 1 decimal
  assert last.iloc[0]["ci_high"] == pytest.approx(walker_high, abs=0.05)
  assert (curves.ci_low <= curves.iqm).all() and (curves.iqm <= curves.ci_high).all()

  again = tmp_path / "again"
  assert plot.main(["rainbow_ablations", f"--root={root}", f"--out={again}"]) == 0
  assert (again / "final_returns.md").read_text() == table  # fixed bootstrap seed
  assert (again / "curves.csv").read_text() == (out / "curves.csv").read_text()

  # One task: no aggregate, no performance profile (a stale one from the run above is removed).
  assert plot.main(["rainbow_ablations", f"--root={root}", f"--out={out}", "--tasks=walker_walk"]) == 0
  assert not (out / "performance_profile.png").exists()
  assert "Aggregate" not in (out / "final_returns.md").read_text()


def test_one_seed_rows_print_n_a_and_empty_csv_ci(tmp_path):
  root, out = tmp_path / "sweeps", tmp_path / "out"
  workdir = root / "rainbow_ablations" / "decqn" / "dmc_walker_walk" / "seed0"
  _write_eval_csv(str(workdir), [0, 1000], [1.0, 321.0])
  assert plot.main(["rainbow_ablations", f"--root={root}", f"--out={out}"]) == 0
  row = _rows((out / "final_returns.md").read_text(), "| dmc:walker_walk |")[0]
  assert row[2:4] == ["321.0 ± 0.0", "1"] and row[6:] == ["321.0", "n/a"]
  curves = pd.read_csv(out / "curves.csv")
  assert curves.iqm.tolist() == [1.0, 321.0] and curves.ci_low.isna().all() and curves.ci_high.isna().all()
  assert not (out / "performance_profile.png").exists()


# --- Evaluator CSVs read with pandas: the hand-written reader's behaviour. ------------------------------------------

def test_read_curve_skips_bad_rows_and_keeps_the_last_duplicate(tmp_path):
  path = tmp_path / "logs.csv"
  path.write_text("actor_steps,episode_return,success\n"
                  "0,1.0,0\n"
                  "1000.0,2.0,1\n"
                  "1000,3.0,1\n"          # duplicate step: the last row wins
                  "2000,nan,1\n"          # non-finite: skipped
                  "x,4.0,1\n"             # unparseable step: skipped
                  "3000,,1\n"             # empty value: skipped
                  "4000,5.0\n")           # short row (e.g. being written): success missing, return kept
  steps, values = plot.read_curve(str(path), "episode_return")
  assert steps.tolist() == [0, 1000, 4000] and values.tolist() == [1.0, 3.0, 5.0]
  assert steps.dtype == np.int64
  steps, values = plot.read_curve(str(path), "success")
  assert steps.tolist() == [0, 1000, 2000, 3000] and values.tolist() == [0.0, 1.0, 1.0, 1.0]
  assert plot.read_curve(str(path), "no_such_column") is None
  empty = tmp_path / "empty.csv"
  empty.write_text("")
  assert plot.read_curve(str(empty), "episode_return") is None
  header_only = tmp_path / "header.csv"
  header_only.write_text("actor_steps,episode_return\n")
  assert plot.read_curve(str(header_only), "episode_return") is None
  assert plot.read_curve(str(tmp_path / "missing.csv"), "episode_return") is None
