"""``equicontact_wrist_reference_refiner``: the wrist cameras replace a coarse reference frame.

A pre-processor step of G-CompACT (``--policy.wrist_localizer=DIR``, or added to a trained
checkpoint by ``lerobot-equicontact attach-localizer``). At deployment, on every observation, the
wrist localizer (:mod:`.localizer`) estimates the reference frame in the end-effector frame,
``h = g^-1 g_ref`` (an estimate), from the two wrist images. With the given
``observation.ee_pose_in_ref = g_ref_given^-1 g`` that is a *correction* of the given frame,

    delta = (g_ref_given^-1 g) h = g_ref_given^-1 g_ref_cameras,

which is constant while the task's platform does not move. The step averages ``delta`` over the
episode's frames that see the opening from at least ``min_view_distance`` ahead of the tool tip
(closer, and in contact, the peg hides the opening and single estimates are biased), and
recomputes the policy's reference inputs against ``g_ref_given delta``::

    observation.ee_pose_in_ref  <-  delta^-1 (g_ref_given^-1 g)
    observation.state[:6]       <-  gcev(g, g_ref_given delta)   (from the line above alone)

Before the first such frame it uses the current frame's ``delta``. Everything stays local: the
images, the given ``observation.ee_pose_in_ref`` and the outputs are end-effector-frame quantities,
so the step keeps G-CompACT's left invariance. The global estimate (ground truth, registration,
Diff-EDF, ...) still decides where the robot starts and what the cameras look at; the step only
corrects it, within a gate: a frame whose ``delta`` exceeds ``max_position_correction`` or
``max_rotation_correction_deg`` (the hole out of view, a wrong match) is ignored, and without any
accepted frame the given frame is used as is.

The average restarts with every episode: :meth:`GCompactPolicy.reset` (which LeRobot's rollout,
``lerobot-eval`` and the robot loop call at each episode start) calls :func:`new_episode`, and a
change of batch size restarts it too. Training batches (transitions with an action) pass through
untouched: the demonstrations' reference frames are exact. The localizer's weights are the step's
state, saved with the pre-processor
(``policy_preprocessor_step_<i>_equicontact_wrist_reference_refiner.safetensors``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import torch

from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import TransitionKey
from lerobot.processor.pipeline import ProcessorStep, ProcessorStepRegistry

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.datasets import schema
from lerobot_equicontact.processors import frames

from .localizer import LocalizerConfig, WristLocalizer

#: Not ``equicontact/...`` like the stateless steps: LeRobot names a stateful step's state file after
#: its registry name, and a ``/`` there would be a folder.
REGISTRY_NAME = "equicontact_wrist_reference_refiner"
#: Default gate: the paper's planner noise (+-20 mm, +-8 deg per axis) at its corners, with margin.
MAX_POSITION_CORRECTION = 0.05
MAX_ROTATION_CORRECTION_DEG = 25.0
#: Frames that update the episode's correction see the opening at least this far ahead of the tip (m).
MIN_VIEW_DISTANCE = 0.005

_EPISODE = [0]


def new_episode() -> None:
    """Start a new episode for every refiner step (called by ``GCompactPolicy.reset``)."""
    _EPISODE[0] += 1


@ProcessorStepRegistry.register(REGISTRY_NAME)
@dataclass
class WristReferenceRefinerStep(ProcessorStep):
    """See the module docstring. ``localizer``: a :class:`LocalizerConfig` as a dict."""

    localizer: dict = field(default_factory=dict)
    state_key: str = schema.STATE
    ee_pose_in_ref_key: str = schema.EE_POSE_IN_REF
    max_position_correction: float = MAX_POSITION_CORRECTION
    max_rotation_correction_deg: float = MAX_ROTATION_CORRECTION_DEG
    min_view_distance: float = MIN_VIEW_DISTANCE
    #: observations whose reference the cameras replaced / kept, since construction (for logs and tests)
    stats: dict = field(default_factory=lambda: {"refined": 0, "kept": 0}, init=False, repr=False)

    def __post_init__(self) -> None:
        self.model = WristLocalizer(LocalizerConfig.from_dict(self.localizer)).eval()
        self._episode = None
        self._sum = None  # (B, 4, 4) sums of the accepted corrections; (B,) counts
        self._count = None

    def reset(self) -> None:
        self._episode, self._sum, self._count = None, None, None

    @classmethod
    def from_localizer(cls, model: WristLocalizer, **kwargs: Any) -> WristReferenceRefinerStep:
        step = cls(localizer=dataclasses.asdict(model.config), **kwargs)
        step.model.load_state_dict(model.state_dict())
        return step

    @property
    def image_keys(self) -> list[str]:
        return [schema.image_key(c) for c in self.model.config.cameras]

    def __call__(self, transition: dict) -> dict:
        if transition.get(TransitionKey.ACTION) is not None:
            return transition  # training / validation batch: exact reference frames
        obs = transition.get(TransitionKey.OBSERVATION)
        if obs is None or self.ee_pose_in_ref_key not in obs:
            return transition
        missing = [k for k in self.image_keys if k not in obs]
        if missing:
            raise KeyError(f"{REGISTRY_NAME}: the wrist localizer reads {self.image_keys}; {missing} are missing "
                           "from the observation (record with both wrist cameras, or drop the step with "
                           "`lerobot-equicontact attach-localizer --detach`).")
        given = torch.as_tensor(obs[self.ee_pose_in_ref_key])
        state = torch.as_tensor(obs[self.state_key])
        images = torch.stack([self._as_float(obs[k]) for k in self.image_keys], dim=1).to("cpu")
        with torch.no_grad():
            pred = self.model(images).to(given)  # [p, rot6d] of g^-1 g_ref_cameras
        with geo.checks_disabled():
            h = geo.pos_rot6d_to_pose(pred.double())  # g^-1 g_ref (cameras)
            h_given = geo.pos_rot6d_to_pose(given.double())  # g_ref^-1 g (given)
            delta = h_given @ h  # g_ref_given^-1 g_ref_cameras: this frame's correction
            angle = torch.rad2deg(geo.rotation_angle(delta[..., :3, :3], torch.eye(3, dtype=delta.dtype).expand_as(delta[..., :3, :3])))
            ok = (delta[..., :3, 3].norm(dim=-1) <= self.max_position_correction) & (angle <= self.max_rotation_correction_deg)
            used = self._update(delta, ok & (h[..., 2, 3] >= self.min_view_distance))
            have = ok | (self._count > 0)
            used = torch.where((self._count > 0)[..., None, None], used, delta)
            corrected = geo.pose_to_pos_rot6d(geo.se3_inverse(used) @ h_given).to(given)
        ok = have
        new_in_ref = torch.where(ok[..., None], corrected, given)
        gcev = frames.gcev_from_ee_pose_in_ref(new_in_ref).to(state)
        new_state = state.clone()
        new_state[..., :6] = torch.where(ok[..., None], gcev, state[..., :6])
        n_ok = int(ok.sum())
        self.stats["refined"] += n_ok
        self.stats["kept"] += int(ok.numel()) - n_ok
        obs = dict(obs)
        obs[self.ee_pose_in_ref_key] = new_in_ref
        obs[self.state_key] = new_state
        new = dict(transition)
        new[TransitionKey.OBSERVATION] = obs
        return new

    def _update(self, delta: torch.Tensor, accept: torch.Tensor) -> torch.Tensor:
        """Add the accepted corrections to the episode's sums; return the mean correction per row."""
        b = delta.shape[0]
        if self._episode != _EPISODE[0] or self._sum is None or self._sum.shape[0] != b:
            self._episode = _EPISODE[0]
            self._sum = torch.zeros_like(delta)
            self._count = torch.zeros(b, dtype=torch.long)
        self._sum = self._sum + torch.where(accept[..., None, None], delta, torch.zeros_like(delta))
        self._count = self._count + accept.long()
        n = self._count.clamp(min=1).to(delta)[..., None]
        mean = torch.eye(4, dtype=delta.dtype).repeat(b, 1, 1)
        mean[..., :3, 3] = self._sum[..., :3, 3] / n
        mean[..., :3, :3] = geo.project_to_rotation(  # chordal mean: SVD projection of the summed rotations
            self._sum[..., :3, :3] + (self._count == 0).to(delta)[..., None, None] * torch.eye(3, dtype=delta.dtype))
        return mean

    @staticmethod
    def _as_float(img: Any) -> torch.Tensor:
        x = torch.as_tensor(img)
        if x.dtype == torch.uint8:
            x = x.float() / 255.0
        if x.ndim == 3:
            x = x[None]
        if x.shape[-1] == 3 and x.shape[1] != 3:  # channels last
            x = x.permute(0, 3, 1, 2)
        return x.float()

    def get_config(self) -> dict[str, Any]:
        return {"localizer": self.localizer, "state_key": self.state_key, "ee_pose_in_ref_key": self.ee_pose_in_ref_key,
                "max_position_correction": self.max_position_correction,
                "max_rotation_correction_deg": self.max_rotation_correction_deg, "min_view_distance": self.min_view_distance}

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {k: v.detach().clone() for k, v in self.model.state_dict().items()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.model.load_state_dict(state)
        self.model.eval()

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features
