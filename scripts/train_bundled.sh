#!/usr/bin/env bash
# Reproduces lvs6d/model/weights/ (the trained `tiny` model `lvs6d predict` uses by default) from
# scratch, in three parts that each resume when rerun (the renders, the pool and the training runs
# pick up where they stopped):
#   1. the detector (PART=detector): the data, its shape VAE, the detector (about 2 hours on 2 CPU
#      cores);
#   2. the box classifier (PART=classifier): its own renders of new procedural instances (catalogue
#      seed 1, 32 seen instances per category instead of the detector data's 6, so that it names
#      unseen instances better), then train-classifier (about 45 minutes);
#   3. the shape completion (PART=shape): a pool of new procedural instances (the same catalogue
#      seed) and the triplane VAE trained on them, half of its items single simulated views, whose
#      encoder completes each detection's block-matched points (about 50 minutes).
# Then it packs them (scripts/pack_bundled.py) and measures them on a fresh test split
# (benchmarks/train_tiny.py). The times are lvs6d/model/weights/MODEL_CARD.md's. The
# prediction threshold 0.05 (on objectness x category probability) was chosen on the development
# split (docs/model.md, "The bundled model"); the mesh iso-level is the one train-vae chooses.
#
#   bash scripts/train_bundled.sh                    work in /tmp/lvs6d-bundled
#   WORK=/data/run DET_STEPS=6000 bash scripts/train_bundled.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
WORK=${WORK:-/tmp/lvs6d-bundled}
TRAIN_SCENES=${TRAIN_SCENES:-800}     # x 4 pairs at 480 x 300
VAE_STEPS=${VAE_STEPS:-4000}
DET_STEPS=${DET_STEPS:-3200}
DEV_SEED=${DEV_SEED:-1}               # the development test split (model choices were made on it)
SHAPE_POOL=${SHAPE_POOL:-40}          # new instances per category for the shape-completion VAE
SHAPE_STEPS=${SHAPE_STEPS:-2800}
CLS_SCENES=${CLS_SCENES:-500}         # x 4 pairs at 480 x 300 of catalogue seed 1 for the classifier
PART=${PART:-all}                     # all | detector | classifier | shape
lv() { "$PY" -m lvs6d "$@"; }
resume() { [ -f "$1/checkpoint.pt" ] && echo --resume || true; }

lv render --scenes 10 --split test --resolution 960x600 --frames-per-scene 4 --renderer pyrender \
   --shapes --out "$WORK/dev" --seed "$DEV_SEED" --quiet
lv split "$WORK/dev" --quiet   # Easy / Medium / Hard subsets for the report (instance splits unchanged)

if [ "$PART" = all ] || [ "$PART" = detector ]; then
lv render --scenes "$TRAIN_SCENES" --split train --resolution 480x300 --frames-per-scene 4 --renderer pyrender \
   --shapes --out "$WORK/data" --workers 2 --seed 0 --quiet
[ -f "$WORK/vae/vae_report.json" ] || \
  lv train-vae "$WORK/data" --out "$WORK/vae" --preset tiny --steps "$VAE_STEPS" --threads 1 \
     --unseen-shapes "$WORK/dev" --quiet $(resume "$WORK/vae")
lv train "$WORK/data" --vae "$WORK/vae/checkpoint.pt" --out "$WORK/det" --preset tiny --steps "$DET_STEPS" \
   --threads 1 --quiet $(resume "$WORK/det")
"$PY" scripts/pack_bundled.py --detector "$WORK/det/checkpoint.pt" \
   --info "data=$TRAIN_SCENES scenes x 4 pairs, 480 x 300, seed 0" --info "vae_steps=$VAE_STEPS" \
   --info "detector_steps=$DET_STEPS" --set score_threshold=0.05
fi
if [ "$PART" = all ] || [ "$PART" = classifier ]; then
# new instances (catalogue seed 1, 40 per category, 32 of them seen) in scenes of the default
# config; the test split (the 8 unseen ones) is only for the accuracy train-classifier prints
cls=(--resolution 480x300 --frames-per-scene 4 --renderer pyrender --workers 2 --quiet
     --set objects.catalogue_seed=1 --set objects.instances_per_category=40)
lv render --scenes "$CLS_SCENES" --split train --out "$WORK/cls_data" --seed 7 "${cls[@]}"
lv render --scenes 25 --split test --out "$WORK/cls_data" --seed 7 "${cls[@]}"
[ -f "$WORK/cls/checkpoint.pt" ] || lv train-classifier "$WORK/cls_data" --out "$WORK/cls" --copies 5 --threads 2 --quiet
"$PY" scripts/pack_bundled.py --classifier "$WORK/cls/checkpoint.pt" \
   --info "classifier_data=$CLS_SCENES scenes x 4 pairs, 480 x 300, seed 7, catalogue seed 1 (40 per category)" \
   --info "classifier_epochs=30" --info "classifier=crop, block 10, 5 boxes per object, box corrections"
fi
if [ "$PART" = all ] || [ "$PART" = shape ]; then
lv shape-pool "$WORK/pool" --instances-per-category "$SHAPE_POOL" --workers 2 --quiet
[ -f "$WORK/shape/vae_report.json" ] || \
  lv train-vae "$WORK/pool" --out "$WORK/shape" --preset tiny --steps "$SHAPE_STEPS" --threads 2 \
     --set vae.architecture=triplane --set vae.kl_weight=1e-4 --set vae.near_weight=1.0 \
     --set vae.partial_fraction=0.5 --set train_vae.num_workers=1 --unseen-shapes "$WORK/dev" --quiet \
     $(resume "$WORK/shape")
"$PY" scripts/pack_bundled.py --shape "$WORK/shape/checkpoint.pt" \
   --info "shape=triplane VAE, $SHAPE_STEPS steps on $SHAPE_POOL new instances per category (catalogue seed 1)"
fi
"$PY" benchmarks/train_tiny.py --bundled --test-dataset "$WORK/dev" --work "$WORK/measure" --threads 2 \
   --out "$WORK/bundled_dev.json"
