#!/usr/bin/env python3
"""Checks the repo's Dockerfile outside Docker (no Docker engine runs on the development machines).

  python3 scripts/check_dockerfile.py                 # full check, a fresh .venv from the lock in a temp dir
  python3 scripts/check_dockerfile.py --keep          # ... and keep the temp dir (its path is printed)
  python3 scripts/check_dockerfile.py --workdir DIR   # use DIR as the image's WORKDIR (kept; a second run reuses
                                                      # its .venv, so setup_env.sh's stamp makes the RUN a no-op)
  python3 scripts/check_dockerfile.py --static        # only the checks that install nothing (FROM, COPY, apt)

Standard library only; any python3 runs it. It parses the Dockerfile (FROM, ARG, ENV, WORKDIR, COPY/ADD, RUN,
SHELL, VOLUME, CMD/ENTRYPOINT; line continuations and comments) and then, on this host:

  FROM     the base image is python:3.10 (requirements/lock.txt is compiled for 3.10)
  COPY     every source exists in the build context, and what the install and the commands need is copied:
           setup.py, requirements/lock.txt, scripts/setup_env.sh, every top-level package of setup.py, the CMD's
           entry script, and Makefile/tests/pytest.ini for the `make train` / `make test` alternative commands
  apt      lists the `apt-get install` packages; with apt-cache (and apt lists) on the host, checks every name is
           known and that the no-recommends dependency closure holds Mesa's software EGL stack
  build    simulates the build in a temp directory standing for WORKDIR: performs the COPY steps (repo files;
           .venv, runs/, __pycache__ and .pytest_cache are skipped), exports the ENV values (paths under WORKDIR
           remapped; DECQN_PYTHON replaced by a local Python 3.10, found as setup_env.sh finds it, when its value
           does not exist here) and runs every RUN step that is not an apt/dpkg step exactly as written, with the
           Dockerfile's shell (/bin/sh -c unless SHELL says otherwise) in that directory; this builds a fresh .venv
           from the lock, whose installed versions are then compared with the lock
  CMD      runs the default command with --dry_run appended (the sweep prints its commands, nothing trains) and
           checks it exits 0 and writes under the VOLUME
  EGL      in the fresh .venv with MUJOCO_GL=egl: a dm_control cartpole/swingup frame physics.render(64, 64)

One line per check ([ok] / [warn] / [FAIL]). Exit 0 if nothing failed, 1 otherwise, 2 on usage errors. The apt step
itself is not run (it needs root and the image's Debian); the host's own libraries serve the EGL check.
"""
import argparse
import dataclasses
import glob
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional, Sequence, Tuple

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SKIP_NAMES = {".venv", "__pycache__", ".pytest_cache", ".git"}
SKIP_TOP_LEVEL = {"runs"}
APT_RE = re.compile(r"(^|[\s;&|(])(apt-get|apt|aptitude|dpkg)(\s|$)")
DEFAULT_SHELL = ["/bin/sh", "-c"]
EGL_PACKAGES = ("libegl1", "libegl-mesa0", "libgl1-mesa-dri")  # libglvnd's EGL, Mesa's EGL vendor, swrast/llvmpipe
RUN_TIMEOUT = 1800


# ----------------------------------------------------------------------------------------------------------- parsing


@dataclasses.dataclass
class Instruction:
  name: str  # upper case: FROM, RUN, ...
  args: str  # the rest of the logical line, continuations joined
  line: int  # 1-based line of the instruction's first physical line


def parse_dockerfile(text: str) -> List[Instruction]:
  """Logical instructions of a Dockerfile: comments dropped, `\\` continuations joined (also across comment lines
  and blank lines inside a continuation, as Docker does); honours a leading `# escape=`` ` parser directive."""
  escape = "\\"
  lines = text.splitlines()
  for raw in lines:
    m = re.match(r"^\s*#\s*escape\s*=\s*(\S)\s*$", raw)
    if m:
      escape = m.group(1)
      break
    if not re.match(r"^\s*#\s*\w+\s*=", raw):
      break  # directives only at the very top
  out: List[Instruction] = []
  buf: List[str] = []
  start = 0
  for i, raw in enumerate(lines, 1):
    stripped = raw.strip()
    if buf and (not stripped or stripped.startswith("#")):
      continue  # comment / empty line inside a continuation
    if not buf:
      if not stripped or stripped.startswith("#"):
        continue
      start = i
    body = raw.rstrip()
    if body.endswith(escape):
      buf.append(body[:-1])
      continue
    buf.append(body)
    logical = " ".join(part.strip() for part in buf).strip()
    buf = []
    name, _, args = logical.partition(" ")
    out.append(Instruction(name.upper(), args.strip(), start))
  if buf:
    logical = " ".join(part.strip() for part in buf).strip()
    name, _, args = logical.partition(" ")
    out.append(Instruction(name.upper(), args.strip(), start))
  return out


