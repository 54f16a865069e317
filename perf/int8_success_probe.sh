#!/usr/bin/env bash
# Issue #17's success-rate check of a quantized backend: a G-CompACT policy at the paper's sizes
# (dim 512, FFN 3200, 4 encoder layers, 4 CVAE-encoder layers, chunk 60, two 128x128 wrist cameras,
# ResNet-18 from scratch) trained on the small budget's peg-in-hole demonstrations (30 scripted
# episodes on flat_in_dist, seed 0, rendered at 128x128), then evaluated on flat_ood with exact
# reference frames, 20 episodes from seed 1000, once per inference backend given (the same
# checkpoint, the same episodes). The learning rate is 1e-4 (backbone 1e-5): the paper's 1e-5 does
# not train in the few thousand steps a CPU affords. A checkpoint every SAVE_FREQ steps, each
# evaluated. Per-row outputs: OUT/eval/<step>/<backend>/eval_info.json; the table:
# python perf/eval_table.py OUT/eval/*/. A collect or training already in OUT is reused.
# MODEL=small trains the CPU budget's policy instead (dim 128, FFN 512, 2 encoder layers, 2 CVAE-encoder
# layers, chunk 30, learning rate 3e-4, backbone 3e-5, two 64x64 cameras: the benchmark's
# EquiContact peg-in-hole policy), for a success-rate check on a policy that succeeds.
#
# LR and LR_BACKBONE override the paper model's learning rates (e.g. from perf/paper_lr_probe.sh);
# AMP=1 trains under bf16 autocast (LeRobot's --policy.use_amp=true, about half the CPU step here);
# DATA_ONLY=1 stops after collecting and converting; COEFF sets the evaluation's temporal-ensembling
# coefficient (the checkpoint's, 0.01, otherwise).
#
#   perf/int8_success_probe.sh outputs/int8_probe 2000 1000 onnxruntime onnxruntime_int8
#   MODEL=small perf/int8_success_probe.sh outputs/int8_probe_small 1000 1000 onnxruntime onnxruntime_int8
set -euo pipefail
out=$1 steps=$2 save_freq=$3
shift 3
if [ "${MODEL:-paper}" = small ]; then
  size=64 sizes="--policy.dim_model=128 --policy.dim_feedforward=512 --policy.n_encoder_layers=2 --policy.n_vae_encoder_layers=2 --policy.chunk_size=30 --policy.optimizer_lr=0.0003 --policy.optimizer_lr_backbone=3e-05"
else
  size=128 sizes="--policy.dim_model=512 --policy.dim_feedforward=3200 --policy.n_encoder_layers=4 --policy.n_vae_encoder_layers=4 --policy.chunk_size=60 --policy.optimizer_lr=${LR:-0.0001} --policy.optimizer_lr_backbone=${LR_BACKBONE:-1e-05}"
fi
[ "${AMP:-0}" = 1 ] && sizes="$sizes --policy.use_amp=true"
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} HF_HUB_OFFLINE=1 MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$out/logs"
cd "$out"
[ -f data/pih_world/meta/info.json ] || lerobot-equicontact collect --output-repo-id local/pih_world \
  --root data/pih_world --episodes 30 --preset flat_in_dist --embodiment floating --image-size "$size" --seed 0 \
  > logs/collect.log 2>&1
[ -f data/pih_ee/meta/info.json ] || lerobot-equicontact convert --repo-id local/pih_world --root data/pih_world \
  --output-repo-id local/pih_ee --output-root data/pih_ee --target ee > logs/convert.log 2>&1
[ "${DATA_ONLY:-0}" = 1 ] && exit 0  # the demonstrations only (perf/paper_lr_probe.sh trains on them)
[ -e train/equicontact/checkpoints/last ] || lerobot-train --policy.type=gcompact --dataset.repo_id=local/pih_ee \
  --dataset.root=data/pih_ee --policy.device=cpu --policy.push_to_hub=false \
  --policy.pretrained_backbone_weights=null --policy.text_encoder=null --policy.reference_noise=false \
  $sizes --policy.n_decoder_layers=1 --policy.n_action_steps=1 --policy.temporal_ensemble_coeff=0.01 \
  --steps="$steps" --batch_size=8 --num_workers=0 --save_freq="$save_freq" --log_freq=100 --seed=0 \
  --output_dir=train/equicontact --wandb.enable=false > logs/train.log 2>&1
for backend in "$@"; do
  for ckpt in train/equicontact/checkpoints/[0-9]*; do
    step=$((10#$(basename "$ckpt")))
    row=eval/$step/$backend
    [ -f "$row/eval_info.json" ] && continue
    lerobot-eval --policy.path="$ckpt/pretrained_model" --policy.device=cpu --policy.inference_backend="$backend" \
      ${COEFF:+--policy.temporal_ensemble_coeff=$COEFF} \
      --env.type=equicontact_pih --env.preset=flat_ood --env.embodiment=floating --env.image_size="$size" \
      --env.clip_actions=true --env.policy_frame=ee --env.reference=ground_truth \
      --eval.n_episodes=20 --eval.batch_size=1 --seed=1000 --output_dir="$row" > "logs/eval_${step}_$backend.log" 2>&1
  done
done
