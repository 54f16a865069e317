"""``lerobot-equicontact rollout``: LeRobot's ``lerobot-rollout`` with the end-effector-frame robot processors.

In LeRobot 0.6.1 ``lerobot-record`` only records teleoperation (its ``RecordConfig`` requires a
teleoperator and has no ``--policy``); trained policies run on robots through ``lerobot-rollout``
(``RolloutConfig``: ``--policy.path``, ``--strategy.type=base|episodic|sentry|highlight|dagger``,
``--dataset.*`` as in ``lerobot-record``). This command parses LeRobot's own ``RolloutConfig`` with
LeRobot's parser (``lerobot.configs.parser.wrap``, the same flags and ``--help``) and runs
LeRobot's own rollout: ``build_rollout_context`` with the three pipelines of
:func:`lerobot_equicontact.processors.robot_processors.make_equicontact_robot_processors`, then the
chosen strategy's ``setup``/``run``/``teardown``, as ``lerobot_rollout.rollout`` does.

Two adjustments, both because LeRobot's rollout assumes joint robots (``.pos``/``.vel`` scalars):
``build_rollout_context`` finds no action keys on a pose-commanded robot, so the action names are
taken from our teleop processor's features (the EE action names) and the sync inference engine is
re-created with them through LeRobot's ``create_inference_engine``; and the episodic strategy's
return to the joint positions captured at connect (there are none) is switched off.
"""

from __future__ import annotations

import argparse

from ..datasets import schema
from ..errors import UserError
from ..teleop.action_keys import GRIPPER_KEY

PROG = "lerobot-equicontact rollout"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "rollout",
        help="run a policy trained on EE-frame data on a world-frame pose-commanded robot (lerobot-rollout flags)",
        description=(
            "lerobot-rollout with the EquiContact robot processors: the robot's named world observation "
            "(x..r32, fx..mz, ref_x..ref_r32) becomes the policy's EE state (e_px..e_rz, fx..mz) and the "
            "policy's EE action (x y z rx ry rz log_kp_x..log_kr_z) becomes the robot's world command "
            "(x..r32, kp_x..kr_z) against the pose measured at that tick. Every argument is LeRobot's "
            "RolloutConfig flag (run with --help for LeRobot's list), e.g. --robot.type=equicontact_sim "
            "--policy.path=outputs/train/.../pretrained_model --strategy.type=episodic "
            "--dataset.repo_id=local/rollout_pih --dataset.num_episodes=5 --dataset.single_task=..."
        ),
        add_help=False,  # --help goes to LeRobot's parser (RolloutConfig's flags)
    )
    p.set_defaults(func=run, passthrough=True, lerobot_args=[])  # main() hands every further argument over


def _policy_layout(policy_cfg) -> tuple[bool, tuple[str, ...]]:
    """``(wrench in the state, extra action keys)`` from the policy's features, or raise.

    The state is ``[GCEV, wrench]`` (12) or GCEV (6); the action ``[p, rotvec, log10 gains]`` (12) or,
    for G-CompACT's pick variant, the same + ``gripper.cmd`` (13), passed through to the robot.
    """
    state = (policy_cfg.input_features or {}).get(schema.STATE)
    action = (policy_cfg.output_features or {}).get(schema.ACTION)
    if state is None or state.shape[-1] not in (schema.EE_STATE_DIM, schema.REL_POSE_DIM):
        raise UserError(
            f"--policy.path: the policy's {schema.STATE} is {None if state is None else tuple(state.shape)}; the "
            f"EE-frame deployment feeds [GCEV, wrench] ({schema.EE_STATE_DIM}) or GCEV ({schema.REL_POSE_DIM}). "
            "Train on a dataset converted with `lerobot-equicontact convert`."
        )
    if action is None or action.shape[-1] not in (schema.EE_ACTION_DIM, schema.EE_ACTION_DIM + 1):
        raise UserError(
            f"--policy.path: the policy's {schema.ACTION} is {None if action is None else tuple(action.shape)}; the "
            f"EE-frame deployment decodes [p, rotvec, log10 gains] ({schema.EE_ACTION_DIM}), + {GRIPPER_KEY} for the "
            f"pick variant ({schema.EE_ACTION_DIM + 1}). Train on a dataset converted with `lerobot-equicontact convert`."
        )
    extras = (GRIPPER_KEY,) if action.shape[-1] == schema.EE_ACTION_DIM + 1 else ()
    return state.shape[-1] == schema.EE_STATE_DIM, extras


def _check_robot_takes(robot_action_features: dict, extras: tuple[str, ...], robot_type: str) -> None:
    """A policy that emits ``gripper.cmd`` needs a robot that takes it (``--robot.task=pick`` in the simulator)."""
    missing = [k for k in extras if k not in robot_action_features]
    if missing:
        hint = " Use --robot.task=pick (the simulator's free peg and actuated fingers)." if robot_type == "equicontact_sim" else ""
        raise UserError(
            f"--policy.path: the policy emits {missing} (G-CompACT's pick variant) but --robot.type={robot_type} "
            f"has no such action (its actions: {sorted(robot_action_features)}).{hint}"
        )


