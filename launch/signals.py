"""Ctrl-C and SIGTERM as KeyboardInterrupt, for the commands that stop cleanly on it (single-process training,
the sweep runner), even when started with SIGINT ignored, as shells do for background jobs (`cmd &`, nohup)."""
import signal


def _raise_keyboard_interrupt(signum, frame) -> None:
  del signum, frame
  raise KeyboardInterrupt


def stop_on_signals() -> None:
  signal.signal(signal.SIGINT, signal.default_int_handler)
  signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
