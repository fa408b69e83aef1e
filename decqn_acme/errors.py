"""The one error type for bad user input: its message is a single line saying what is wrong and what is allowed."""


class ConfigError(ValueError):
  """A configuration a run cannot start with; launch/ prints it and exits with code 2 before starting anything."""
