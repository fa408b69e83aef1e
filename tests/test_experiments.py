"""experiments/: figure configs are valid decqn-train runs; decqn-sweep plans, skips, resumes and runs; decqn-plot
turns a sweep into a PNG and a markdown table. One real tiny sweep (two-step matrix game, ~300 steps)."""
import csv
import json
import os
import shlex
import subprocess
import sys

import numpy as np
import pytest

from experiments import figures, plot, spec, sweep

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = dict(os.environ, JAX_PLATFORMS="cpu")
ALL = figures.all_figures()
IDS = [f.name for f in ALL]
PAPER_FIGURES = {"state_benchmark", "dqn_scaling", "pixel_benchmark", "c51", "obs_noise", "reward_noise",
                 "matrix_games", "rainbow_ablations", "bdq_aggregation", "hgqn_aggregation"}


def _cli(module, *args, timeout=120):
  return subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, env=ENV, capture_output=True, text=True,
                        timeout=timeout)


def _write_eval_csv(workdir, steps, returns=None):
  os.makedirs(os.path.join(workdir, "logs", "evaluator"), exist_ok=True)
  returns = returns if returns is not None else [float(i) for i in range(len(steps))]
  with open(os.path.join(workdir, sweep.EVALUATOR_CSV), "w", newline="") as f:
    writer = csv.writer(f)
    writer.writerow(["actor_steps", "episode_return", "episode_return_std"])
    for s, r in zip(steps, returns):
      writer.writerow([s, r, 0.0])


# --- Figure configs. ----------------------------------------------------------------------------------------------

def test_every_paper_figure_has_a_config():
  assert PAPER_FIGURES <= set(IDS), sorted(PAPER_FIGURES - set(IDS))


@pytest.mark.parametrize("figure", ALL, ids=IDS)
def test_figure_is_valid(figure):
  from decqn_acme import environments
  figure.validate()  # flags are decqn-train flags (launch.flags) with parseable values, none reserved
  known = spec.train_flag_names()
  assert {"num_bins", "algorithm", "aggregation", "obs_noise", "k", "head"} <= known
  for task, steps in figure.tasks.items():
    environments.check_name(task)
    assert steps > 0
  for task, variant in figure.cells():
    flags = figure.flags_for(task, variant)
    assert not set(flags) & set(spec.RESERVED_FLAGS)
    config = spec.agent_config(task, flags, steps=figure.tasks[task])
    config.validate()  # DecQNConfig's own checks
    if figure.expected_error(task, variant) is None and task in spec.ACTION_DIMS:
      config.validate(num_action_dims=spec.ACTION_DIMS[task])
  runs = figure.runs()
  assert len(runs) == len(figure.cells()) * figure.seeds
  assert len({r.relpath() for r in runs}) == len(runs)


def test_budgets_and_seeds_follow_the_paper():
  for figure in ALL:
    assert figure.seeds == 10, figure.name
    for task, steps in figure.tasks.items():
      table = spec.PIXEL_STEPS if figure.common_flags.get("obs") == "pixels" else {
          **spec.STATE_STEPS, **spec.METAWORLD_STEPS, **spec.MATRIX_STEPS}
      assert steps == table[task], (figure.name, task)
  assert spec.STATE_STEPS["dmc:humanoid_run"] == 30_000_000 and spec.PIXEL_STEPS["dmc:quadruped_run"] == 10_000_000
  assert spec.MATRIX_STEPS["matrix:two_step"] == 60_000 and spec.MATRIX_STEPS["matrix:climbing_1kstep"] == 200_000
  assert len(figures.load("state_benchmark").tasks) == 20  # 15 Control Suite + 5 MetaWorld


def test_action_dims_match_the_environments():
  from dm_control import suite
  from decqn_acme import environments
  from decqn_acme.environments import dm_control as dmc
  for task, dims in spec.ACTION_DIMS.items():
    if task.startswith("dmc:"):
      domain, name = dmc.split_task(task[4:])
      assert suite.load(domain, name).action_spec().shape == (dims,), task
  for task in ("matrix:two_step", "matrix:penalty_1kstep", "metaworld:assembly-v3"):
    assert environments.make_environment(task, 0, 3).action_spec().shape == (spec.ACTION_DIMS[task],), task


