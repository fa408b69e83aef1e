"""The Dockerfile, checked outside Docker by scripts/check_dockerfile.py (no Docker engine runs in CI or here).

test_dockerfile_builds_outside_docker performs the Dockerfile's COPY and RUN steps in a temp directory (a fresh .venv
from requirements/lock.txt through scripts/setup_env.sh; about 1.5 minutes with a warm uv cache), smoke-tests the
default command with --dry_run and renders a dm_control frame with MUJOCO_GL=egl. Set DECQN_SKIP_DOCKERFILE_CHECK=1
to skip it in quick local runs.
"""
import importlib.util
import os
import signal
import subprocess
import sys
import textwrap

import pytest

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(REPO_ROOT, "scripts", "check_dockerfile.py")
CHECK_TIMEOUT = 900


def _load_script():
  spec = importlib.util.spec_from_file_location("check_dockerfile", SCRIPT)
  module = importlib.util.module_from_spec(spec)
  sys.modules[spec.name] = module  # dataclasses resolve their module through sys.modules
  spec.loader.exec_module(module)
  return module


check_dockerfile = _load_script()

SAMPLE = textwrap.dedent("""\
    # a comment
    FROM --platform=linux/amd64 python:3.10-slim-bookworm AS base
    ARG EXTRA=1
    RUN apt-get update && apt-get install -y --no-install-recommends \\
          libegl1 libgl1 \\
    # a comment inside the continuation
          ffmpeg=7:5.1 \\
        && rm -rf /var/lib/apt/lists/*
    ENV A=1 B="two words"
    ENV D 4 5
    ENV C=${A}x E=$UNSET_IN_THIS_FILE
    ENV PATH=/app/.venv/bin:$PATH
    WORKDIR /app
    COPY setup.py Makefile ./
    COPY ["requirements/", "requirements/"]
    COPY --chown=1000:1000 scripts/ scripts/
    RUN bash scripts/setup_env.sh \\
        && echo done
    RUN ["python", "-c", "print(1)"]
    VOLUME ["/app/runs"]
    CMD ["scripts/docker_reproduce.sh", "matrix_games"]
    """)


def test_parser_continuations_env_forms_and_copy():
  instructions = check_dockerfile.parse_dockerfile(SAMPLE)
  assert [i.name for i in instructions] == ["FROM", "ARG", "RUN", "ENV", "ENV", "ENV", "ENV", "WORKDIR", "COPY",
                                            "COPY", "COPY", "RUN", "RUN", "VOLUME", "CMD"]
  apt = instructions[2]
  assert apt.line == 4
  assert "# a comment" not in apt.args and apt.args.endswith("rm -rf /var/lib/apt/lists/*")
  assert check_dockerfile.apt_packages(apt.args) == ["libegl1", "libgl1", "ffmpeg"]

  assert check_dockerfile.parse_env_args('A=1 B="two words" C=3') == [("A", "1"), ("B", "two words"), ("C", "3")]
  assert check_dockerfile.parse_env_args("A 1") == [("A", "1")]
  assert check_dockerfile.parse_env_args("D 4 5") == [("D", "4 5")]

  assert check_dockerfile.parse_copy_args("setup.py Makefile ./") == ({}, ["setup.py", "Makefile"], "./")
  assert check_dockerfile.parse_copy_args('["requirements/", "requirements/"]') == ({}, ["requirements/"],
                                                                                    "requirements/")
  assert check_dockerfile.parse_copy_args("--chown=1000:1000 scripts/ scripts/") == ({"chown": "1000:1000"},
                                                                                     ["scripts/"], "scripts/")

  build = check_dockerfile.summarize(instructions)
  assert not build.problems
  assert build.base_image == "python:3.10-slim-bookworm"
  assert build.env == {"A": "1", "B": "two words", "D": "4 5", "C": "1x", "E": "$UNSET_IN_THIS_FILE",
                       "PATH": "/app/.venv/bin:$PATH"}
  assert build.workdir == build.first_workdir == "/app"
  kinds = [(s.kind, s.sources or s.argv) for s in build.steps]
  assert kinds[1:4] == [("COPY", ["setup.py", "Makefile"]), ("COPY", ["requirements/"]), ("COPY", ["scripts/"])]
  run = build.steps[4]
  assert run.argv == ["bash scripts/setup_env.sh && echo done"] and not run.exec_form
  assert run.env["EXTRA"] == "1" and run.shell == ["/bin/sh", "-c"]
  assert build.steps[5].exec_form and build.steps[5].argv == ["python", "-c", "print(1)"]
  assert build.volumes == ["/app/runs"]
  assert build.default_argv == ["scripts/docker_reproduce.sh", "matrix_games"]


def test_setup_packages_of_this_repo():
  with open(os.path.join(REPO_ROOT, "setup.py")) as f:
    assert check_dockerfile.setup_packages(f.read()) == ["benchmarks", "decqn_acme", "experiments", "launch"]


def test_static_checks_fail_on_a_bad_dockerfile(tmp_path, capsys):
  (tmp_path / "setup.py").write_text("from setuptools import setup\nsetup(packages=['pkg'])\n")
  (tmp_path / "Dockerfile").write_text("FROM python:3.11-slim\nWORKDIR /app\nCOPY setup.py missing/ ./\n"
                                       'CMD ["make", "train"]\n')
  rc = check_dockerfile.main(["--dockerfile", str(tmp_path / "Dockerfile"), "--static"])
  out = capsys.readouterr().out
  assert rc == 1, out
  assert "[FAIL] FROM python:3.11-slim is not a python:3.10 image" in out
  assert "[FAIL] line 3: COPY source missing/ does not exist" in out
  assert check_dockerfile.main(["--dockerfile", str(tmp_path / "nope")]) == 2


@pytest.mark.timeout(CHECK_TIMEOUT + 60)
@pytest.mark.skipif(os.environ.get("DECQN_SKIP_DOCKERFILE_CHECK") == "1", reason="DECQN_SKIP_DOCKERFILE_CHECK=1")
def test_dockerfile_builds_outside_docker():
  proc = subprocess.Popen([sys.executable, SCRIPT], cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, errors="replace", start_new_session=True)
  try:
    out, _ = proc.communicate(timeout=CHECK_TIMEOUT)
  except subprocess.TimeoutExpired:
    proc.terminate()  # the script kills its running step and removes its temp dir on SIGTERM
    try:
      out, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
      os.killpg(proc.pid, signal.SIGKILL)
      out, _ = proc.communicate()
    pytest.fail(f"scripts/check_dockerfile.py timed out after {CHECK_TIMEOUT} s:\n{out}")
  assert proc.returncode == 0, f"scripts/check_dockerfile.py exited {proc.returncode}:\n{out}"
  assert "[FAIL]" not in out, out
  for needle in ("RUN bash scripts/setup_env.sh exited 0", "CMD smoke", "EGL rendering in the fresh .venv"):
    assert needle in out, out