def expand_vars(value: str, env: Dict[str, str], keep_unknown: bool = False) -> str:
  """Docker's build-time substitution: $VAR, ${VAR}, ${VAR:-default}, ${VAR:+alt}; `\\$` is a literal `$`.
  keep_unknown leaves plain references to undefined names as they are (they belong to the base image's ENV, e.g.
  $PATH, and are expanded later against this host's environment)."""

  def repl(m: "re.Match[str]") -> str:
    if m.group(0) == "\\$":
      return "$"
    name = m.group("braced") or m.group("plain")
    op, word = m.group("op"), m.group("word") or ""
    val = env.get(name)
    if val is None and op is None and keep_unknown:
      return m.group(0)
    if op == ":-":
      return val if val else word
    if op == ":+":
      return word if val else ""
    return val or ""

  pattern = r"\\\$|\$\{(?P<braced>\w+)(?:(?P<op>:[-+])(?P<word>[^}]*))?\}|\$(?P<plain>[A-Za-z_]\w*)"
  return re.sub(pattern, repl, value)


def parse_env_args(args: str) -> List[Tuple[str, str]]:
  """`ENV A=1 B="two words"` -> [(A, 1), (B, two words)]; legacy `ENV A 1 2` -> [(A, "1 2")]."""
  first = args.split(None, 1)[0] if args.split() else ""
  if "=" not in first:
    key, _, value = args.partition(" ")
    value = value.strip()
    if len(value) >= 2 and value[0] == value[-1] and value[0] in "\"'":
      value = value[1:-1]
    return [(key, value)]
  pairs = []
  for token in shlex.split(args, posix=True):
    key, sep, value = token.partition("=")
    if not sep:
      raise ValueError(f"ENV token {token!r} is not KEY=VALUE")
    pairs.append((key, value))
  return pairs


def parse_json_or_shell(args: str) -> Tuple[List[str], bool]:
  """RUN/CMD/ENTRYPOINT/SHELL arguments: (argv, True) for the JSON exec form, ([command string], False) else."""
  s = args.strip()
  if s.startswith("["):
    try:
      argv = json.loads(s)
      if isinstance(argv, list) and all(isinstance(a, str) for a in argv):
        return argv, True
    except ValueError:
      pass
  return [s], False


def split_flags(args: str) -> Tuple[Dict[str, str], str]:
  """Leading `--flag=value` / `--flag` options of COPY/ADD/RUN/FROM, and the rest."""
  flags: Dict[str, str] = {}
  rest = args.strip()
  while rest.startswith("--"):
    token, _, rest = rest.partition(" ")
    key, _, value = token[2:].partition("=")
    flags[key] = value
    rest = rest.strip()
  return flags, rest


def parse_copy_args(args: str) -> Tuple[Dict[str, str], List[str], str]:
  """`COPY [--chown=..] src... dest` or the JSON form -> (flags, sources, dest)."""
  flags, rest = split_flags(args)
  if rest.startswith("["):
    parts = json.loads(rest)
  else:
    parts = rest.split()
  if len(parts) < 2:
    raise ValueError(f"COPY needs a source and a destination: {args!r}")
  return flags, parts[:-1], parts[-1]


def apt_packages(command: str) -> List[str]:
  """Package names of the `apt-get install` / `apt install` commands in a shell command string."""
  pkgs: List[str] = []
  for segment in re.split(r"&&|\|\||;|\|", command):
    tokens = segment.split()
    for j, tok in enumerate(tokens):
      if os.path.basename(tok) in ("apt-get", "apt", "aptitude") and "install" in tokens[j + 1:]:
        after = tokens[tokens.index("install", j + 1) + 1:]
        pkgs += [t.split("=")[0] for t in after if not t.startswith("-")]
        break
  return pkgs


