"""Feature names and layouts of the project's datasets: the one place every component reads.

World-frame datasets (written by ``lerobot-equicontact collect`` and ``lerobot-record`` on the
simulated robot), one row per 30 Hz step:

==================================  =====  ==================================================
key                                 shape  meaning
==================================  =====  ==================================================
``observation.state``               9      measured end-effector pose in the world, ``[p, rot6d]``
``observation.wrench``              6      F/T ``[f; m]`` in the end-effector frame, gravity-compensated
``observation.reference_pose``      9      reference (hole) frame in the world, ``[p, rot6d]``
``observation.images.wrist_left``   HxWx3  left wrist camera (video)
``observation.images.wrist_right``  HxWx3  right wrist camera (video)
``action``                          15     commanded desired pose ``[p, rot6d]`` + 6 linear gains
==================================  =====  ==================================================

End-effector-frame datasets (written by ``lerobot-equicontact convert``):

==================================  =====  ==================================================
``observation.state``               12     ``[GCEV(g, g_ref) (6), wrench (6)]`` (GCEV alone, 6, for pick)
``observation.ee_pose_in_ref``      9      ``g_ref^-1 g`` as ``[p, rot6d]``: lets training re-draw
                                           reference noise per sample (left-invariant, no world pose)
images                              as above
``action``                          12     ``g^-1 g_d`` as ``[p, rotvec]`` + ``log10`` gains
==================================  =====  ==================================================

rot6d = first two columns of R; rotvec = axis * angle; gains ``(Kp xyz, KR xyz)`` along the
desired end-effector frame's axes.
"""

from __future__ import annotations

STATE = "observation.state"
WRENCH = "observation.wrench"
REFERENCE_POSE = "observation.reference_pose"
EE_POSE_IN_REF = "observation.ee_pose_in_ref"
ACTION = "action"
IMAGE_PREFIX = "observation.images."
WRIST_CAMERAS = ("wrist_left", "wrist_right")
EXTERNAL_CAMERAS = ("external_left", "external_right")

WORLD_POSE_DIM = 9  # [p, rot6d]
WRENCH_DIM = 6
GAIN_DIM = 6
WORLD_ACTION_DIM = WORLD_POSE_DIM + GAIN_DIM  # 15
REL_POSE_DIM = 6  # [p, rotvec]
EE_STATE_DIM = 12  # [gcev, wrench]
EE_ACTION_DIM = REL_POSE_DIM + GAIN_DIM  # 12

FPS = 30


def image_key(camera: str) -> str:
    return IMAGE_PREFIX + camera
