# decqn-acme on Python 3.10 with the locked stack (requirements/lock.txt, installed by scripts/setup_env.sh) and
# software EGL rendering (Mesa llvmpipe: MUJOCO_GL=egl renders on CPU, no GPU or display needed).
#
#   docker build -t decqn-acme .
#   docker run --rm -v "$PWD/runs:/app/runs" decqn-acme
#       default command: reproduces the matrix-games figure (scripts/docker_reproduce.sh matrix_games) into the
#       mounted volume: runs in runs/sweeps/matrix_games/, plots and tables in runs/results/matrix_games/
#   docker run --rm -v "$PWD/runs:/app/runs" decqn-acme scripts/docker_reproduce.sh state_benchmark --tasks=dmc:walker_walk --seeds=3
#       another figure; flags go to decqn-sweep (--seeds, --steps_scale, --max_parallel, --tasks, --variants, ...)
#   docker run --rm -v "$PWD/runs:/app/runs" decqn-acme make train   # DecQN on dmc:walker_walk into runs/walker_walk
#   docker run --rm decqn-acme make test                              # the test suite
#
# No Docker engine runs on the development machines: `python3 scripts/check_dockerfile.py` (run by the test suite,
# tests/test_dockerfile.py) performs this file's COPY and RUN steps outside Docker (same lock, same commands) and
# smoke-tests the default command and EGL rendering.
FROM python:3.10-slim-bookworm

# libgl1-mesa-dri holds Mesa's software rasteriser (swrast/llvmpipe), libegl-mesa0 the EGL vendor library using it.
RUN apt-get update && apt-get install -y --no-install-recommends \
      build-essential git make \
      libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libgles2 libosmesa6 libglfw3 ffmpeg \
    && rm -rf /var/lib/apt/lists/*

ENV MUJOCO_GL=egl PYOPENGL_PLATFORM=egl DECQN_PYTHON=/usr/local/bin/python3.10
WORKDIR /app
COPY requirements/ requirements/
COPY setup.py Makefile ./
COPY scripts/ scripts/
COPY decqn_acme/ decqn_acme/
COPY launch/ launch/
COPY benchmarks/ benchmarks/
COPY experiments/ experiments/
COPY tests/ tests/
COPY pytest.ini ./
RUN bash scripts/setup_env.sh

VOLUME ["/app/runs"]
CMD ["scripts/docker_reproduce.sh", "matrix_games"]
