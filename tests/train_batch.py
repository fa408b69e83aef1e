"""Runs several `decqn-train` command lines one after the other in ONE Python process (a test helper).

  python -m tests.train_batch PLAN.json

PLAN.json: [{"name": ..., "argv": [...], "log": "<dir>"}, ...]. Each command line goes through launch.train's own
path, the one `python -m launch.train` takes under absl's app.run (launch.train._parse, then launch.train.main: flags
-> config -> validate -> workdir checks -> launch.single.run), with the absl flags reset between runs. Its stdout
and stderr (file descriptors 1 and 2, so also what C++ code prints) go to <log>/stdout and <log>/stderr, and its exit
code to <log>/returncode, written last (tests wait for that file). What the batch saves is the ~5-15 s of imports
(jax, tensorflow via reverb/acme, dm_control) every separate subprocess pays.
"""
import json
import os
import signal
import sys
import traceback


def _exit_code(code) -> int:
  if code is None:
    return 0
  return code if isinstance(code, int) else 1


def run_one(argv, log_dir: str) -> int:
  from absl import flags  # pylint: disable=g-import-not-at-top
  from launch import train  # pylint: disable=g-import-not-at-top
  os.makedirs(log_dir, exist_ok=True)
  handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
  sys.stdout.flush()
  sys.stderr.flush()
  saved = os.dup(1), os.dup(2)
  with open(os.path.join(log_dir, "stdout"), "w") as out, open(os.path.join(log_dir, "stderr"), "w") as err:
    os.dup2(out.fileno(), 1)
    os.dup2(err.fileno(), 2)
    try:
      flags.FLAGS.unparse_flags()
      train.main(train._parse(["decqn-train", *argv]))  # pylint: disable=protected-access
      code = 0
    except SystemExit as exit_:
      code = _exit_code(exit_.code)
    except KeyboardInterrupt:
      code = 130
    except BaseException:  # pylint: disable=broad-except
      traceback.print_exc()
      code = 1
    finally:
      flags.FLAGS.unparse_flags()
      sys.stdout.flush()
      sys.stderr.flush()
      os.dup2(saved[0], 1)
      os.dup2(saved[1], 2)
      for s, handler in handlers.items():
        signal.signal(s, handler)
  with open(os.path.join(log_dir, "returncode.tmp"), "w") as f:
    f.write(str(code))
  os.replace(os.path.join(log_dir, "returncode.tmp"), os.path.join(log_dir, "returncode"))
  return code


def main(plan_path: str) -> int:
  with open(plan_path) as f:
    plan = json.load(f)
  for case in plan:
    print(f"[train_batch] {case['name']}: {' '.join(case['argv'])}", flush=True)
    if run_one(case["argv"], case["log"]) == 130:
      print("[train_batch] interrupted", flush=True)
      return 130
  return 0


if __name__ == "__main__":
  sys.exit(main(sys.argv[1]))
