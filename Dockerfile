# One image for every process of the system: router, service, robot, streamer, demo.
FROM python:3.11-slim
ENV PYTHONUNBUFFERED=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MUJOCO_GL=egl
RUN apt-get update && apt-get install -y --no-install-recommends libegl1 libgl1 && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY primitives primitives
COPY service service
COPY models models
COPY clients clients
RUN pip install --no-cache-dir .
ENTRYPOINT ["primitives"]
