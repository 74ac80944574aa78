# The simulated cell's image: every process of the cell, the runtime and the sim extra (no PyTorch, no test
# tools, no training code); a real cell's service image is Dockerfile.service. Every dependency is a wheel and the base image has no compiler, so none is left
# behind; pip keeps no cache.
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /app
COPY pyproject.toml README.md ./
COPY service ./service
COPY gateway ./gateway
COPY simulator ./simulator
# pybullet_data ships 140 MB of robots and scenes, and the cell loads the iiwa only: the rest goes in the same
# layer (a later one would hide the files, not drop them).
RUN pip install '.[sim]' && rm -rf /root/.cache && \
    d=$(python -c "import pybullet_data; print(pybullet_data.getDataPath())") && \
    find "$d" -mindepth 1 -maxdepth 1 ! -name kuka_iiwa ! -name "__init__.py" ! -name "__pycache__" -exec rm -rf {} +
# Compile the numba kernels (distances, peak bounds, the arm's kinematics and IK) into their cache now,
# not at the cell's first start.
RUN cd / && python -c "import service.core.bernstein, service.core.ik"
ENTRYPOINT ["spader"]
