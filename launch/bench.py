"""`python -m launch.bench` (documented): the benchmark now lives in benchmarks/bench.py."""
from benchmarks.bench import run

if __name__ == "__main__":
  run()
