#!/usr/bin/env bash
# Arm rows beyond the paper's tables (issue #16, "what to build": EquiContact noisy and Diff-EDF on the
# three extreme presets, the ACT baselines off the training pose), with the checkpoints of an arm
# benchmark run (`lerobot-equicontact benchmark --budget small --embodiment arm --output-dir WORK ...`:
# WORK/train/act, WORK/train/equicontact, WORK/train/diffedf) and the benchmark's own eval flags and
# seeds (lerobot-eval, 20 episodes from seed 1000, two at a time). Rows whose eval_info.json exists are
# skipped. Prints the table. Usage: perf/arm_rows_extra.sh WORK
set -e
: "${1:?usage: perf/arm_rows_extra.sh WORK (an arm benchmark output dir)}"
W="$(cd "$1" && pwd)"
export HF_HUB_OFFLINE=1 MUJOCO_GL=egl OMP_NUM_THREADS=1
V="$(cd "$(dirname "$0")/.." && pwd)/.venv/bin"
COMMON="--policy.device=cpu --env.type=equicontact_pih --env.embodiment=arm --env.image_size=64 --env.clip_actions=true --eval.n_episodes=20 --eval.batch_size=1 --seed=1000"
ACT="--policy.path=$W/train/act/checkpoints/last/pretrained_model --env.action_type=pose"
EQ="--policy.path=$W/train/equicontact/checkpoints/last/pretrained_model --policy.inference_backend=onnxruntime --env.policy_frame=ee"
NOISY="--env.reference=noisy --env.reference_position_noise=0.0173 --env.reference_rotation_noise_deg=17.3"
ROWS=(
  "act_w_gac__flat_ood|$ACT --env.controller=gac --env.preset=flat_ood"
  "act_wo_gac__flat_ood|$ACT --env.controller=stiff --env.preset=flat_ood"
)
for p in y45 x90 x135; do
  ROWS+=("equicontact_noisy__$p|$EQ $NOISY --env.preset=$p" "equicontact_diffedf__$p|$EQ --env.reference=diffedf:$W/train/diffedf --env.preset=$p")
done
mkdir -p "$W/eval_extra"
run() {  # name|flags
  local name="${1%%|*}" flags="${1#*|}"
  [ -f "$W/eval_extra/$name/eval_info.json" ] && return 0
  rm -rf "$W/eval_extra/$name"
  $V/lerobot-eval $COMMON $flags --output_dir="$W/eval_extra/$name" > "$W/eval_extra/$name.log" 2>&1 || echo "failed: $name (see $W/eval_extra/$name.log)"
}
date
for ((i = 0; i < ${#ROWS[@]}; i += 2)); do
  run "${ROWS[i]}" &
  [ $((i + 1)) -lt ${#ROWS[@]} ] && run "${ROWS[i + 1]}" &
  wait
done
date
"$V/python" - "$W/eval_extra" <<'PY'
import json, sys
from pathlib import Path
print("| row | preset | success |\n|---|---|---:|")
for d in sorted(Path(sys.argv[1]).iterdir()):
    f = d / "eval_info.json"
    if d.is_dir() and f.exists():
        o = json.loads(f.read_text())["overall"]
        key, preset = d.name.split("__")
        print(f"| {key} | {preset} | {round(o['pc_success'] * o['n_episodes'] / 100)} / {o['n_episodes']} |")
PY