def test_expected_memory_errors_are_the_papers():
  dqn = figures.load("dqn_scaling")
  errors = {(t, v) for t, v in dqn.cells() if dqn.expected_error(t, v)}
  assert errors == {("dmc:quadruped_run", "dqn_3bins"), ("dmc:humanoid_walk", "dqn_3bins"),
                    ("dmc:dog_walk", "dqn_3bins")}
  c51 = figures.load("c51")
  assert {(t, v) for t, v in c51.cells() if c51.expected_error(t, v)} == {
      (t, v) for t in ("dmc:quadruped_run", "dmc:humanoid_walk") for v in ("dqn", "dqn_c51")}


@pytest.mark.parametrize("name", ["matrix_games", "matrix_penalty_k"])
def test_matrix_cells_pass_decqn_train_validation(name, tmp_path):
  """The full pre-start check of decqn-train (builds the environment with its options) for every matrix cell."""
  from decqn_acme.environments import EnvironmentOptions
  from launch import common
  from launch.flags import RunOptions
  figure = figures.load(name)
  for task, variant in figure.cells():
    flags = figure.flags_for(task, variant)
    config = spec.agent_config(task, flags, steps=figure.tasks[task])
    env_options = EnvironmentOptions.create(
        obs=config.obs, obs_noise=flags.get("obs_noise", 0.0), reward_noise=flags.get("reward_noise", 0.0),
        variant=flags.get("variant"), k=flags.get("k"), reward_space=flags.get("reward_space"),
        max_episode_steps=flags.get("max_episode_steps"))
    options = RunOptions(str(tmp_path), "single", 1, env_options, 300.0, 5.0, 10.0)
    env_spec = common.validate(config, options)
    assert config.n_step == 1 and config.epsilon in (0.5, 1.0)  # matrix suite defaults unless the variant says
    if task == "matrix:two_step":
      assert config.num_bins == 2 and env_spec.actions.shape == (2,)


def test_load_by_name_or_path_and_unknown_figure():
  assert figures.load("matrix_games").name == "matrix_games"
  assert figures.load("experiments/matrix_games").name == "matrix_games"
  assert figures.load(os.path.join(ROOT, "experiments", "figures", "matrix_games.py")).name == "matrix_games"
  with pytest.raises(figures.UnknownFigure, match="figures: bdq_aggregation, c51"):
    figures.load("nope")
  result = _cli("experiments.sweep", "nope")
  assert result.returncode == 2
  lines = [l for l in result.stderr.splitlines() if l.startswith("decqn-sweep: error:")]
  assert len(lines) == 1 and "unknown figure 'nope'" in lines[0] and "matrix_games" in lines[0], result.stderr


def test_console_scripts_are_registered():
  with open(os.path.join(ROOT, "setup.py")) as f:
    text = f.read()
  assert "decqn-sweep=experiments.sweep:run" in text and "decqn-plot=experiments.plot:run" in text
  assert os.path.exists(os.path.join(ROOT, "experiments", "__init__.py"))


# --- decqn-sweep: planning, dry run, skip / resume. ----------------------------------------------------------------

def test_shrink_keeps_a_final_evaluation():
  assert spec.shrink(1_000_000, steps_scale=0.01) == 10_000
  assert spec.shrink(60_000, max_steps=300) == 300
  assert spec.shrink(60_000, max_steps=305) == 310  # rounded up to a multiple of evals
  assert spec.shrink(60_000, max_steps=10**9) == 60_000  # not shrunk: unchanged
  figure = figures.load("matrix_games")
  for p in sweep.plan(figure, "/tmp/unused-root", seeds=1, steps_scale=0.01):
    flags = dict(p.run.flags)
    assert p.run.steps % flags["eval_every"] == 0, (p.run.task, p.run.steps, flags)
  full = sweep.plan(figure, "/tmp/unused-root", seeds=1, tasks=["two_step"], variants=["decqn"])[0]
  assert full.run.steps == 60_000 and dict(full.run.flags)["eval_every"] == 2000


