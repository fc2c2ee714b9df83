#!/usr/bin/env bash
# Install lvs6d into .venv and run the main job on the embedded defaults.
#
#   bash scripts/setup.sh [OUT]        (OUT defaults to out/demo)
#
# 1. Debian packages: libosmesa6 (headless OpenGL; Mesa's EGL also works) and libusb-1.0-0
#    (open3d loads it), installed with apt-get when missing and we are root or have sudo.
# 2. .venv with exactly the versions CI passed with (constraints.txt, the lock file): torch
#    2.13.0 (the CPU build) first, so the extras' torch>=2.4 resolves to it, then lvs6d with its
#    test extra, then PyOpenGL 3.1.10 over pyrender 0.1.45's 3.1.0 pin (one pip command with
#    both backtracks to an ancient pyrender). See scripts/common.sh.
# 3. lvs6d render on the defaults (raster backend), then one small Cycles pair; lvs6d validate
#    on both.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/demo}
source scripts/common.sh

install_system_packages
install_lvs6d .venv "$LOCK_FILE"

# The main job on the embedded defaults (2 scenes x 4 pairs, 1920 x 1200) with the raster
# backend: with bpy installed (the test extra has it) "auto" would pick Cycles, which at the
# default 64 samples takes about 4 minutes per pair on 2 cores.
.venv/bin/lvs6d render --out "$out" --scenes 2 --renderer pyrender
.venv/bin/lvs6d validate "$out"
# One photoreal Cycles pair on the same defaults, smaller and with fewer samples (~30 s).
.venv/bin/lvs6d render --out "${out}_cycles" --scenes 1 --frames-per-scene 1 --renderer blender \
  --resolution 960x600 --set render.blender.samples=16
.venv/bin/lvs6d validate "${out}_cycles"
