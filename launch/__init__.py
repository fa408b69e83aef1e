"""The command-line programs (decqn-train, decqn-video, decqn-bench).

Imported before anything else of a command: silences the 3-line "Gym has been unmaintained" banner that gym
0.23 prints to stderr on import (dm-acme imports gym; this project uses gymnasium). The banner comes from the
`gym_notices` package's table, not from `warnings`, so emptying that table removes exactly it and nothing else.
"""
try:
  from gym_notices import notices as _gym_notices
  _gym_notices.notices.clear()
except ImportError:  # gym without its notices package prints nothing
  pass