def test_dry_run_prints_the_exact_commands(tmp_path, capsys):
  root = tmp_path / "sweeps"
  code = sweep.main(["matrix_games", f"--root={root}", "--tasks=matrix:two_step,penalty_1kstep",
                     "--variants=decqn,decqn_optimistic", "--seeds=2", "--max_steps=600", "--set", "eval_episodes=2",
                     "--dry_run"])
  out = capsys.readouterr().out
  assert code == 0
  assert not root.exists(), "a dry run creates nothing"
  commands = [shlex.split(l) for l in out.splitlines() if l.startswith(sys.executable)]
  expected = []
  for seed in (0, 1):
    for task, variant, extra in [
        ("matrix:two_step", "decqn", ["--eval_episodes=2", "--eval_every=60", "--num_bins=2"]),
        ("matrix:penalty_1kstep", "decqn", ["--eval_episodes=2", "--eval_every=60"]),
        ("matrix:penalty_1kstep", "decqn_optimistic", ["--eval_episodes=2", "--eval_every=60",
                                                       "--optimistic=true"])]:
      workdir = root / "matrix_games" / variant / task.replace(":", "_") / f"seed{seed}"
      expected.append([sys.executable, "-m", "launch.train", f"--env={task}", f"--seed={seed}", "--num_steps=600",
                       f"--workdir={workdir}", "--launch=single", *extra])
  assert commands == expected  # decqn_optimistic only on the 1K-step games; seed-major order
  assert out.count("# [would-run]") == 6


def test_filters_and_bad_arguments_exit_2(tmp_path, capsys):
  root = f"--root={tmp_path}"
  for args, message in [
      (["matrix_games", "--variants=nope"], "--variants: nope not in figure matrix_games"),
      (["matrix_games", "--tasks=dmc:walker_walk"], "is not a task of figure matrix_games"),
      (["matrix_games", "--tasks=two_step", "--variants=decqn_optimistic"], "no runs of figure matrix_games"),
      (["matrix_games", "--set", "num_steps=5"], "the sweep sets --num_steps itself"),
      (["matrix_games", "--set", "no_such_flag=1"], "not a decqn-train flag"),
      (["matrix_games", "--set", "eval_every=abc"], "eval_every=abc"),
      (["matrix_games", "--launch=slurm"], "--launch='slurm' is not supported"),
      (["matrix_games", "--seeds=0"], "--seeds=0"),
  ]:
    assert sweep.main([*args, root, "--dry_run"]) == 2, args
    err = capsys.readouterr().err
    assert message in err and err.count("decqn-sweep: error:") == 1, (args, err)


def test_skips_finished_and_resumes_partial_runs(tmp_path, capsys):
  root = tmp_path / "sweeps"
  figure = figures.load("matrix_games")
  planned = sweep.plan(figure, str(root), seeds=3, tasks=["two_step"], variants=["decqn"], max_steps=300)
  done_csv, done_status, partial = (p.workdir for p in planned)
  _write_eval_csv(done_csv, [0, 150, 300])  # the evaluator reached the budget
  os.makedirs(done_status)
  with open(os.path.join(done_status, "status.json"), "w") as f:  # a distributed run that finished
    json.dump({"status": "finished", "actor_steps": 300}, f)
  _write_eval_csv(partial, [0, 150])  # stopped half way
  with open(os.path.join(partial, "config.json"), "w") as f:
    json.dump({"agent": {"num_steps": 300}}, f)
  states = [sweep.run_state(p.workdir, 300)[0] for p in planned]
  assert states == ["finished", "finished", "partial"]
  assert sweep.run_state(done_csv, 600)[0] == "partial"  # a larger budget resumes the same workdir

  args = ["matrix_games", f"--root={root}", "--tasks=two_step", "--variants=decqn", "--seeds=3", "--max_steps=300"]
  assert sweep.main([*args, "--dry_run"]) == 0
  out = capsys.readouterr().out
  assert f"# [skip: finished] {done_csv}" in out and f"# [skip: finished] {done_status}" in out
  assert f"# [would-resume] {partial}" in out
  assert sum(l.startswith(sys.executable) for l in out.splitlines()) == 1  # only the partial run's command

  _write_eval_csv(partial, [0, 150, 300])
  assert sweep.main(args) == 0  # nothing left to run: no subprocess, exit 0
  out = capsys.readouterr().out
  assert out.count("already finished") == 3 and "total: 3 skipped" in out


