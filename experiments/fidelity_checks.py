"""The checks the fidelity issue asks for after its changes, as runs and a summary table.

  python -m experiments.fidelity_checks --root=runs/fidelity            # runs whatever is not finished yet
  python -m experiments.fidelity_checks --root=runs/fidelity --summarize --out=experiments/results/fidelity_checks

Runs (single process, decqn-train defaults unless named):
  * cartpole_swingup, 100k steps, seed 0: the greedy return must stay >= 700 with the new defaults;
  * climbing and penalty 1-step games, 10k steps, seeds 0-1, the authors' exploration (the default): does the
    climbing game's resting point move from (+1,+1), where per-dimension epsilon 0.5 left it?
  * walker_walk and cheetah_run x {authors, per_dimension} exploration, 20k steps, seeds 0-1: does the
    exploration semantics change early learning?
Each run is resumable (same command, same workdir); finished runs are skipped.
"""
import argparse
import os
import subprocess
import sys
from typing import List, Tuple

import pandas as pd

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def runs() -> List[Tuple[str, List[str]]]:
  out = [("cartpole_swingup_100k_s0", ["--env=dmc:cartpole_swingup", "--num_steps=100000", "--eval_every=10000",
                                       "--eval_episodes=5", "--seed=0"])]
  for seed in (0, 1):
    for game in ("climbing", "penalty"):
      out.append((f"{game}_1step_authors_s{seed}", [f"--env=matrix:{game}_1step", "--num_steps=10000",
                                                    "--eval_every=1000", "--eval_episodes=1", f"--seed={seed}"]))
  for seed in (0, 1):
    for task in ("walker_walk", "cheetah_run"):
      for exploration in ("authors", "per_dimension"):
        out.append((f"{task}_{exploration}_s{seed}", [f"--env=dmc:{task}", "--num_steps=20000", "--eval_every=10000",
                                                      "--eval_episodes=3", f"--exploration={exploration}",
                                                      f"--seed={seed}"]))
  return out


def _finished(workdir: str) -> bool:
  path = os.path.join(workdir, "status.json")
  return os.path.exists(path) and '"finished"' in open(path).read()


def run_all(root: str) -> int:
  for name, flags in runs():
    workdir = os.path.join(root, name)
    if _finished(workdir):
      continue
    command = [sys.executable, "-m", "launch.train", f"--workdir={workdir}", *flags]
    print("[fidelity]", " ".join(command), flush=True)
    code = subprocess.call(command, cwd=REPO_ROOT)
    if code != 0:
      return code
  return 0


def summarize(root: str, out: str) -> None:
  rows = []
  for name, flags in runs():
    csv_path = os.path.join(root, name, "logs", "evaluator", "logs.csv")
    if not os.path.exists(csv_path):
      continue
    frame = pd.read_csv(csv_path)
    frame.insert(0, "run", name)
    frame.insert(1, "flags", " ".join(flags))
    rows.append(frame[["run", "flags", "actor_steps", "episode_return", "learner_steps"]])
  curves = pd.concat(rows, ignore_index=True)
  os.makedirs(out, exist_ok=True)
  curves.to_csv(os.path.join(out, "curves.csv"), index=False)
  lines = ["| run | flags | greedy return at each evaluation (actor steps: return) | final |", "|---|---|---|---|"]
  for name, group in curves.groupby("run", sort=False):
    points = " ".join(f"{int(s) // 1000}k: {r:.1f}" for s, r in zip(group.actor_steps, group.episode_return))
    lines.append(f"| {name} | `{group['flags'].iloc[0]}` | {points} | **{group.episode_return.iloc[-1]:.1f}** |")
  with open(os.path.join(out, "table.md"), "w") as f:
    f.write("\n".join(lines) + "\n")
  print("\n".join(lines))


def main() -> int:
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("--root", default="runs/fidelity")
  parser.add_argument("--summarize", action="store_true")
  parser.add_argument("--out", default=os.path.join(REPO_ROOT, "experiments", "results", "fidelity_checks"))
  args = parser.parse_args()
  if args.summarize:
    summarize(os.path.abspath(args.root), args.out)
    return 0
  return run_all(os.path.abspath(args.root))


if __name__ == "__main__":
  sys.exit(main())