@dataclasses.dataclass
class Step:
  kind: str  # COPY, RUN
  line: int
  env: Dict[str, str]  # Dockerfile ENV/ARG values in force (expanded, container paths)
  workdir: str  # container WORKDIR in force
  argv: List[str] = dataclasses.field(default_factory=list)  # RUN: the command (exec form or [shell string])
  exec_form: bool = False
  shell: List[str] = dataclasses.field(default_factory=lambda: list(DEFAULT_SHELL))
  sources: List[str] = dataclasses.field(default_factory=list)  # COPY
  dest: str = ""
  flags: Dict[str, str] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class Build:
  base_image: str = ""
  base_count: int = 0
  env: Dict[str, str] = dataclasses.field(default_factory=dict)
  first_workdir: str = ""
  workdir: str = "/"
  steps: List[Step] = dataclasses.field(default_factory=list)
  volumes: List[str] = dataclasses.field(default_factory=list)
  cmd: List[str] = dataclasses.field(default_factory=list)
  cmd_exec_form: bool = True
  entrypoint: List[str] = dataclasses.field(default_factory=list)
  problems: List[str] = dataclasses.field(default_factory=list)

  @property
  def default_argv(self) -> List[str]:
    """What `docker run IMAGE` executes."""
    cmd = self.cmd if self.cmd_exec_form else DEFAULT_SHELL + self.cmd
    return self.entrypoint + cmd


def summarize(instructions: Sequence[Instruction]) -> Build:
  """The build's state and steps, in order (the last stage of a multi-stage file)."""
  b = Build()
  args: Dict[str, str] = {}
  shell = list(DEFAULT_SHELL)
  for ins in instructions:
    scope = {**args, **b.env}
    if ins.name == "FROM":
      _, rest = split_flags(expand_vars(ins.args, args))
      b.base_image = rest.split()[0] if rest.split() else ""
      b.base_count += 1
      if b.base_count > 1:  # a new stage: everything before belonged to another stage
        b.env, b.steps, b.workdir, b.first_workdir, b.volumes = {}, [], "/", "", []
        b.cmd, b.entrypoint, shell = [], [], list(DEFAULT_SHELL)
    elif ins.name == "ARG":
      name, _, default = ins.args.partition("=")
      args[name.strip()] = expand_vars(default.strip().strip("\"'"), scope)
    elif ins.name == "ENV":
      try:
        for key, value in parse_env_args(ins.args):  # substitution sees the values from before this ENV
          b.env[key] = expand_vars(value, scope, keep_unknown=True)
      except ValueError as e:
        b.problems.append(f"line {ins.line}: {e}")
    elif ins.name == "WORKDIR":
      path = expand_vars(ins.args.strip().strip("\"'"), scope)
      b.workdir = os.path.normpath(os.path.join(b.workdir, path))
      if not b.first_workdir:
        b.first_workdir = b.workdir
    elif ins.name in ("COPY", "ADD"):
      try:
        flags, sources, dest = parse_copy_args(expand_vars(ins.args, scope))
      except ValueError as e:
        b.problems.append(f"line {ins.line}: {e}")
        continue
      if not b.first_workdir:
        b.first_workdir = b.workdir
      b.steps.append(Step(ins.name, ins.line, dict(b.env), b.workdir, sources=sources, dest=dest, flags=flags))
    elif ins.name == "RUN":
      _, rest = split_flags(ins.args)
      argv, exec_form = parse_json_or_shell(rest)
      b.steps.append(Step("RUN", ins.line, {**args, **b.env}, b.workdir, argv=argv, exec_form=exec_form,
                          shell=list(shell)))
    elif ins.name == "SHELL":
      argv, exec_form = parse_json_or_shell(ins.args)
      if exec_form:
        shell = argv
      else:
        b.problems.append(f"line {ins.line}: SHELL needs the JSON form")
    elif ins.name == "VOLUME":
      argv, exec_form = parse_json_or_shell(expand_vars(ins.args, scope))
      b.volumes += argv if exec_form else argv[0].split()
    elif ins.name == "CMD":
      b.cmd, b.cmd_exec_form = parse_json_or_shell(ins.args)
    elif ins.name == "ENTRYPOINT":
      argv, exec_form = parse_json_or_shell(ins.args)
      b.entrypoint = argv if exec_form else DEFAULT_SHELL + argv
  return b


