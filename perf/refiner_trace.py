"""Trace the wrist refiner during rollouts (issue #13 diagnosis): per step, the hole distance ahead of the tip
and the error of the corrected reference frame against the true hole, for given seeds on flat_ood.

    MODE=noisy|gt MUJOCO_GL=egl HF_HUB_OFFLINE=1 .venv/bin/python perf/refiner_trace.py CKPT SEED [SEED ...]

MODE=noisy (default) draws the paper's noise per episode (+-20 mm, +-8 deg); gt uses exact frames. It found
the 1.2 mm bias near contact of the first localizer and the 0.5 mm z bias on seed 1004 (docs/results.md).
"""
import sys, numpy as np, torch, dataclasses

from pathlib import Path
torch.set_num_threads(1)
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.factory import make_env, make_env_pre_post_processors
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.scripts.lerobot_eval import rollout
from lerobot.envs.configs import EnvConfig
import lerobot_equicontact
from lerobot_equicontact import geometry as geo
from lerobot_equicontact.reference.ground_truth import NoisyGroundTruthReference
from lerobot_equicontact.policies.gcompact.refiner import WristReferenceRefinerStep
ckpt = Path(sys.argv[1]); seeds = [int(s) for s in sys.argv[2:]]
cls = EnvConfig.get_choice_class("equicontact_pih")
env_cfg = cls(preset="flat_ood", policy_frame="ee", reference="ground_truth", embodiment="floating", image_size=64, clip_actions=True)
pc = PreTrainedConfig.from_pretrained(ckpt); pc.pretrained_path = ckpt; pc.device = "cpu"
policy = make_policy(pc, env_cfg=env_cfg).eval()
pre, post = make_pre_post_processors(policy_cfg=pc, pretrained_path=str(ckpt), preprocessor_overrides={"device_processor": {"device": "cpu"}})
env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=pc)
vec = next(iter(next(iter(make_env(env_cfg, n_envs=1).values())).values()))
env = vec.envs[0].unwrapped
step = next((s for s in pre.steps if isinstance(s, WristReferenceRefinerStep)), None)
log = []
orig = WristReferenceRefinerStep.__call__
from lerobot.lerobot_types import TransitionKey
from lerobot_equicontact.datasets import schema
def call(self, tr):
    out = orig(self, tr)
    o = out[TransitionKey.OBSERVATION]
    used = geo.pos_rot6d_to_pose(o[schema.EE_POSE_IN_REF][0].double().numpy())  # g_ref'^-1 g
    g = env.ee_pose(); true = geo.se3_inverse(env.platform_pose) @ g
    e = geo.se3_inverse(true) @ used  # ~identity if corrected frame == true
    hole_in_ee = geo.se3_inverse(g) @ env.platform_pose
    log.append((hole_in_ee[2,3]*1000, *(geo.se3_inverse(used)[:3,3]-geo.se3_inverse(true)[:3,3])*1000, np.degrees(np.linalg.norm(geo.matrix_to_rotvec(e[:3,:3]))), int(step._count[0])))
    return out
WristReferenceRefinerStep.__call__ = call
import types
import os
if os.environ.get('MODE','noisy')=='noisy': env.reference_provider = NoisyGroundTruthReference(0.02, 8.0)
for seed in seeds:
    log.clear()
    ret = rollout(vec, policy, env_pre, env_post, pre, post, seeds=[seed])
    d = geo.se3_inverse(env.platform_pose) @ env.reference_pose
    print("seed", seed, "success", bool(ret["success"][0].any()), "ref err mm", np.round(d[:3,3]*1000,1), "deg", np.round(np.degrees(geo.matrix_to_rotvec(d[:3,:3])),1))
    a = np.array(log)
    for i in [] if not len(a) else list(range(0, 60, 5)) + list(range(60, len(a), 40)) + [len(a)-1]:
        print(f"  t{i:3d} z_hole_in_ee {a[i,0]:6.1f} mm  corrected-frame err xyz {a[i,1]:5.2f} {a[i,2]:5.2f} {a[i,3]:5.2f} mm  ang {a[i,4]:4.2f}  n {a[i,5]:.0f}")
    print("  rms err mm", np.sqrt((a[:,1:4]**2).mean(0)).round(2), "stats", step.stats) if len(a) else None
