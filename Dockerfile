# The image of the Kubernetes profile (workflow/profiles/kubernetes): the project installed as
# `make install` does, with the cluster extra (a pod runs Snakemake and its S3 storage plugin).
#   docker build -t your-registry/yodo:latest .
# A pod's working directory is Snakemake's copy of the tracked sources; `yodo` and its Hydra
# configs come from /opt/yodo here.
FROM python:3.11-slim-bookworm

# libusb-1.0-0 as in the Makefile. The dev machines have the rest and python:slim does not:
# Open3D links libGL, libEGL and libX11 at import, OpenCV (ManiSkill's) libGL and GLib.
RUN apt-get update \
    && apt-get install -y --no-install-recommends libusb-1.0-0 libgl1 libegl1 libx11-6 libglib2.0-0 libgomp1 \
    && rm -rf /var/lib/apt/lists/*

ENV VIRTUAL_ENV=/opt/venv
ENV PATH=/opt/venv/bin:$PATH
RUN python -m venv $VIRTUAL_ENV && pip install --no-cache-dir --upgrade pip

# torch first, the CPU wheel: a bare `torch` from PyPI is a CUDA build. For GPU training
# (`profile: paper`) build with one of PyTorch's CUDA indexes:
#   --build-arg TORCH_INDEX=https://download.pytorch.org/whl/cu<version>
ARG TORCH_INDEX=https://download.pytorch.org/whl/cpu
RUN pip install --no-cache-dir torch==2.13.0 --index-url $TORCH_INDEX

WORKDIR /opt/yodo
COPY . .
RUN pip install --no-cache-dir -e '.[cluster]'
