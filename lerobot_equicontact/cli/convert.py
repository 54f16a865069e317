"""``lerobot-equicontact convert``: world-frame LeRobotDataset -> end-effector-frame LeRobotDataset."""

from __future__ import annotations

import argparse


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
        default="1000,1000,1000,1000,1000,1000",
        help="6 constant linear gains for joint-space sources without gains (default: the paper's high mode)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..datasets import schema
    from ..datasets.convert import convert_dataset

    if args.target != "ee":
        if args.urdf or args.ee_frame:
            raise SystemExit("convert: --target world_pose/world_pose_wrench reads world-frame datasets only (drop --urdf).")
        from ..datasets.baselines import make_baseline_view

        out = make_baseline_view(args.target, args.repo_id, args.output_repo_id, root=args.root, output_root=args.output_root)
        if args.push_to_hub:
            from lerobot.datasets.lerobot_dataset import LeRobotDataset

            LeRobotDataset(args.output_repo_id, root=out).push_to_hub(private=args.private)
        print(f"wrote the {args.target} view -> {out}")
        return 0
    transform = None
    if args.urdf or args.ee_frame:
        if not (args.urdf and args.ee_frame):
            raise SystemExit("convert: --urdf and --ee-frame go together (the arm model and its end-effector frame).")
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
        expected_fps=None if args.any_fps else schema.FPS,
        push_to_hub=args.push_to_hub,
        private=args.private,
        source_transform=transform,
    )
    print(f"converted {result.num_episodes} episodes / {result.num_frames} frames -> {result.root}")
    return 0