def setup_packages(setup_py_text: str) -> List[str]:
  """Top-level packages setup.py installs: from `find_packages(include=[...])` or a literal `packages=[...]`."""
  m = re.search(r"find_packages\(([^)]*)\)", setup_py_text, re.S) or re.search(r"packages\s*=\s*\[([^\]]*)\]",
                                                                                   setup_py_text, re.S)
  if not m:
    return []
  names = re.findall(r"[\"']([\w.*]+)[\"']", m.group(1))
  return sorted({n.split(".")[0] for n in names if n.split(".")[0] not in ("*", "")})


# ------------------------------------------------------------------------------------------------------- the checks


class Report:

  def __init__(self):
    self.failed = 0

  def ok(self, msg: str):
    print(f"[ok] {msg}", flush=True)

  def warn(self, msg: str):
    print(f"[warn] {msg}", flush=True)

  def fail(self, msg: str, output: str = ""):
    self.failed += 1
    print(f"[FAIL] {msg}", flush=True)
    if output:
      tail = output.strip().splitlines()[-40:]
      print("\n".join("       | " + line for line in tail), flush=True)

  def check(self, cond: bool, ok_msg: str, fail_msg: str, output: str = "") -> bool:
    if cond:
      self.ok(ok_msg)
    else:
      self.fail(fail_msg, output)
    return cond


def run_group(argv: Sequence[str], cwd: str, env: Dict[str, str], timeout: float) -> Tuple[int, str, float]:
  """Runs argv in its own process group (killed as a whole on timeout); (returncode, stdout+stderr, seconds)."""
  t0 = time.monotonic()
  proc = subprocess.Popen(list(argv), cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, errors="replace", start_new_session=True)
  try:
    out, _ = proc.communicate(timeout=timeout)
  except subprocess.TimeoutExpired:
    os.killpg(proc.pid, signal.SIGKILL)
    out, _ = proc.communicate()
    return -1, (out or "") + f"\n(timed out after {timeout:.0f} s)", time.monotonic() - t0
  except BaseException:  # SIGTERM/SIGINT of this script: do not leave the step running
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    raise
  return proc.returncode, out, time.monotonic() - t0


def is_python310(exe: str) -> bool:
  try:
    return subprocess.run([exe, "-c", "import sys; sys.exit(sys.version_info[:2] != (3, 10))"],
                          capture_output=True, timeout=60).returncode == 0
  except (OSError, subprocess.SubprocessError):
    return False


def find_python310(preferred: Optional[str]) -> Optional[str]:
  """Like setup_env.sh's find_python310: $DECQN_PYTHON, python3.10 on PATH, pyenv 3.10.13, any pyenv 3.10.x."""
  candidates = [c for c in (preferred, "python3.10") if c]
  if shutil.which("pyenv"):
    prefix = subprocess.run(["pyenv", "prefix", "3.10.13"], capture_output=True, text=True).stdout.strip()
    if prefix:
      candidates.append(os.path.join(prefix, "bin", "python"))
    versions = subprocess.run(["pyenv", "versions", "--bare"], capture_output=True, text=True).stdout.split()
    for v in versions:
      if v.startswith("3.10."):
        p = subprocess.run(["pyenv", "prefix", v], capture_output=True, text=True).stdout.strip()
        if p:
          candidates.append(os.path.join(p, "bin", "python"))
  for c in candidates:
    exe = shutil.which(c)
    if exe and is_python310(exe):
      return exe
  return None


def host_base_env() -> Dict[str, str]:
  """The host environment without an activated virtualenv (a docker build starts from none)."""
  env = dict(os.environ)
  env.pop("VIRTUAL_ENV", None)
  env.pop("PYTHONHOME", None)
  env.pop("PYTHONPATH", None)
  keep = []
  for entry in env.get("PATH", "").split(os.pathsep):
    if entry and os.path.isfile(os.path.join(entry, "..", "pyvenv.cfg")):
      continue
    keep.append(entry)
  env["PATH"] = os.pathsep.join(keep)
  return env


