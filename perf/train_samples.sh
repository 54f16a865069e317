#!/usr/bin/env bash
# Issue #17's training target in LeRobot's own loop: `lerobot-train` samples/s of G-CompACT against
# LeRobot's ACT at the paper's sizes (dim 512, FFN 3200, 4 encoder layers, 4 CVAE-encoder layers, 1
# decoder layer, chunk 60, two 128x128 wrist cameras, ResNet-18 from scratch), on the same
# demonstrations: EPISODES scripted peg-in-hole episodes (default 5) rendered at 128x128, converted to
# the end-effector frame for G-CompACT and to the world pose for ACT (the benchmark's views: the same
# frames, 12-d G-CompACT state against ACT's 9-d world pose). Each policy trains STEPS steps (default
# 40) at batch 8 with its own optimizer preset, alternating ACT, G-CompACT, ACT, G-CompACT, with one
# torch thread and WORKERS data-loader workers (default 0, as the demo and the benchmark train: the
# videos are decoded in the training process; 1: a worker decodes them beside it). Prints each run's
# wall time and LeRobot's last logged `updt_s` and `data_s` (means over the log interval), and
# samples/s = batch / (updt_s + data_s).
#
#   OMP_NUM_THREADS=1 perf/train_samples.sh outputs/train_samples
#   WORKERS=1 OMP_NUM_THREADS=1 perf/train_samples.sh outputs/train_samples
set -euo pipefail
out=$1
episodes=${EPISODES:-5} steps=${STEPS:-40} workers=${WORKERS:-0}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} HF_HUB_OFFLINE=1 MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$out/logs"
cd "$out"
[ -f data/pih_world/meta/info.json ] || lerobot-equicontact collect --output-repo-id local/pih_world \
  --root data/pih_world --episodes "$episodes" --preset flat_in_dist --embodiment floating --image-size 128 \
  --seed 0 > logs/collect.log 2>&1
for target in ee world_pose; do
  [ -f "data/pih_$target/meta/info.json" ] || lerobot-equicontact convert --repo-id local/pih_world \
    --root data/pih_world --output-repo-id "local/pih_$target" --output-root "data/pih_$target" \
    --target "$target" > "logs/convert_$target.log" 2>&1
done
sizes="--policy.dim_model=512 --policy.dim_feedforward=3200 --policy.n_encoder_layers=4 --policy.n_vae_encoder_layers=4 --policy.n_decoder_layers=1 --policy.chunk_size=60 --policy.n_action_steps=1"
common="--policy.device=cpu --policy.push_to_hub=false --policy.pretrained_backbone_weights=null $sizes --steps=$steps --batch_size=8 --num_workers=$workers --save_freq=100000 --log_freq=$((steps / 2)) --seed=0 --wandb.enable=false"
for round in 1 2; do
  for policy in act gcompact; do
    if [ "$policy" = act ]; then data=world_pose extra=""; else data=ee extra="--policy.text_encoder=null --policy.reference_noise=false"; fi
    run=train/${policy}_$round
    rm -rf "$run"
    start=$(date +%s.%N)
    lerobot-train --policy.type=$policy --dataset.repo_id=local/pih_$data --dataset.root=data/pih_$data \
      $common $extra --output_dir="$run" > "logs/${policy}_$round.log" 2>&1
    wall=$(echo "$(date +%s.%N) - $start" | bc)
    last=$(grep -a -o "updt_s:[0-9.]* data_s:[0-9.]*" "logs/${policy}_$round.log" | tail -1)
    updt=$(echo "$last" | sed 's/updt_s:\([0-9.]*\).*/\1/') dat=$(echo "$last" | sed 's/.*data_s://')
    printf '%s round %s: wall %.0f s, %s, samples/s %.2f\n' "$policy" "$round" "$wall" "$last" \
      "$(echo "8 / ($updt + $dat)" | bc -l)"
  done
done
