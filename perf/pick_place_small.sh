#!/usr/bin/env bash
# The full pick-and-place pipeline (issue #16) on the small budget: 30 scripted pick demos and 30
# insertion demos on the chosen embodiment (default: the arm), each converted to the EE frame and
# trained with the benchmark's small recipe (G-CompACT, dim 128, 1000 steps, batch 8, 64x64 wrist
# images), then `lerobot-equicontact pick-place` on flat_in_dist and tilted_30, 20 episodes each, with
# ground-truth frames and with Diff-EDF frames (a platform model: train-edf's default 100 scenes x 3000
# steps, as the benchmark's; a peg model: train-edf --object peg, 40 scenes x 3000 steps).
# Stages whose outputs exist are skipped (rerun to resume). Usage: perf/pick_place_small.sh WORK_DIR [arm|floating]
set -e
: "${1:?usage: perf/pick_place_small.sh WORK_DIR [arm|floating]}"
EMB="${2:-arm}"
mkdir -p "$1"
export HF_HUB_OFFLINE=1 MUJOCO_GL=egl OMP_NUM_THREADS=1
V="$(cd "$(dirname "$0")/.." && pwd)/.venv/bin"
cd "$1"
RECIPE="--policy.device=cpu --policy.push_to_hub=false --policy.pretrained_backbone_weights=null --policy.text_encoder=null --policy.reference_noise=false --policy.dim_model=128 --policy.dim_feedforward=512 --policy.n_encoder_layers=2 --policy.n_decoder_layers=1 --policy.n_vae_encoder_layers=2 --policy.chunk_size=30 --policy.optimizer_lr=0.0003 --policy.optimizer_lr_backbone=3e-05 --policy.n_action_steps=1 --policy.temporal_ensemble_coeff=0.01 --steps=1000 --batch_size=8 --num_workers=0 --save_freq=1000 --log_freq=100 --seed=0 --wandb.enable=false"
date
[ -d data/pick_ee ] || { $V/lerobot-equicontact collect --task pick --output-repo-id local/pick --root data/pick --episodes 30 --embodiment $EMB --image-size 64 --seed 0 > collect_pick.log 2>&1 && \
  $V/lerobot-equicontact convert --repo-id local/pick --root data/pick --output-repo-id local/pick_ee --output-root data/pick_ee >> collect_pick.log 2>&1; } &
[ -d data/pih_ee ] || { $V/lerobot-equicontact collect --output-repo-id local/pih --root data/pih --episodes 30 --embodiment $EMB --image-size 64 --seed 0 > collect_pih.log 2>&1 && \
  $V/lerobot-equicontact convert --repo-id local/pih --root data/pih --output-repo-id local/pih_ee --output-root data/pih_ee >> collect_pih.log 2>&1; } &
wait
date
[ -d train_pick/checkpoints/last ] || $V/lerobot-train --policy.type=gcompact --policy.task=pick --dataset.repo_id=local/pick_ee --dataset.root=data/pick_ee $RECIPE --output_dir=train_pick > train_pick.log 2>&1 &
[ -d train_place/checkpoints/last ] || $V/lerobot-train --policy.type=gcompact --dataset.repo_id=local/pih_ee --dataset.root=data/pih_ee $RECIPE --output_dir=train_place > train_place.log 2>&1 &
wait
date
$V/lerobot-equicontact pick-place --pick-policy train_pick/checkpoints/last/pretrained_model \
  --place-policy train_place/checkpoints/last/pretrained_model --embodiment $EMB --image-size 64 \
  --presets flat_in_dist tilted_30 --episodes 20 --seed 1000 --output-dir pick_place_gt
date
[ -f edf_platform/model.safetensors ] || $V/lerobot-equicontact train-edf --num-scenes 100 --steps 3000 --seed 0 --threads 1 --output-dir edf_platform > edf_platform.log 2>&1 &
[ -f edf_peg/model.safetensors ] || $V/lerobot-equicontact train-edf --object peg --num-scenes 40 --steps 3000 --seed 0 --threads 1 --output-dir edf_peg > edf_peg.log 2>&1 &
wait
for preset in flat_in_dist tilted_30; do
  $V/lerobot-equicontact pick-place --pick-policy train_pick/checkpoints/last/pretrained_model \
    --place-policy train_place/checkpoints/last/pretrained_model --embodiment $EMB --image-size 64 \
    --presets $preset --episodes 20 --seed 1000 --threads 1 --output-dir pick_place_diffedf \
    --reference diffedf:edf_platform --peg-reference diffedf:edf_peg > pick_place_diffedf_$preset.log 2>&1 &
done
wait
date