class Simulator:
  """Maps the image's WORKDIR tree onto a host directory and replays the build steps there."""

  def __init__(self, build: Build, context: str, root: str, report: Report):
    self.build, self.context, self.root, self.report = build, context, root, report
    self.image_root = build.first_workdir or "/app"
    self.python310: Optional[str] = None

  def host_path(self, container_path: str) -> Optional[str]:
    p = os.path.normpath(container_path)
    if p == self.image_root:
      return self.root
    if p.startswith(self.image_root.rstrip("/") + "/"):
      return os.path.join(self.root, os.path.relpath(p, self.image_root))
    return None

  def remap_value(self, value: str) -> str:
    parts = []
    for part in value.split(":"):
      mapped = self.host_path(part) if part.startswith("/") else None
      parts.append(mapped if mapped is not None else part)
    return ":".join(parts)

  def env_for(self, step_env: Dict[str, str]) -> Dict[str, str]:
    env = host_base_env()
    host = dict(env)
    for key, value in step_env.items():
      env[key] = self.remap_value(expand_vars(value, host))
    if "DECQN_PYTHON" in step_env:
      env["DECQN_PYTHON"] = self.python310 or step_env["DECQN_PYTHON"]
    return env

  def resolve_python(self) -> bool:
    wanted = self.build.env.get("DECQN_PYTHON")
    if wanted and os.path.exists(wanted) and is_python310(wanted):
      self.python310 = wanted
      self.report.ok(f"DECQN_PYTHON={wanted} exists on this host and is Python 3.10")
      return True
    found = find_python310(None)
    if found is None:
      self.report.fail("no Python 3.10 on this host (tried $DECQN_PYTHON, python3.10, pyenv 3.10.13 / 3.10.x)")
      return False
    self.python310 = found
    what = f"DECQN_PYTHON={wanted} is not on this host; " if wanted else ""
    self.report.ok(f"{what}using {found} (found as setup_env.sh finds a 3.10)")
    return True

  def copy(self, step: Step) -> bool:
    if "from" in step.flags:
      self.report.fail(f"line {step.line}: COPY --from={step.flags['from']} cannot be simulated outside Docker")
      return False
    dest = step.dest if step.dest.startswith("/") else os.path.join(step.workdir, step.dest)
    host_dest = self.host_path(dest)
    if host_dest is None:
      self.report.fail(f"line {step.line}: COPY destination {dest} is outside WORKDIR {self.image_root}")
      return False
    dest_is_dir = step.dest.endswith("/") or step.dest in (".", "./") or len(step.sources) > 1
    for src in step.sources:
      matches = sorted(glob.glob(os.path.join(self.context, src))) or [os.path.join(self.context, src)]
      for path in matches:
        if os.path.isdir(path):
          shutil.copytree(path, host_dest, ignore=self._ignore, dirs_exist_ok=True, symlinks=True)
        elif os.path.isfile(path):
          target = os.path.join(host_dest, os.path.basename(path)) if dest_is_dir or os.path.isdir(host_dest) \
              else host_dest
          os.makedirs(os.path.dirname(target), exist_ok=True)
          shutil.copy2(path, target)
    return True

  def _ignore(self, directory: str, names: List[str]) -> List[str]:
    skip = [n for n in names if n in SKIP_NAMES or n.endswith(".pyc")]
    if os.path.abspath(directory) == os.path.abspath(self.context):
      skip += [n for n in names if n in SKIP_TOP_LEVEL]
    return skip

  def run(self, step: Step) -> Tuple[int, str, float]:
    cwd = self.host_path(step.workdir) or self.root
    os.makedirs(cwd, exist_ok=True)
    argv = step.argv if step.exec_form else step.shell + step.argv
    return run_group(argv, cwd, self.env_for(step.env), RUN_TIMEOUT)


def check_from(build: Build, report: Report):
  image = build.base_image
  m = re.match(r"^(?:docker\.io/)?(?:library/)?python:(?P<tag>[^@\s]+)", image)
  tag = m.group("tag") if m else ""
  report.check(bool(re.match(r"^3\.10($|[.-])", tag)), f"FROM {image} is a Python 3.10 image (the lock's Python)",
               f"FROM {image or '(none)'} is not a python:3.10 image; requirements/lock.txt is compiled for 3.10")


def check_copy_sources(build: Build, context: str, report: Report) -> bool:
  good = True
  n = 0
  for step in build.steps:
    if step.kind not in ("COPY", "ADD") or "from" in step.flags:
      continue
    if len(step.sources) > 1 and not step.dest.endswith("/"):
      report.fail(f"line {step.line}: COPY with several sources needs a destination ending in '/': {step.dest}")
      good = False
    for src in step.sources:
      n += 1
      full = os.path.normpath(os.path.join(context, src))
      if not (full == context or full.startswith(context + os.sep)):
        report.fail(f"line {step.line}: COPY source {src} is outside the build context")
        good = False
      elif not glob.glob(os.path.join(context, src)):
        report.fail(f"line {step.line}: COPY source {src} does not exist in {context}")
        good = False
  if good:
    report.ok(f"all {n} COPY sources exist in the build context")
  if os.path.exists(os.path.join(context, ".dockerignore")):
    report.warn(".dockerignore exists but is not applied by this simulation")
  return good


