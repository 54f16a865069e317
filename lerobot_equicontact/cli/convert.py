"""``lerobot-equicontact convert``: world-frame LeRobotDataset -> end-effector-frame LeRobotDataset."""

from __future__ import annotations

import argparse

#: --gains default: the paper's high-stiffness mode, linear N/m and N*m/rad
DEFAULT_GAINS = "1000,1000,1000,1000,1000,1000"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "convert",
        help="convert a world-frame dataset into a left-invariant end-effector-frame one",
        description=(
            "Read a world-frame LeRobotDataset (written by `lerobot-equicontact collect` or by `lerobot-record "
            "--robot.type=equicontact_sim`: observation.state = 24 named floats, EE pose [p, rot6d] x..r32, wrench "
            "fx..mz, reference pose ref_x..ref_r32; action = desired pose + 6 gains, by name) and write a NEW v3.0 "
            "dataset with observation.state = [GCEV, wrench] (12), observation.ee_pose_in_ref (9) and action = "
            "[g^-1 g_d as (p, rotvec), log10 gains] (12, extra named action columns appended unchanged). Videos are "
            "copied without re-encoding; stats are recomputed; the source is left untouched. The older split layout "
            "(observation.state 9 + observation.wrench + observation.reference_pose) is read too. Joint-space "
            "sources: pass --urdf and --ee-frame."
        ),
    )
    p.add_argument("--repo-id", required=True, help="source dataset repo id (local or on the Hub)")
    p.add_argument("--root", default=None, help="source dataset root directory (omit to use the Hub cache)")
    p.add_argument("--output-repo-id", required=True, help="repo id of the converted dataset")
    p.add_argument("--output-root", default=None, help="where to write it (default $HF_LEROBOT_HOME/<output-repo-id>)")
    p.add_argument("--push-to-hub", action="store_true", help="upload the converted dataset")
    p.add_argument("--private", action="store_true", help="with --push-to-hub: create a private repo")
    p.add_argument("--any-fps", action="store_true", help="accept a source fps other than the project's 30 Hz")
    p.add_argument(
        "--target",
        choices=["ee", "world_pose", "world_pose_wrench"],
        default="ee",
        help="ee: the EE-frame dataset (default); world_pose / world_pose_wrench: world-frame baseline views "
        "(ACT: state 9, action 9; CompACT: state = pose + wrench 15, action 15), see datasets/baselines.py",
    )
    j = p.add_argument_group("joint-space sources (forward kinematics with pinocchio)")
    j.add_argument("--urdf", default=None, help="URDF of the arm whose joint positions the dataset stores")
    j.add_argument("--ee-frame", default=None, help="name of the end-effector frame in the URDF")
    j.add_argument("--joint-key", default="observation.state", help="feature holding the joint positions")
    j.add_argument("--action-joint-key", default="action", help="feature holding the commanded joint positions")
    j.add_argument(
        "--reference-pose",
        default=None,
        help="fixed reference frame 'x,y,z,rx,ry,rz' (m, rotvec rad) when the source has no observation.reference_pose",
    )
    j.add_argument(
        "--gains",
        default=DEFAULT_GAINS,
        help="6 constant linear gains for joint-space sources without gains (default: the paper's high mode)",
    )
    p.set_defaults(func=run)


def _check_flags(args: argparse.Namespace) -> None:
    """Flag combinations that cannot work, as one-line ``UserError`` messages (before anything is read)."""
    from ..errors import UserError

    joint_flags = [f for f, given in (("--urdf", args.urdf), ("--ee-frame", args.ee_frame),
                                      ("--reference-pose", args.reference_pose is not None),
                                      ("--gains", args.gains != DEFAULT_GAINS),
                                      ("--joint-key", args.joint_key != "observation.state"),
                                      ("--action-joint-key", args.action_joint_key != "action")) if given]
    if args.target != "ee" and joint_flags:
        raise UserError(f"convert: --target {args.target} reads world-frame datasets only; drop {' '.join(joint_flags)} "
                        "(joint-space sources convert with --target ee).")
    if joint_flags and not (args.urdf and args.ee_frame):
        missing = "--ee-frame" if args.urdf else "--urdf" if args.ee_frame else "--urdf and --ee-frame"
        raise UserError(f"convert: {' '.join(joint_flags)} describe a joint-space source and need {missing} "
                        "(the arm's URDF and the name of its end-effector frame).")
    if args.private and not args.push_to_hub:
        raise UserError("convert: --private applies to the upload only; add --push-to-hub or drop --private.")


def run(args: argparse.Namespace) -> int:
    from ..datasets import schema

    _check_flags(args)
    expected_fps = None if args.any_fps else schema.FPS
    if args.target != "ee":
        from ..datasets.baselines import make_baseline_view

        out = make_baseline_view(args.target, args.repo_id, args.output_repo_id, root=args.root,
                                 output_root=args.output_root, expected_fps=expected_fps)
        if args.push_to_hub:
            from lerobot.datasets.lerobot_dataset import LeRobotDataset

            LeRobotDataset(args.output_repo_id, root=out).push_to_hub(private=args.private)
        print(f"wrote the {args.target} view -> {out}")
        return 0
    from ..datasets.convert import convert_dataset

    transform = None
    if args.urdf:
        from ..datasets.joint_space import JointSpaceSource

        transform = JointSpaceSource.from_cli(
            urdf=args.urdf,
            ee_frame=args.ee_frame,
            joint_key=args.joint_key,
            action_joint_key=args.action_joint_key,
            reference_pose=args.reference_pose,
            gains=args.gains,
        )
    result = convert_dataset(
        repo_id=args.repo_id,
        root=args.root,
        output_repo_id=args.output_repo_id,
        output_root=args.output_root,
        expected_fps=expected_fps,
        push_to_hub=args.push_to_hub,
        private=args.private,
        source_transform=transform,
    )
    print(f"converted {result.num_episodes} episodes / {result.num_frames} frames -> {result.root}")
    return 0
