"""The chained ``pick_place`` task: the scripted pipeline succeeds on moved platforms, the
reference frame switches from the grasp frame to the place frame at the documented condition,
the held peg's weight is compensated as a payload, and each stage's failures are named."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from lerobot_equicontact import geometry as geo  # noqa: E402
from lerobot_equicontact.envs.tasks.insert import SUCCESS_DEPTH_FRACTION  # noqa: E402
from lerobot_equicontact.reference.platform import HOLE_DEPTH  # noqa: E402

pytest.importorskip("mujoco")


def make_env(preset="flat_in_dist", steps=600, **kw):
    from lerobot_equicontact.envs import EquiContactEnv

    return EquiContactEnv(embodiment="floating", task="pick_place", cameras=(), preset=preset, max_episode_steps=steps, **kw)


def run_expert(env, seed, on_step=None):
    from lerobot_equicontact.envs.pick_place_expert import ScriptedPickPlaceExpert

    obs, info = env.reset(seed=seed)
    expert = ScriptedPickPlaceExpert(env)
    expert.reset()
    trace = [(obs, info)]
    while True:
        action = expert.act(obs)
        if on_step is not None:
            action = on_step(env, action)
        obs, _, term, trunc, info = env.step(action)
        trace.append((obs, info))
        if term or trunc:
            return trace


@pytest.mark.parametrize("preset", ["flat_in_dist", "tilted_30", "x90"])
def test_scripted_pick_then_place_inserts_the_free_peg(preset):
    env = make_env(preset)
    try:
        for seed in (0, 1) if preset == "flat_in_dist" else (0,):
            trace = run_expert(env, seed)
            obs, info = trace[-1]
            assert info["is_success"], (preset, seed, info["failure_reason"])
            assert info["stage"] == "place" and 0 < info["switch_step"] < len(trace) - 1
            assert info["peg_tip_depth"] >= SUCCESS_DEPTH_FRACTION * HOLE_DEPTH  # the free peg's tip, not the TCP
            stages = [float(o["stage"][0]) for o, _ in trace]
            assert stages[0] == 0.0 and stages[-1] == 1.0 and np.all(np.diff(stages) >= 0)  # 0 -> 1 once
    finally:
        env.close()


def test_reference_switches_from_the_grasp_frame_to_the_place_frame():
    env = make_env()
    try:
        trace = run_expert(env, 3)
        obs0, _ = trace[0]
        peg0 = env.task_impl.peg_start_pose
        np.testing.assert_allclose(geo.pos_rot6d_to_pose(obs0["reference_pose"].astype(np.float64)), peg0, atol=1e-6)
        k = next(i for i, (o, _) in enumerate(trace) if o["stage"][0] == 1.0)
        obs, info = trace[k]
        assert info["switch_step"] == k
        # the place frame puts the held peg's tip at the hole: H @ grasp^-1, with grasp = ee^-1 @ peg at the switch
        expected = env.platform_pose @ geo.se3_inverse(info["grasp"])
        np.testing.assert_allclose(geo.pos_rot6d_to_pose(obs["reference_pose"].astype(np.float64)), expected, atol=1e-6)
        # a real grasp: the peg sits a few mm off the TCP (the expert grasps 2 mm above the tip, then it slips)
        assert 0.0005 < np.linalg.norm(info["grasp"][:3, 3]) < 0.006
        ref_before = trace[k - 1][0]["reference_pose"]
        assert np.abs(ref_before - obs0["reference_pose"]).max() < 1e-6  # unchanged during the pick
    finally:
        env.close()


def test_noisy_provider_draws_new_noise_for_the_place_frame():
    env = make_env(reference="noisy", reference_noise=(0.01, 4.0))
    try:
        trace = run_expert(env, 5)
        k = next(i for i, (o, _) in enumerate(trace) if o["stage"][0] == 1.0)
        info = trace[k][1]
        pick_err = geo.se3_inverse(env.task_impl.peg_start_pose) @ geo.pos_rot6d_to_pose(trace[0][0]["reference_pose"].astype(np.float64))
        place_true = env.platform_pose @ geo.se3_inverse(info["grasp"])
        place_err = geo.se3_inverse(place_true) @ geo.pos_rot6d_to_pose(trace[k][0]["reference_pose"].astype(np.float64))
        for err in (pick_err, place_err):
            assert 1e-4 < np.abs(err[:3, 3]).max() <= 0.01 + 1e-6
        assert not np.allclose(pick_err, place_err, atol=1e-4)  # independent draws
    finally:
        env.close()


def test_held_peg_weight_is_compensated_as_payload_after_the_grasp():
    env = make_env()
    forces = []

    def record(env, action):
        if env.task_impl.stage == "place" and len(forces) < 12:
            d = env.data
            with_payload = np.linalg.norm(env.ft.external_wrench_tcp(d)[:3])
            mass, com = env.ft.payload
            env.ft.set_payload(0.0)
            without = np.linalg.norm(env.ft.external_wrench_tcp(d)[:3])
            env.ft.set_payload(mass, com)
            forces.append((with_payload, without, mass))
        return action

    try:
        run_expert(env, 2, on_step=record)
    finally:
        env.close()
    w, wo, mass = np.array(forces).T
    weight = mass[0] * 9.81
    assert weight > 1.0  # the 0.15 kg peg
    # the lifted peg in free space, once the switch's inertial transient (the lift stops, the place
    # stage starts moving) has decayed: no external force left; uncompensated, the F/T reads its weight
    assert np.all(w[6:] < 0.1 * weight), w
    np.testing.assert_allclose(wo[6:], weight, rtol=0.1)


def test_failure_reasons_name_the_stage():
    env = make_env(steps=40)
    try:
        obs, _ = env.reset(seed=0)
        hold = np.concatenate([geo.pose_to_pos_rot6d(env.ee_pose()), np.full(6, 1000.0), [0.0]]).astype(np.float32)
        for _ in range(40):
            obs, _, term, trunc, info = env.step(hold)
            if term or trunc:
                break
        assert trunc and info["failure_reason"] == "pick_timeout" and info["stage"] == "pick"
    finally:
        env.close()

    env = make_env(steps=400)

    def let_go(env, action):
        if env.task_impl.stage == "place":
            action = action.copy()
            action[-1] = 0.0  # open the gripper right after the switch
        return action

    try:
        obs, info = run_expert(env, 1, on_step=let_go)[-1]
        assert not info["is_success"] and info["failure_reason"] == "place_peg_dropped", info["failure_reason"]
    finally:
        env.close()


class _ExactObject:
    """A point-cloud provider that checks it was given its object's segmented cloud (the cloud lies on
    the object: within its extent of the true pose) and returns the true pose: the composition of the
    pick_place frames is then testable exactly."""

    needs_point_cloud = True

    def __init__(self, true_pose, extent):
        self.true_pose, self.extent, self.calls = true_pose, extent, 0

    def reset(self, seed=None):
        pass

    def estimate(self, scene):
        from lerobot_equicontact.reference import ReferenceEstimate

        pose = self.true_pose()
        assert scene.points is not None and len(scene.points) >= 30 and scene.nominal_pose is not None
        assert np.linalg.norm(scene.points - pose[:3, 3], axis=1).max() < self.extent
        self.calls += 1
        return ReferenceEstimate(pose=pose.copy())


def _exact_providers():
    from lerobot_equicontact.reference import ReferenceProvider

    holder = {}
    ReferenceProvider.register(_ExactObject)  # an ABC: the env accepts registered providers
    platform = _ExactObject(lambda: holder["env"].platform_pose, 0.2)  # the 18 cm board around the hole
    peg = _ExactObject(lambda: holder["env"].task_impl.peg_pose(), 0.1)  # the 9 cm peg from its tip
    return holder, platform, peg


def test_point_cloud_frames_are_composed_from_the_platform_and_the_held_peg():
    """With point-cloud providers the pick frame is the peg's estimate and the place frame
    ``H_est @ P_est^-1 @ ee``: with exact estimates exactly the true ``H @ grasp^-1``; each estimate
    sees only its object's pixels, and the errors land in ``info["reference_errors"]``."""
    holder, platform, peg = _exact_providers()
    env = make_env(reference=platform, peg_reference=peg)
    holder["env"] = env
    try:
        trace = run_expert(env, 3)
        np.testing.assert_allclose(geo.pos_rot6d_to_pose(trace[0][0]["reference_pose"].astype(np.float64)),
                                   env.task_impl.peg_start_pose, atol=1e-6)
        k = next(i for i, (o, _) in enumerate(trace) if o["stage"][0] == 1.0)
        obs, info = trace[k]
        from lerobot_equicontact.envs.tasks.pick_place import parallel_grasp

        ref = geo.pos_rot6d_to_pose(obs["reference_pose"].astype(np.float64))
        np.testing.assert_allclose(ref, env.platform_pose @ geo.se3_inverse(parallel_grasp(info["grasp"])), atol=1e-6)
        assert (platform.calls, peg.calls) == (1, 2)  # the peg at reset and held at the switch, the platform at the switch
        final = trace[-1][1]
        errors = final["reference_errors"]
        # the true grasp obeys the jaws' constraint: the place frame is the true H grasp^-1 within 0.05 mm / 0.1 deg
        assert len(errors) == 2 and errors[0] == (0.0, 0.0) and errors[1][0] < 0.05 and errors[1][1] < 0.1, errors
        assert [o for o, *_ in final["object_errors"]] == ["peg", "platform", "peg"]
        assert np.allclose([e[1:] for e in final["object_errors"]], 0.0, atol=1e-6)
        assert final["is_success"]
    finally:
        env.close()


