#!/usr/bin/env bash
# A separate environment with LeRobot, to load contactplan's LeRobot datasets with
# LeRobot's own LeRobotDataset (benchmarks/lerobot_load.py, tests/test_datagen_end_to_end.py).
#
# Why not `pip install lerobot` into the project's venv: lerobot pulls torch, and on
# Python >= 3.12 pip would fetch a CUDA build of several GB. On this machine pip finds
# torch wheels for Python 3.11 on disk. lerobot 0.4.4 (the newest release for Python 3.11)
# pins torch < 2.11, torchvision < 0.26 and torchcodec < 0.11, which would again mean a
# CUDA download, so it is installed without its pins:
#   * torch 2.13.0 (the CPU wheel on disk) does not work: the only torchvision for it
#     (0.28.0, PyPI) is a CUDA build that needs libtorch_cuda ("operator torchvision::nms
#     does not exist"), and LeRobot imports torchvision;
#   * torch 2.14.1 + torchvision 0.29.1 (CUDA builds, both on disk; 5.5 GB installed, run
#     on the CPU) import and work; torchvision 0.29 has no VideoReader any more, so videos
#     are decoded by torchcodec 0.16.0 (PyPI), which needs FFmpeg's libraries (Debian's ffmpeg).
# Usage: bash benchmarks/lerobot_env.sh [VENV]   (default /work/venvs/lerobot311)
set -euo pipefail
VENV="${1:-/work/venvs/lerobot311}"
PY311="${PY311:-$HOME/.pyenv/versions/3.11.7/bin/python}"
command -v ffmpeg >/dev/null || { apt-get update -qq && apt-get install -y -qq ffmpeg; }
[ -x "$VENV/bin/python" ] || "$PY311" -m venv "$VENV"
"$VENV/bin/pip" install -q torch==2.14.1 torchvision==0.29.1
"$VENV/bin/pip" install -q --no-deps lerobot==0.4.4 torchcodec==0.16.0
"$VENV/bin/pip" install -q "datasets>=4,<5" "huggingface-hub>=0.34.2,<0.36" "av>=15,<16" jsonlines \
  "packaging>=24.2,<26" "deepdiff>=7,<9" "imageio[ffmpeg]>=2.34,<3" "termcolor>=2.4,<4" draccus==0.10.0 \
  "einops>=0.8,<0.9" "accelerate>=1.10,<2" pandas pyarrow
HF_HUB_OFFLINE=1 "$VENV/bin/python" -c "from lerobot.datasets.lerobot_dataset import LeRobotDataset; import lerobot, torch; print('lerobot', lerobot.__version__, 'torch', torch.__version__)"