def required_paths(build: Build, context: str) -> List[Tuple[str, str]]:
  """(path relative to WORKDIR, why) that the image must contain."""
  req = [("setup.py", "pip install -e ."), ("requirements/lock.txt", "the lock"),
         ("scripts/setup_env.sh", "the install")]
  setup_py = os.path.join(context, "setup.py")
  pkgs = setup_packages(open(setup_py).read()) if os.path.exists(setup_py) else []
  for pkg in pkgs or ["decqn_acme", "launch", "experiments"]:
    req.append((pkg + "/", "a package of setup.py"))
  argv = build.default_argv
  if argv and "/" in argv[0] and not argv[0].startswith("/"):
    req.append((argv[0], "the CMD's entry"))
  elif len(argv) > 1 and argv[0] in ("bash", "sh", "/bin/sh", "/bin/bash") and argv[1].endswith(".sh"):
    req.append((argv[1], "the CMD's entry"))
  req += [("Makefile", "make train / make test"), ("tests/", "make test"), ("pytest.ini", "make test")]
  return req


def check_required(build: Build, sim: Simulator, report: Report) -> bool:
  missing = []
  for rel, why in required_paths(build, sim.context):
    path = os.path.join(sim.root, rel)
    if not (os.path.isdir(path) if rel.endswith("/") else os.path.isfile(path)):
      missing.append(f"{rel} ({why})")
  return report.check(not missing, "the COPY steps bring everything the install and the commands need: " +
                      ", ".join(r for r, _ in required_paths(build, sim.context)),
                      "not copied into WORKDIR: " + ", ".join(missing))


def os_codename() -> str:
  try:
    with open("/etc/os-release") as f:
      for line in f:
        if line.startswith("VERSION_CODENAME="):
          return line.split("=", 1)[1].strip().strip('"')
  except OSError:
    pass
  return ""


def check_apt(build: Build, report: Report):
  pkgs: List[str] = []
  for step in build.steps:
    if step.kind == "RUN":
      pkgs += apt_packages(" ".join(step.argv))
  if not pkgs:
    report.warn("no apt-get install step (software EGL needs libegl1, libegl-mesa0, libgl1-mesa-dri)")
    return
  report.ok(f"apt packages: {' '.join(pkgs)}")
  if not shutil.which("apt-cache"):
    report.warn("apt-cache is not on this host; apt package names not checked")
    return
  if not glob.glob("/var/lib/apt/lists/*_Packages*"):
    report.warn("apt lists are missing on this host (run apt-get update); apt package names not checked")
    return
  codename = os_codename()
  if codename and codename not in build.base_image:
    report.warn(f"this host is Debian/Ubuntu '{codename}', the image is {build.base_image}: names checked against "
                "this host's lists")
  policy = subprocess.run(["apt-cache", "policy"] + pkgs, capture_output=True, text=True).stdout
  candidate: Dict[str, str] = {}
  installed: Dict[str, str] = {}
  name = ""
  for line in policy.splitlines():
    if line and not line.startswith(" ") and line.endswith(":"):
      name = line[:-1]
    elif line.strip().startswith("Candidate:"):
      candidate[name] = line.split(":", 1)[1].strip()
    elif line.strip().startswith("Installed:"):
      installed[name] = line.split(":", 1)[1].strip()
  unknown = [p for p in pkgs if candidate.get(p, "(none)") == "(none)"]
  absent = [p for p in pkgs if installed.get(p, "(none)") == "(none)"]
  note = f"; not installed on this host: {' '.join(absent)}" if absent else "; all installed on this host too"
  report.check(not unknown, f"all {len(pkgs)} apt packages are known to apt ({codename or 'host'}){note}",
               f"apt does not know: {' '.join(unknown)}")
  out = subprocess.run(["apt-cache", "depends", "--recurse", "--no-recommends", "--no-suggests", "--no-conflicts",
                        "--no-breaks", "--no-replaces", "--no-enhances"] + [p for p in pkgs if p not in unknown],
                       capture_output=True, text=True).stdout
  closure = {line.strip() for line in out.splitlines() if line and not line.startswith(" ")}
  lacking = [p for p in EGL_PACKAGES if p not in closure]
  report.check(not lacking, "software EGL stack installed with --no-install-recommends: " + ", ".join(EGL_PACKAGES),
               "the apt step does not install (even as dependencies): " + ", ".join(lacking))


