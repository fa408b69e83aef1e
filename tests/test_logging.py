"""decqn_acme/logging.py: every row reaches the CSV; a throttled TensorBoard destination drops rows in between."""
import csv
import glob

from tensorboard.backend.event_processing import event_accumulator

from decqn_acme.logging import make_logger


def _tensorboard_steps(directory):
  steps = []
  for path in glob.glob(str(directory / "events.*")):
    accumulator = event_accumulator.EventAccumulator(path, size_guidance={event_accumulator.TENSORS: 0})
    accumulator.Reload()
    for tag in accumulator.Tags()["tensors"]:
      if tag.lower().endswith("episodereturn"):  # TFSummaryLogger CamelCases the keys
        steps += [event.step for event in accumulator.Tensors(tag)]
  return sorted(steps)


def _write_rows(logger, n):
  for i in range(n):
    logger.write({"actor_steps": i + 1, "episode_return": float(i)})
  logger.close()


def test_every_row_in_csv_and_tensorboard_unthrottled(tmp_path):
  _write_rows(make_logger(str(tmp_path), "evaluator", "actor_steps"), 20)
  with open(tmp_path / "logs" / "evaluator" / "logs.csv") as f:
    assert [int(r["actor_steps"]) for r in csv.DictReader(f)] == list(range(1, 21))
  assert _tensorboard_steps(tmp_path / "tensorboard" / "evaluator") == list(range(1, 21))


def test_throttled_tensorboard_keeps_every_csv_row(tmp_path):
  _write_rows(make_logger(str(tmp_path), "actor", "actor_steps", tensorboard_every_seconds=60.0), 200)
  with open(tmp_path / "logs" / "actor" / "logs.csv") as f:
    assert len(list(csv.DictReader(f))) == 200
  assert _tensorboard_steps(tmp_path / "tensorboard" / "actor") == [1]  # the first row, then nothing for 60 s
