"""decqn-train: flags -> config -> validate (one clear error line, exit 2) -> launch by --launch."""
import sys

from absl import app, flags

from launch import flags as run_flags  # defines the flags
from launch import common
from launch import signals
from decqn_acme.errors import ConfigError


def _parse(argv):
  try:
    return flags.FLAGS(argv)
  except flags.Error as error:
    print(f"decqn-train: error: {error}", file=sys.stderr)
    sys.exit(2)


def main(argv) -> None:
  if len(argv) > 1:
    print(f"decqn-train: error: unexpected arguments {argv[1:]}; all options are --flags (see --helpfull)",
          file=sys.stderr)
    sys.exit(2)
  try:
    config, options = run_flags.from_flags()
    spec = common.validate(config, options)
    # Workdir checks (writable, not in use, same settings, a readable checkpoint) before anything is written;
    # the lock is held by this process until it exits (Launchpad's child processes do not inherit it).
    lock, checkpoint = common.start_run(config, options, spec)  # pylint: disable=unused-variable
  except ConfigError as error:
    print(f"decqn-train: error: {error}", file=sys.stderr)
    sys.exit(2)
  print(f"[decqn] {config.env}: obs {tuple(spec.observations.shape)}, {spec.actions.shape[0]} action dims x "
        f"{config.num_bins} bins; launch={options.launch}; config in {options.workdir}/config.json", flush=True)
  if options.launch == "single":
    signals.stop_on_signals()  # Ctrl-C / SIGTERM: checkpoint, exit 130
    from launch import single  # pylint: disable=g-import-not-at-top
    sys.exit(single.run(config, options, checkpoint))
  from launch import program  # pylint: disable=g-import-not-at-top
  sys.exit(program.launch(config, options, spec))


def run() -> None:
  app.run(main, flags_parser=_parse)


if __name__ == "__main__":
  run()