LOCK_CHECK = r"""
import importlib.metadata as md, re, sys
norm = lambda n: re.sub(r"[-_.]+", "-", n).lower()
have = {norm(d.metadata["Name"]): d.version for d in md.distributions()}
bad = []
n = 0
for line in open(sys.argv[1]):
    m = re.match(r"^([A-Za-z0-9_.\-]+)(\[[^\]]*\])?==([^\s;]+)", line.strip())
    if m:
        n += 1
        got = have.get(norm(m.group(1)))
        if got != m.group(3):
            bad.append(f"{m.group(1)}=={m.group(3)} (installed: {got})")
import decqn_acme, launch, experiments, acme, reverb, launchpad
print(n, decqn_acme.__file__)
print("\n".join(bad))
sys.exit(1 if bad else 0)
"""

EGL_CHECK = r"""
import os
from dm_control import suite
from dm_control import _render
env = suite.load("cartpole", "swingup", task_kwargs={"random": 0})
env.reset()
frame = env.physics.render(64, 64)
assert frame.shape == (64, 64, 3), frame.shape
assert frame.std() > 0, "blank frame"
renderer = "?"
try:
    from OpenGL import GL
    with env.physics.contexts.gl.make_current() as ctx:
        renderer = ctx.call(lambda: GL.glGetString(GL.GL_RENDERER).decode())
except Exception as e:
    renderer = f"? ({type(e).__name__})"
print(f"backend={_render.BACKEND} MUJOCO_GL={os.environ.get('MUJOCO_GL')} frame={frame.shape} {frame.dtype} "
      f"mean={frame.mean():.1f} renderer={renderer}")
"""


def simulate(build: Build, context: str, root: str, report: Report) -> None:
  sim = Simulator(build, context, root, report)
  t0 = time.monotonic()
  copied = all(sim.copy(step) for step in build.steps if step.kind in ("COPY", "ADD"))
  if copied:
    report.ok(f"COPY steps performed into {root} (standing for WORKDIR {sim.image_root}; "
              f"{', '.join(sorted(SKIP_NAMES | SKIP_TOP_LEVEL))} skipped) in {time.monotonic() - t0:.1f} s")
  if not check_required(build, sim, report) or not copied:
    return
  if not sim.resolve_python():
    return

  py = os.path.join(root, ".venv", "bin", "python")
  reused = os.path.exists(py)
  built = True
  for step in build.steps:
    if step.kind != "RUN":
      continue
    text = " ".join(step.argv)
    if APT_RE.search(text):
      report.ok(f"line {step.line}: apt step not run here (host libraries stand in): {text[:60]}...")
      continue
    rc, out, secs = sim.run(step)
    built &= report.check(rc == 0, f"line {step.line}: RUN {text} exited 0 in {secs:.0f} s",
                          f"line {step.line}: RUN {text} exited {rc} after {secs:.0f} s", out)
  if not built:
    return

  what = "reused (--workdir) and re-checked" if reused else "made a fresh"
  if not report.check(os.path.exists(py), f"the build {what} {py}", f"the build made no {py}"):
    return
  env = sim.env_for(build.env)
  lock = os.path.join(root, "requirements", "lock.txt")
  # cwd "/" so that decqn_acme is imported through the editable install, not from the current directory
  rc, out, secs = run_group([py, "-c", LOCK_CHECK, lock], "/", env, 600)
  lines = out.strip().splitlines()
  counted = next((l.split() for l in lines if re.match(r"^\d+ /", l)), None)
  in_copy = bool(counted) and os.path.realpath(counted[1]).startswith(os.path.realpath(root) + os.sep)
  report.check(rc == 0 and in_copy, f"the fresh .venv holds the lock's {counted[0] if counted else '?'} pinned "
               f"versions and imports decqn_acme from the copy ({secs:.0f} s)",
               "the fresh .venv does not match the lock or does not import the copied packages", out)

  argv = build.default_argv
  if argv:
    entry = os.path.join(root, argv[0]) if "/" in argv[0] and not argv[0].startswith("/") else None
    if entry is not None:
      report.check(os.access(entry, os.X_OK), f"CMD entry {argv[0]} is executable (exec form runs it directly)",
                   f"CMD entry {argv[0]} is not executable (chmod +x; COPY keeps the mode)")
    smoke = argv + ["--dry_run"]
    rc, out, secs = run_group(smoke, sim.host_path(build.workdir) or root, env, 600)
    report.check(rc == 0, f"CMD smoke `{' '.join(smoke)}` exited 0 in {secs:.0f} s (nothing trained)",
                 f"CMD smoke `{' '.join(smoke)}` exited {rc}", out)
    for vol in build.volumes:
      hv = sim.host_path(vol)
      if hv is not None:
        report.check(hv in out, f"the default command writes under VOLUME {vol}",
                     f"the default command's output never mentions VOLUME {vol} ({hv})", out)
  else:
    report.fail("the Dockerfile has no CMD/ENTRYPOINT")
  if shutil.which("make") and os.path.exists(os.path.join(root, "Makefile")):
    bad = [t for t in ("train", "test") if run_group(["make", "-n", t], root, env, 60)[0] != 0]
    report.check(not bad, "alternative commands resolve: make train, make test (make -n)",
                 f"make -n fails for: {' '.join(bad)}")

  egl_env = dict(env, MUJOCO_GL="egl", PYOPENGL_PLATFORM="egl")
  if build.env.get("MUJOCO_GL") != "egl":
    report.fail(f"the Dockerfile sets MUJOCO_GL={build.env.get('MUJOCO_GL')!r}, not egl")
  rc, out, secs = run_group([py, "-c", EGL_CHECK], root, egl_env, 300)
  summary = next((l for l in out.splitlines() if l.startswith("backend=")), "")
  report.check(rc == 0, f"EGL rendering in the fresh .venv: dm_control cartpole/swingup {summary} ({secs:.0f} s)",
               f"EGL rendering failed in the fresh .venv (MUJOCO_GL=egl, rc={rc})", out)