def test_expected_memory_error_is_reported_not_failed(tmp_path):
  root = tmp_path / "sweeps"
  args = ["dqn_scaling", f"--root={root}", "--tasks=quadruped_run", "--variants=dqn_3bins", "--seeds=1",
          "--max_steps=100"]
  result = _cli("experiments.sweep", *args)
  assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
  assert "memory-error" in result.stdout and "expected (paper: DQN memory error)" in result.stdout
  workdir = root / "dqn_scaling" / "dqn_3bins" / "dmc_quadruped_run" / "seed0"
  status = json.loads((workdir / sweep.SWEEP_STATUS).read_text())
  assert status["status"] == "memory-error" and "3**12" in status["message"]
  again = _cli("experiments.sweep", *args)  # recorded: not relaunched
  assert again.returncode == 0 and "recorded by an earlier sweep" in again.stdout


def test_failed_run_gives_nonzero_exit_and_summary(tmp_path, capsys, monkeypatch):
  """A run whose decqn-train exits non-zero: exit code 1, the summary names it and the error line."""
  root = tmp_path / "sweeps"
  figure = figures.load("matrix_games")
  planned = sweep.plan(figure, str(root), seeds=1, tasks=["two_step"], variants=["decqn", "dqn"], max_steps=300)
  fail = [sys.executable, "-c", "import sys; print('decqn-train: error: boom'); sys.exit(3)"]
  # A finished run is known by its status.json (what decqn-train writes in every launch type), not its stdout.
  status = os.path.join(planned[1].workdir, "status.json")
  ok = [sys.executable, "-c", f"import json, os; os.makedirs(os.path.dirname({status!r}), exist_ok=True); "
        f"json.dump({{'status': 'finished', 'actor_steps': 300}}, open({status!r}, 'w'))"]
  planned[0].command, planned[1].command = fail, ok
  assert sweep.execute(planned, max_parallel=2, poll_seconds=0.05)
  table = sweep.summary_table(planned)
  assert [p.result for p in planned] == ["failed", "finished"]
  assert "decqn-train: error: boom (exit 3" in table and "1 failed, 1 finished" in table
  assert json.loads(open(os.path.join(planned[0].workdir, sweep.SWEEP_STATUS)).read())["status"] == "failed"


# --- decqn-plot on fake data. ---------------------------------------------------------------------------------------

def test_aggregate_aligns_runs_of_different_lengths():
  a = plot.SeedCurve(0, np.array([0, 100, 200, 300]), np.array([0.0, 1.0, 2.0, 3.0]), 300)
  b = plot.SeedCurve(1, np.array([0, 100, 200]), np.array([2.0, 3.0, 4.0]), 300)
  c = plot.SeedCurve(2, np.array([0, 150]), np.array([0.0, 3.0]), 300)  # off-grid evaluation: interpolated
  x, mean, std, n = plot.aggregate([a, b], "common")
  assert x.tolist() == [0, 100, 200] and mean.tolist() == [1.0, 2.0, 3.0] and std.tolist() == [1.0] * 3
  assert n.tolist() == [2, 2, 2]
  x, mean, _, n = plot.aggregate([a, b], "any")
  assert x.tolist() == [0, 100, 200, 300] and n.tolist() == [2, 2, 2, 1] and mean[-1] == 3.0
  x, mean, _, n = plot.aggregate([a, c], "common")
  assert x.tolist() == [0, 100, 150] and np.allclose(mean, [0.0, 1.5, 2.25])