def rollout_with_equicontact_processors(cfg) -> None:
    """The body of LeRobot's ``lerobot_rollout.rollout`` with our processors passed to the context."""
    import logging

    from lerobot.rollout import build_rollout_context, create_strategy
    from lerobot.rollout.inference import SyncInferenceConfig, create_inference_engine
    from lerobot.utils.constants import ACTION
    from lerobot.utils.process import ProcessSignalHandler
    from lerobot.utils.utils import init_logging
    from lerobot.utils.visualization_utils import init_visualization, shutdown_visualization

    from ..processors.robot_processors import make_equicontact_robot_processors

    init_logging()
    logger = logging.getLogger(__name__)
    if not isinstance(cfg.inference, SyncInferenceConfig):
        raise UserError(
            f"--inference.type={cfg.inference.type}: only 'sync' is supported here; LeRobot's RTC engine reads "
            "the robot's '.pos' joint features, which a pose-commanded robot does not have."
        )
    wrench, extras = _policy_layout(cfg.policy)
    teleop_proc, robot_action_proc, robot_obs_proc = make_equicontact_robot_processors(
        wrench=wrench, extra_action_keys=extras)

    if cfg.display_data:
        init_visualization(cfg.display_mode, session_name="rollout", ip=cfg.display_ip, port=cfg.display_port)
    signal_handler = ProcessSignalHandler(use_threads=True, display_pid=False)
    shutdown_event = signal_handler.shutdown_event

    ctx = build_rollout_context(cfg, shutdown_event, teleop_action_processor=teleop_proc,
                                robot_action_processor=robot_action_proc, robot_observation_processor=robot_obs_proc)
    try:
        _check_robot_takes(ctx.hardware.robot_wrapper.action_features, extras, getattr(cfg.robot, "type", "?"))
    except UserError:
        # checked on the connected robot (its action features), before any action was sent to it
        ctx.hardware.robot_wrapper.inner.disconnect()
        dataset = ctx.data.dataset
        if dataset is not None and not getattr(cfg, "resume", False) and dataset.meta.total_episodes == 0:
            import shutil

            shutil.rmtree(dataset.root, ignore_errors=True)  # the empty dataset it just created, not a user's data
        raise
    names = list(ctx.data.dataset_features[ACTION]["names"])
    if ctx.data.ordered_action_keys != names:
        logger.info("EE action keys for the policy output: %s", names)
        ctx.data.ordered_action_keys = names
        rcfg = ctx.runtime.cfg
        ctx.policy.inference = create_inference_engine(
            rcfg.inference, policy=ctx.policy.policy, preprocessor=ctx.policy.preprocessor,
            postprocessor=ctx.policy.postprocessor, robot_wrapper=ctx.hardware.robot_wrapper,
            hw_features=ctx.data.hw_features, dataset_features=ctx.data.dataset_features,
            ordered_action_keys=names, task=rcfg.dataset.single_task if rcfg.dataset else rcfg.task,
            fps=rcfg.fps, device=rcfg.device, use_torch_compile=rcfg.use_torch_compile,
            compile_warmup_inferences=rcfg.compile_warmup_inferences, shutdown_event=shutdown_event,
        )

    if not ctx.hardware.initial_position and getattr(cfg.strategy, "reset_to_initial_position", False):
        # LeRobot returns to the '.pos' joint values captured at connect; a pose-commanded robot has none
        # (it would send an empty action). The scene/operator resets the robot between episodes instead.
        logger.info("No '.pos' joints to return to between episodes: --strategy.reset_to_initial_position=false")
        cfg.strategy.reset_to_initial_position = False
    strategy = create_strategy(cfg.strategy)
    logger.info("Rollout strategy: %s (EquiContact EE-frame processors)", cfg.strategy.type)
    try:
        strategy.setup(ctx)
        strategy.run(ctx)
    except KeyboardInterrupt:
        logger.info("Interrupted by user")
    finally:
        strategy.teardown(ctx)
        if cfg.display_data:
            shutdown_visualization(cfg.display_mode)


def run(args: argparse.Namespace) -> int:
    import sys

    from lerobot.configs import parser
    from lerobot.rollout import RolloutConfig
    from lerobot.utils.import_utils import register_third_party_plugins

    def main(cfg: RolloutConfig) -> None:
        rollout_with_equicontact_processors(cfg)

    main.__annotations__["cfg"] = RolloutConfig  # parser.wrap reads the config class from the annotation
    # LeRobot's parser and RolloutConfig.__post_init__ (--policy.path) read sys.argv, as under lerobot-rollout.
    saved = sys.argv
    sys.argv = [PROG, *args.lerobot_args]
    try:
        register_third_party_plugins()
        parser.wrap()(main)()
    finally:
        sys.argv = saved
    return 0