def main(argv: Optional[Sequence[str]] = None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.split("\n")[0], epilog=__doc__.split("\n\n", 1)[1],
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("--dockerfile", default=os.path.join(REPO_ROOT, "Dockerfile"))
  parser.add_argument("--context", default=None, help="build context (default: the Dockerfile's directory)")
  parser.add_argument("--workdir", default=None, help="host directory standing for the image's WORKDIR (kept)")
  parser.add_argument("--keep", action="store_true", help="keep the temp directory")
  parser.add_argument("--static", action="store_true", help="only FROM/COPY/apt checks; install nothing")
  args = parser.parse_args(argv)
  if not os.path.isfile(args.dockerfile):
    print(f"error: no Dockerfile at {args.dockerfile}", file=sys.stderr)
    return 2
  context = os.path.abspath(args.context or os.path.dirname(os.path.abspath(args.dockerfile)))
  if not os.path.isdir(context):
    print(f"error: build context {context} is not a directory", file=sys.stderr)
    return 2

  def on_term(signum, frame):
    raise SystemExit(128 + signum)  # runs the cleanup below (temp dir, running step)

  signal.signal(signal.SIGTERM, on_term)
  t_start = time.monotonic()
  report = Report()
  with open(args.dockerfile) as f:
    instructions = parse_dockerfile(f.read())
  build = summarize(instructions)
  counts: Dict[str, int] = {}
  for ins in instructions:
    counts[ins.name] = counts.get(ins.name, 0) + 1
  report.check(not build.problems, f"parsed {args.dockerfile}: " + ", ".join(f"{v} {k}" for k, v in counts.items()),
               "Dockerfile parse problems: " + "; ".join(build.problems))
  check_from(build, report)
  sources_ok = check_copy_sources(build, context, report)
  check_apt(build, report)

  if not args.static:
    if not sources_ok:
      report.fail("build simulation skipped: COPY sources are missing")
    else:
      if args.workdir:
        root = os.path.abspath(args.workdir)
        os.makedirs(root, exist_ok=True)
      else:
        root = tempfile.mkdtemp(prefix="decqn-dockerfile-")
      try:
        simulate(build, context, root, report)
      finally:
        if args.workdir or args.keep:
          print(f"[info] kept {root}", flush=True)
        else:
          shutil.rmtree(root, ignore_errors=True)

  verdict = "all checks passed" if not report.failed else f"{report.failed} check(s) FAILED"
  print(f"{verdict} in {time.monotonic() - t_start:.0f} s", flush=True)
  return 1 if report.failed else 0


if __name__ == "__main__":
  sys.exit(main())