def test_diffedf_models_of_platform_and_peg_run_in_the_env():
    """The real providers on the env's clouds (tiny untrained models, so only the plumbing is
    checked): the peg model gets the peg's segmented cloud at reset, its estimate is the
    observed reference frame, and its error against the true grasp frame is recorded."""
    torch = pytest.importorskip("torch")
    from lerobot_equicontact.reference.diffedf import DiffEDFModel, DiffEDFReference
    from lerobot_equicontact.reference.diffedf.config import object_config

    torch.manual_seed(0)
    tiny = dict(hidden_irreps="4x0e+2x1o", field_irreps="4x0e+2x1o", num_nodes=32, k_neighbors=6, k_query=6,
                radial_hidden=8, score_hidden=16, num_samples=4, num_steps=2, keep_best=2)
    platform = DiffEDFReference(DiffEDFModel(object_config("platform", **tiny)))
    peg = DiffEDFReference(DiffEDFModel(object_config("peg", **tiny)))
    env = make_env(reference=platform, peg_reference=peg)
    try:
        obs, info = env.reset(seed=0)
        ref = geo.pos_rot6d_to_pose(obs["reference_pose"].astype(np.float64))
        assert len(info["reference_errors"]) == 1
        mm, deg = info["reference_errors"][0]
        true = env.task_impl.peg_start_pose
        assert mm == pytest.approx(np.linalg.norm(ref[:3, 3] - true[:3, 3]) * 1000, abs=0.01)
        assert mm < 150 and 0 <= deg <= 180  # untrained, but started on the peg's cloud
    finally:
        env.close()


