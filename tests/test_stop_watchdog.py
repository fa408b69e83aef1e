"""The learner's stop watchdog: a process whose main thread cannot reach its stop path still saves and ends."""
import os
import signal
import subprocess
import sys
import textwrap
import time

_CHILD = textwrap.dedent("""
    import pathlib, signal, sys, time
    from launch.nodes import _StopWatchdog
    marker = pathlib.Path(sys.argv[1])
    # The main thread is stuck: the Python-level SIGTERM handler never gets to run the normal stop path.
    signal.signal(signal.SIGTERM, lambda *_: time.sleep(60))
    _StopWatchdog(lambda: marker.write_text("saved"), grace=1.0, exit_grace=0.5)
    print("ready", flush=True)
    time.sleep(60)
    """)


def test_watchdog_saves_and_exits_when_the_main_thread_is_stuck(tmp_path):
  marker = tmp_path / "saved"
  child = subprocess.Popen([sys.executable, "-c", _CHILD, str(marker)], stdout=subprocess.PIPE, text=True,
                           cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
  try:
    assert child.stdout.readline().strip() == "ready"
    start = time.time()
    child.send_signal(signal.SIGTERM)
    code = child.wait(timeout=20)
    assert code == 0
    assert time.time() - start < 5, "the watchdog did not end the process inside Launchpad's notice"
    assert marker.read_text() == "saved"
  finally:
    if child.poll() is None:
      child.kill()


def test_watchdog_leaves_a_finished_stop_path_alone(tmp_path):
  marker = tmp_path / "saved"
  script = _CHILD.replace("lambda *_: time.sleep(60)", "lambda *_: (watchdog.done.set(), sys.exit(0))").replace(
      "_StopWatchdog(", "watchdog = _StopWatchdog(")
  child = subprocess.Popen([sys.executable, "-c", script, str(marker)], stdout=subprocess.PIPE, text=True,
                           cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
  try:
    assert child.stdout.readline().strip() == "ready"
    child.send_signal(signal.SIGTERM)
    assert child.wait(timeout=20) == 0
    assert not marker.exists(), "the watchdog saved although the main thread's stop path had finished"
  finally:
    if child.poll() is None:
      child.kill()
