#!/usr/bin/env bash
# Evaluate a wiping checkpoint on several poses with one temporal-ensembling coefficient and one
# first seed: the wiping row command of docs/results.md's 2026-12-23 runs 1-3 (wrist light, no
# platform surface, exact reference frames, 20 episodes) with those two changed; for a checkpoint
# trained with the platform surface add --env.platform_surface=true to the command below. Per-row outputs: OUT/<preset>/eval_info.json; the table:
# python perf/eval_table.py OUT/
#
#   perf/wipe_eval_probe.sh outputs/tasks/train/equicontact_wipe/checkpoints/last/pretrained_model \
#       outputs/probe_coeff-0.2 -0.2 1000 flat_ood tilted_30 y45 x90 x135
set -euo pipefail
ckpt=$1 out=$2 coeff=$3 seed=$4
shift 4
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} HF_HUB_OFFLINE=1 MUJOCO_GL=${MUJOCO_GL:-egl}
for preset in "$@"; do
  [ -f "$out/$preset/eval_info.json" ] && continue
  lerobot-eval --policy.path="$ckpt" --policy.device=cpu --policy.inference_backend=onnxruntime \
    --policy.temporal_ensemble_coeff="$coeff" --env.type=equicontact_pih --env.preset="$preset" \
    --env.embodiment=floating --env.image_size=64 --env.clip_actions=true --env.lighting=wrist \
    --env.policy_frame=ee --env.reference=ground_truth --env.task=wipe --eval.n_episodes=20 \
    --eval.batch_size=1 --seed="$seed" --output_dir="$out/$preset" > "$out.$preset.log" 2>&1
done
