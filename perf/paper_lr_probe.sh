#!/usr/bin/env bash
# Which learning rates train G-CompACT at the paper's sizes in the steps a CPU affords: the same data
# as perf/int8_success_probe.sh (30 peg-in-hole demonstrations at 128x128, collected there into
# OUT/data/pih_ee), STEPS steps of lerobot-train (batch 8, bf16 autocast, one thread) per
# "lr:lr_backbone" pair, two pairs at a time on two cores; prints the L1 loss at every 50 steps.
#
#   DATA_ONLY=1 perf/int8_success_probe.sh outputs/int8_paper 0 0   # collects and converts only
#   perf/paper_lr_probe.sh outputs/int8_paper 300 0.0001:1e-05 0.0001:0.0001 0.0003:3e-05
set -euo pipefail
out=$1 steps=$2
shift 2
export OMP_NUM_THREADS=1 HF_HUB_OFFLINE=1
cd "$out"
[ -f data/pih_ee/meta/info.json ] || { echo "no $out/data/pih_ee: run perf/int8_success_probe.sh first" >&2; exit 2; }
mkdir -p lr_probe
run() {
  local lr=${1%%:*} lrb=${1##*:}
  lerobot-train --policy.type=gcompact --dataset.repo_id=local/pih_ee --dataset.root=data/pih_ee \
    --policy.device=cpu --policy.push_to_hub=false --policy.pretrained_backbone_weights=null \
    --policy.text_encoder=null --policy.reference_noise=false --policy.use_amp=true \
    --policy.dim_model=512 --policy.dim_feedforward=3200 --policy.n_encoder_layers=4 \
    --policy.n_vae_encoder_layers=4 --policy.chunk_size=60 --policy.n_decoder_layers=1 \
    --policy.optimizer_lr="$lr" --policy.optimizer_lr_backbone="$lrb" --steps="$steps" --batch_size=8 \
    --num_workers=0 --save_freq="$steps" --log_freq=50 --seed=0 --output_dir="lr_probe/$lr-$lrb" \
    --wandb.enable=false > "lr_probe/$lr-$lrb.log" 2>&1
}
pids=()
for pair in "$@"; do
  rm -rf "lr_probe/${pair%%:*}-${pair##*:}"
  run "$pair" & pids+=($!)
  if [ ${#pids[@]} -ge 2 ]; then wait "${pids[0]}"; pids=("${pids[@]:1}"); fi
done
wait
for pair in "$@"; do
  echo "lr ${pair%%:*} backbone ${pair##*:}: $(grep -o 'step:[0-9K]* .*l1_loss:[0-9.]*' "lr_probe/${pair%%:*}-${pair##*:}.log" | sed -E 's/step:([0-9K]+) .*l1_loss:([0-9.]+)/\1=\2/' | tr '\n' ' ')"
done
