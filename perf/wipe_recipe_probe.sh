#!/usr/bin/env bash
# A wiping recipe probe: the benchmark's wiping stages (the `--tables tasks` report's collect,
# convert, EquiContact training and row commands on protocol.WIPE_CPU_RECIPE: wrist light, platform
# surface, coefficient -0.1, exact reference frames, 20 episodes from seed 1000) with the number of
# demonstrations and training steps given, and a checkpoint saved every SAVE_FREQ steps. Every saved
# checkpoint is evaluated on every preset. The learning rate is constant (ACT's preset has no
# scheduler) and the sampler's order does not depend on the step count, so the checkpoint at step N
# is the policy an N-step training gives. Per-row outputs: OUT/eval/<step>/<preset>/eval_info.json;
# the table: python perf/eval_table.py OUT/eval/*/. TRAIN_ARGS adds lerobot-train flags (e.g. the
# weight average, TRAIN_ARGS=--policy.ema_decay=0.999); IMAGE_SIZE sets the wrist cameras' resolution
# (default 64, the CPU budget's) for collect and evaluation; COLLECT_ARGS adds collect flags (e.g. the line
# labels of the auxiliary line loss, COLLECT_ARGS=--task-labels TRAIN_ARGS=--policy.aux_line_weight=1); a
# collect or training already in OUT is reused. EVAL_SEED (default 1000) evaluates on other episodes: its rows go
# to OUT/eval_seed<EVAL_SEED>/<step>/<preset> (python perf/eval_table.py --first-seed EVAL_SEED ...).
#
#   perf/wipe_recipe_probe.sh outputs/wipe_100x3000_s0 0 100 3000 1000 flat_ood tilted_30
set -euo pipefail
out=$1 seed=$2 episodes=$3 steps=$4 save_freq=$5
shift 5
size=${IMAGE_SIZE:-64}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} HF_HUB_OFFLINE=1 MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$out/logs"
cd "$out"
[ -f data/wipe_world/meta/info.json ] || lerobot-equicontact collect --task wipe --output-repo-id local/wipe_world \
  --root data/wipe_world --episodes "$episodes" --preset flat_in_dist --embodiment floating --image-size "$size" \
  --seed "$seed" --lighting wrist --platform-surface ${COLLECT_ARGS:-} > logs/collect.log 2>&1
[ -f data/wipe_ee/meta/info.json ] || lerobot-equicontact convert --repo-id local/wipe_world --root data/wipe_world \
  --output-repo-id local/wipe_ee --output-root data/wipe_ee --target ee > logs/convert.log 2>&1
[ -e train/equicontact_wipe/checkpoints/last ] || lerobot-train --policy.type=gcompact --dataset.repo_id=local/wipe_ee \
  --dataset.root=data/wipe_ee --policy.device=cpu --policy.push_to_hub=false \
  --policy.pretrained_backbone_weights=null --policy.text_encoder=null --policy.task=wipe \
  --policy.reference_noise=false --policy.dim_model=128 --policy.dim_feedforward=512 --policy.n_encoder_layers=2 \
  --policy.n_decoder_layers=1 --policy.n_vae_encoder_layers=2 --policy.chunk_size=30 --policy.optimizer_lr=0.0003 \
  --policy.optimizer_lr_backbone=3e-05 --policy.n_action_steps=1 --policy.temporal_ensemble_coeff=0.01 \
  --steps="$steps" --batch_size=8 --num_workers=0 --save_freq="$save_freq" --log_freq=100 --seed="$seed" \
  --output_dir=train/equicontact_wipe --wandb.enable=false ${TRAIN_ARGS:-} > logs/train.log 2>&1
eval_seed=${EVAL_SEED:-1000}
eval_root=eval
[ "$eval_seed" = 1000 ] || eval_root=eval_seed$eval_seed
for preset in "$@"; do
  for ckpt in train/equicontact_wipe/checkpoints/[0-9]*; do
    step=$((10#$(basename "$ckpt")))
    row=$eval_root/$step/$preset
    [ -f "$row/eval_info.json" ] && continue
    lerobot-eval --policy.path="$ckpt/pretrained_model" --policy.device=cpu --policy.inference_backend=onnxruntime \
      --policy.temporal_ensemble_coeff=-0.1 --env.type=equicontact_pih --env.preset="$preset" \
      --env.embodiment=floating --env.image_size="$size" --env.clip_actions=true --env.lighting=wrist \
      --env.platform_surface=true --env.policy_frame=ee --env.reference=ground_truth --env.task=wipe \
      --eval.n_episodes=20 --eval.batch_size=1 --seed="$eval_seed" --output_dir="$row" > "logs/${eval_root}_${step}_$preset.log" 2>&1
  done
done
