"""The command-line programs (decqn-train, decqn-video, decqn-bench).

Imported before anything else of a command: silences the 3-line "Gym has been unmaintained" banner that gym
0.23 prints to stderr on import (dm-acme imports gym; this project uses gymnasium). The banner comes from the
`gym_notices` package's table, not from `warnings`, so emptying that table removes exactly it and nothing else.
"""
import os as _os

# numpy's OpenBLAS: one thread. The actor's batch-1 matmuls are microseconds of work; OpenBLAS worker threads would
# wake for each one and spin on the 2 cores the jit'd SGD step needs. Set before numpy is first imported; a value
# the user set wins.
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

try:
  from gym_notices import notices as _gym_notices
  _gym_notices.notices.clear()
except ImportError:  # gym without its notices package prints nothing
  pass

# Pick the JAX platform before anything imports JAX (one line instead of JAX's CUDA-init warnings; see there).
from decqn_acme import accelerator as _accelerator  # pylint: disable=wrong-import-position

_notice = _accelerator.choose_platform()
if _notice:
  import sys as _sys  # pylint: disable=wrong-import-position
  print(_notice, file=_sys.stderr, flush=True)
