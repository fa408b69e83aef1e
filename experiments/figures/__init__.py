"""One module per paper figure; each defines `FIGURE = spec.Figure(...)`.

`names()` lists the figures (every module here not starting with '_'); `load(name_or_path)` accepts a figure name
('matrix_games'), a module path ('experiments/figures/matrix_games.py'), the short form the README uses
('experiments/matrix_games'), or the path of any other Python file defining FIGURE.
"""
import importlib
import importlib.util
import os
import pkgutil
from typing import List

from experiments.spec import Figure

_HERE = os.path.dirname(os.path.abspath(__file__))


class UnknownFigure(ValueError):
  pass


def names() -> List[str]:
  return sorted(m.name for m in pkgutil.iter_modules([_HERE]) if not m.name.startswith("_"))


def _from_file(path: str) -> Figure:
  spec = importlib.util.spec_from_file_location(f"_figure_{os.path.basename(path)[:-3]}", path)
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  if not isinstance(getattr(module, "FIGURE", None), Figure):
    raise UnknownFigure(f"{path} defines no FIGURE = experiments.spec.Figure(...)")
  return module.FIGURE


def load(name_or_path: str) -> Figure:
  """The Figure for a name or path; UnknownFigure (one line listing the figures) otherwise."""
  candidate = name_or_path.rstrip("/")
  base = os.path.basename(candidate)
  if base.endswith(".py"):
    base = base[:-3]
  if base in names():
    return importlib.import_module(f"{__name__}.{base}").FIGURE
  if candidate.endswith(".py") and os.path.isfile(candidate):
    return _from_file(candidate)
  raise UnknownFigure(f"unknown figure {name_or_path!r}; figures: {', '.join(names())}")


def all_figures() -> List[Figure]:
  return [load(name) for name in names()]
