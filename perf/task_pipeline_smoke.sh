#!/bin/bash
# Tiny collect -> convert -> lerobot-train -> lerobot-eval of one task (--policy.task=TASK: the same
# 12/12 end-effector features as insert, the task's prompt set). A smoke check that the task's data
# and env go through the pipeline, not a benchmark.
#
#     MUJOCO_GL=egl bash perf/task_pipeline_smoke.sh screw [WORKDIR]
#
# Prints lerobot-eval's overall metrics (1 episode of 20 steps: pc_success 0 is expected).
set -euo pipefail
T=${1:?usage: task_pipeline_smoke.sh TASK [WORKDIR]}
D=${2:-$(mktemp -d -t "pipeline_${T}_XXXX")}
B=$(cd "$(dirname "$(command -v lerobot-equicontact || echo .venv/bin/lerobot-equicontact)")" && pwd)
mkdir -p "$D"; cd "$D"
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
"$B/lerobot-equicontact" collect --task "$T" --output-repo-id "local/${T}_w" --root w --episodes 2 --embodiment floating \
  --image-size 32 --seed 0 > collect.log 2>&1
"$B/lerobot-equicontact" convert --repo-id "local/${T}_w" --root w --output-repo-id "local/${T}_ee" --output-root ee > convert.log 2>&1
"$B/lerobot-train" --policy.type=gcompact --dataset.repo_id="local/${T}_ee" --dataset.root=ee \
  --output_dir=train --steps=2 --batch_size=2 --num_workers=0 --save_freq=2 --log_freq=1 --policy.device=cpu \
  --policy.task="$T" --policy.push_to_hub=false --wandb.enable=false --policy.pretrained_backbone_weights=null --policy.text_encoder=null \
  --policy.dim_model=32 --policy.n_heads=2 --policy.dim_feedforward=64 --policy.n_encoder_layers=1 \
  --policy.n_vae_encoder_layers=1 --policy.latent_dim=4 --policy.chunk_size=5 > train.log 2>&1
"$B/lerobot-eval" --policy.path=train/checkpoints/last/pretrained_model --policy.device=cpu --env.type=equicontact_pih \
  --env.task="$T" --env.policy_frame=ee --env.embodiment=floating --env.image_size=32 --env.episode_length=20 \
  --env.clip_actions=true --eval.n_episodes=1 --eval.batch_size=1 --eval.use_async_envs=false --output_dir=eval > eval.log 2>&1
"$B/python" -c "import json; print(json.load(open('eval/eval_info.json'))['overall'])"
echo "logs and outputs: $D"
