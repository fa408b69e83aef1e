"""`python -m launch.bench_distributed` (documented): the benchmark now lives in benchmarks/bench_distributed.py."""
from benchmarks.bench_distributed import run

if __name__ == "__main__":
  run()