def test_plot_partial_fake_sweep(tmp_path):
  root, out = tmp_path / "sweeps", tmp_path / "out"
  base = root / "rainbow_ablations"
  for variant, lengths in [("decqn", [5, 5]), ("no_per", [5, 3])]:
    for seed, length in enumerate(lengths):
      workdir = base / variant / "dmc_walker_walk" / f"seed{seed}"
      _write_eval_csv(str(workdir), [i * 250_000 for i in range(length)], [100.0 * i + seed for i in range(length)])
      (workdir / "config.json").write_text(json.dumps({"agent": {"num_steps": 1_000_000}}))
  result = _cli("experiments.plot", "rainbow_ablations", f"--root={root}", f"--out={out}")
  assert result.returncode == 0, result.stderr[-3000:]
  assert (out / "learning_curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
  table = (out / "final_returns.md").read_text()
  assert "| dmc:walker_walk | decqn | 400.5 ± 0.5 | 2 | 1000000 | 1000000 |" in table
  assert "| dmc:walker_walk | no_per | 300.5 ± 99.5 | 2 | 500000–1000000 (partial) | 1000000 |" in table
  rows = list(csv.DictReader(open(out / "curves.csv")))
  assert max(int(r["actor_steps"]) for r in rows if r["variant"] == "no_per") == 500_000  # common alignment
  missing = _cli("experiments.plot", "c51", f"--root={root}", f"--out={out}")
  assert missing.returncode == 2 and "no sweep directory" in missing.stderr


# --- A real tiny sweep, then decqn-plot on it. ----------------------------------------------------------------------

def test_real_tiny_matrix_sweep_then_plot(tmp_path):
  root, out = tmp_path / "sweeps", tmp_path / "results"
  args = ["matrix_games", f"--root={root}", "--tasks=matrix:two_step", "--variants=decqn,dqn", "--seeds=1",
          "--max_steps=300", "--evals=5", "--set", "eval_episodes=1", "--max_parallel=2"]
  result = _cli("experiments.sweep", *args, timeout=240)
  assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
  assert "total: 2 finished" in result.stdout
  for variant in ("decqn", "dqn"):
    workdir = root / "matrix_games" / variant / "matrix_two_step" / "seed0"
    assert sweep.evaluated_steps(str(workdir)) == 300
    config = json.loads((workdir / "config.json").read_text())["agent"]
    assert config["num_steps"] == 300 and config["num_bins"] == 2 and config["eval_every"] == 60
    assert config["algorithm"] == variant and config["n_step"] == 1 and config["epsilon"] == 0.5
    assert "[decqn] done: 300 actor steps" in (workdir / sweep.SWEEP_LOG).read_text()

  again = _cli("experiments.sweep", *args)
  assert again.returncode == 0 and "total: 2 skipped" in again.stdout, again.stdout[-2000:]

  plotted = _cli("experiments.plot", "matrix_games", f"--root={root}", f"--out={out}")
  assert plotted.returncode == 0, plotted.stderr[-3000:]
  assert (out / "learning_curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
  rows = [l for l in (out / "final_returns.md").read_text().splitlines() if l.startswith("| matrix:")]
  assert len(rows) == 2
  for row, variant in zip(rows, ("decqn", "dqn")):
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[0] == "matrix:two_step" and cells[1] == variant
    mean, std = (float(v) for v in cells[2].split(" ± "))
    assert 0.0 <= mean <= 8.0 and std == 0.0
    assert cells[3:6] == ["1", "300", "300"]  # then the IQM columns


def test_sweep_started_in_the_background_stops_on_sigint_and_its_run_checkpoints(tmp_path):
  """Shells start background jobs with SIGINT ignored; the sweep still stops on it and its runs save and exit."""
  import signal  # pylint: disable=g-import-not-at-top
  import time  # pylint: disable=g-import-not-at-top
  root = tmp_path / "sweeps"
  process = subprocess.Popen(
      [sys.executable, "-m", "experiments.sweep", "matrix_games", "--tasks=matrix:two_step", "--variants=decqn",
       "--seeds=1", f"--root={root}", "--set", "hidden_size=32", "--set", "min_replay_size=100",
       "--set", "checkpoint_every_seconds=1000"],
      cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
      env=dict(os.environ, JAX_PLATFORMS="cpu"), start_new_session=True,
      preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
  run = root / "matrix_games" / "decqn" / "matrix_two_step" / "seed0"
  try:
    deadline = time.time() + 300
    while time.time() < deadline and not (run / "logs" / "evaluator" / "logs.csv").exists():
      assert process.poll() is None, process.stdout.read()[-3000:]
      time.sleep(1)
    process.send_signal(signal.SIGINT)
    output, _ = process.communicate(timeout=150)
  finally:
    if process.poll() is None:
      os.killpg(process.pid, signal.SIGKILL)  # the sweep and the run it started
  assert process.returncode == 130, output[-3000:]
  assert "interrupted" in output
  assert os.listdir(run / "checkpoints" / "learner"), "the interrupted run saved no checkpoint"