def test_parallel_grasp_keeps_only_what_the_jaws_leave_free():
    from lerobot_equicontact.envs.tasks.pick_place import parallel_grasp

    rng = np.random.default_rng(3)
    for _ in range(5):
        T = geo.make_pose(geo.so3_exp(rng.normal(scale=0.1, size=3)), rng.normal(scale=0.004, size=3))
        G = parallel_grasp(T)
        w = geo.so3_log(G[:3, :3])
        assert abs(G[1, 3]) < 1e-12 and abs(w[0]) < 1e-12 and abs(w[2]) < 1e-12  # centred, faces flat on the pads
        assert G[0, 3] == T[0, 3] and G[2, 3] == T[2, 3]  # along the pads and along the peg: measured
        assert w[1] == pytest.approx(geo.so3_log(T[:3, :3])[1])  # the pivot about the closing axis: measured
        np.testing.assert_allclose(parallel_grasp(G), G, atol=1e-12)  # a projection
    pivot = geo.make_pose(geo.rot_y(np.deg2rad(4.0)), np.array([0.002, 0.0, 0.003]))
    np.testing.assert_allclose(parallel_grasp(pivot), pivot, atol=1e-12)


def test_reference_errors_measure_a_wrong_estimate_up_to_the_square_symmetry():
    from lerobot_equicontact.reference.evaluation import reference_error

    rng = np.random.default_rng(0)
    true = geo.se3_exp(rng.normal(size=6))
    turned = true @ geo.make_pose(geo.rot_z(np.pi / 2), np.zeros(3))  # the same square frame
    assert np.allclose(reference_error(turned, true), 0.0, atol=1e-6)
    off = true @ geo.make_pose(geo.rot_x(np.deg2rad(3.0)), np.array([0.004, 0.0, 0.003]))
    mm, deg = reference_error(off, true)
    assert mm == pytest.approx(5.0, abs=1e-6) and deg == pytest.approx(3.0, abs=1e-6)


def test_pick_place_needs_the_peg_provider_with_point_clouds():
    from lerobot_equicontact.errors import UserError

    with pytest.raises(UserError, match="peg_reference: task='pick_place' estimates the free peg"):
        make_env(reference="registration")
    with pytest.raises(UserError, match="peg_reference: only used with a point-cloud reference"):
        make_env(reference="ground_truth", peg_reference="diffedf:./nowhere")
    with pytest.raises(UserError, match="only a Diff-EDF model estimates the free peg"):
        make_env(reference="registration", peg_reference="registration")


def test_env_config_checks_the_peg_reference_at_parse_time(tmp_path):
    from lerobot_equicontact.envs.configs import EquiContactEnvConfig
    from lerobot_equicontact.errors import UserError

    with pytest.raises(UserError, match="--env.peg_reference: task='insert' has no free peg"):
        EquiContactEnvConfig(reference="registration", peg_reference="diffedf:./x")
    with pytest.raises(UserError, match="--env.peg_reference"):
        EquiContactEnvConfig(task="pick_place", reference="registration", peg_reference=f"diffedf:{tmp_path}/missing")
    with pytest.raises(UserError, match="--env.reference: task='screw' needs a provider of its own"):
        EquiContactEnvConfig(task="screw", reference="registration")
