# decqn-acme on Python 3.10 with the locked stack and software EGL rendering (MUJOCO_GL=egl works on CPU).
#   docker build -t decqn-acme .
#   docker run --rm -v "$PWD/runs:/app/runs" decqn-acme            # trains DecQN on dmc:walker_walk
#   docker run --rm -v "$PWD/runs:/app/runs" decqn-acme make test  # the test suite
# (No Docker engine runs on the development machines; scripts/setup_env.sh runs the same install steps.)
FROM python:3.10-slim-bookworm

RUN apt-get update && apt-get install -y --no-install-recommends \
      build-essential git make libegl1 libgl1 libgles2 libosmesa6 libglfw3 ffmpeg \
    && rm -rf /var/lib/apt/lists/*

ENV MUJOCO_GL=egl PYOPENGL_PLATFORM=egl DECQN_PYTHON=/usr/local/bin/python3.10
WORKDIR /app
COPY requirements/ requirements/
COPY setup.py Makefile ./
COPY scripts/ scripts/
COPY decqn_acme/ decqn_acme/
COPY launch/ launch/
COPY experiments/ experiments/
COPY tests/ tests/
COPY pytest.ini ./
RUN bash scripts/setup_env.sh

CMD ["make", "train"]
