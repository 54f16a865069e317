"""The SE(3) core: identities checked numerically on random transforms, numpy and torch."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from lerobot_equicontact import geometry as geo


def random_poses(rng, n):
    xi = rng.normal(size=(n, 6))
    xi[:, :3] *= 0.5
    return geo.se3_exp(xi)


def unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ---------------------------------------------------------------- hat / vee / exp / log


def test_hat_vee_round_trip(rng):
    w = rng.normal(size=(5, 3))
    xi = rng.normal(size=(5, 6))
    np.testing.assert_allclose(geo.vee(geo.hat(w)), w)
    np.testing.assert_allclose(geo.vee(geo.hat(xi)), xi)
    W = geo.hat(w)
    np.testing.assert_allclose(W, -np.swapaxes(W, -1, -2))
    # hat(w) x == w cross x
    x = rng.normal(size=(5, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", W, x), np.cross(w, x), atol=1e-12)


def test_so3_exp_matches_scipy(rng):
    w = rng.normal(size=(200, 3)) * 2
    np.testing.assert_allclose(geo.so3_exp(w), Rotation.from_rotvec(w).as_matrix(), atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-5, 1e-3, 0.5, 2.0, np.pi - 1e-3, np.pi - 1e-7, np.pi])
def test_so3_log_round_trip_including_near_zero_and_pi(rng, angle):
    axes = unit(rng, 64)
    R = geo.so3_exp(axes * angle)
    w = geo.so3_log(R)
    np.testing.assert_allclose(np.linalg.norm(w, axis=-1), angle, atol=1e-9)
    np.testing.assert_allclose(geo.so3_exp(w), R, atol=1e-9)
    if angle < np.pi - 1e-2:  # away from pi the vector itself is unique
        np.testing.assert_allclose(w, axes * angle, atol=1e-9)


def test_se3_exp_matches_pinocchio(rng):
    pin = pytest.importorskip("pinocchio")
    xi = rng.normal(size=(20, 6))
    g = geo.se3_exp(xi)
    for x, gi in zip(xi, g, strict=True):
        np.testing.assert_allclose(pin.exp6(pin.Motion(x)).homogeneous, gi, atol=1e-12)
        np.testing.assert_allclose(pin.log6(gi).vector, geo.se3_log(gi), atol=1e-9)


def test_se3_log_exp_round_trip(rng):
    xi = rng.normal(size=(500, 6))
    w = xi[:, 3:]
    xi[:, 3:] = w / np.linalg.norm(w, axis=-1, keepdims=True) * rng.uniform(0, np.pi - 1e-3, (500, 1))
    np.testing.assert_allclose(geo.se3_log(geo.se3_exp(xi)), xi, atol=1e-9)
    near_pi = xi.copy()
    near_pi[:, 3:] = unit(rng, 500) * (np.pi - 1e-8)
    g = geo.se3_exp(near_pi)
    np.testing.assert_allclose(geo.se3_exp(geo.se3_log(g)), g, atol=1e-9)


def test_inverse_and_adjoint_identities(rng):
    g = random_poses(rng, 50)
    h = random_poses(rng, 50)
    eye = np.broadcast_to(np.eye(4), g.shape)
    np.testing.assert_allclose(geo.se3_inverse(g) @ g, eye, atol=1e-12)
    xi = rng.normal(size=(50, 6))
    Ad = geo.adjoint(g)
    # hat(Ad_g xi) = g hat(xi) g^-1
    lhs = geo.hat(np.einsum("nij,nj->ni", Ad, xi))
    np.testing.assert_allclose(lhs, g @ geo.hat(xi) @ geo.se3_inverse(g), atol=1e-12)
    # Ad_{gh} = Ad_g Ad_h and Ad_{g^-1} = Ad_g^-1
    np.testing.assert_allclose(geo.adjoint(g @ h), Ad @ geo.adjoint(h), atol=1e-12)
    np.testing.assert_allclose(geo.adjoint(geo.se3_inverse(g)), np.linalg.inv(Ad), atol=1e-10)
    # g exp(xi) g^-1 = exp(Ad_g xi)
    np.testing.assert_allclose(
        g @ geo.se3_exp(xi) @ geo.se3_inverse(g), geo.se3_exp(np.einsum("nij,nj->ni", Ad, xi)), atol=1e-10
    )


def test_wrench_action_preserves_power(rng):
    """Ad_{g^-1}^T on wrenches is dual to Ad_g on twists: <g o F, Ad_g V> = <F, V>."""
    g = random_poses(rng, 30)
    F = rng.normal(size=(30, 6))
    V = rng.normal(size=(30, 6))
    gF = geo.act_on_wrench(g, F)
    AdV = np.einsum("nij,nj->ni", geo.adjoint(g), V)
    np.testing.assert_allclose(np.sum(gF * AdV, -1), np.sum(F * V, -1), atol=1e-10)


# ---------------------------------------------------------------- conversions


def test_quaternion_round_trip_and_order(rng):
    R = geo.so3_exp(rng.normal(size=(200, 3)) * 2)
    q = geo.matrix_to_quat(R)
    assert np.all(q[:, 3] >= 0)
    ref = Rotation.from_matrix(R).as_quat()  # scipy: (x, y, z, w)
    ref *= np.sign(ref[:, 3:4])
    np.testing.assert_allclose(q, ref, atol=1e-12)
    np.testing.assert_allclose(geo.quat_to_matrix(q), R, atol=1e-12)
    np.testing.assert_allclose(geo.quat_to_matrix(-q), R, atol=1e-12)  # sign flip: same rotation
    # 180-degree rotations (w = 0): Shepperd's method stays accurate
    R180 = geo.so3_exp(unit(rng, 50) * np.pi)
    np.testing.assert_allclose(geo.quat_to_matrix(geo.matrix_to_quat(R180)), R180, atol=1e-12)


def test_rot6d_round_trip_and_gram_schmidt(rng):
    R = geo.so3_exp(rng.normal(size=(100, 3)) * 2)
    r6 = geo.matrix_to_rot6d(R)
    np.testing.assert_allclose(r6[:, :3], R[:, :, 0])
    np.testing.assert_allclose(r6[:, 3:], R[:, :, 1])
    np.testing.assert_allclose(geo.rot6d_to_matrix(r6), R, atol=1e-12)
    # a perturbed 6D vector decodes to a proper rotation
    Rn = geo.rot6d_to_matrix(r6 + 0.05 * rng.normal(size=r6.shape))
    geo.check_rotation(Rn)
    with pytest.raises(ValueError, match="degenerate"):
        geo.rot6d_to_matrix(np.array([1.0, 0, 0, 2.0, 0, 0]))


def test_pose_layouts_round_trip(rng):
    g = random_poses(rng, 40)
    np.testing.assert_allclose(geo.pos_rot6d_to_pose(geo.pose_to_pos_rot6d(g)), g, atol=1e-12)
    np.testing.assert_allclose(geo.pos_rotvec_to_pose(geo.pose_to_pos_rotvec(g)), g, atol=1e-12)
    np.testing.assert_allclose(geo.pos_quat_to_pose(geo.pose_to_pos_quat(g)), g, atol=1e-12)
    assert geo.pose_to_pos_rot6d(g).shape == (40, 9)


def test_euler_matches_scipy(rng):
    a = rng.uniform(-np.pi, np.pi, size=(50, 3))
    np.testing.assert_allclose(geo.euler_xyz_to_matrix(a), Rotation.from_euler("xyz", a).as_matrix(), atol=1e-12)


# ---------------------------------------------------------------- GCEV and elastic wrench (Lemma 1)


def test_gcev_formula_and_left_invariance(rng):
    g, g_ref = random_poses(rng, 100), random_poses(rng, 100)
    g_l = random_poses(rng, 1)[0]
    e = geo.gcev(g, g_ref)
    R, p = g[:, :3, :3], g[:, :3, 3]
    Rr, pr = g_ref[:, :3, :3], g_ref[:, :3, 3]
    np.testing.assert_allclose(e[:, :3], np.einsum("nji,nj->ni", R, p - pr), atol=1e-12)
    M = np.swapaxes(Rr, -1, -2) @ R - np.swapaxes(R, -1, -2) @ Rr
    np.testing.assert_allclose(e[:, 3:], np.stack([M[:, 2, 1], M[:, 0, 2], M[:, 1, 0]], -1), atol=1e-12)
    np.testing.assert_allclose(geo.gcev(g_l @ g, g_l @ g_ref), e, atol=1e-10)
    # rotational part is 2 sin(theta) n of R_ref^T R
    w = geo.so3_log(np.swapaxes(Rr, -1, -2) @ R)
    th = np.linalg.norm(w, axis=-1, keepdims=True)
    np.testing.assert_allclose(e[:, 3:], 2 * np.sin(th) * w / th, atol=1e-10)
    np.testing.assert_allclose(geo.gcev(g, g), 0.0, atol=1e-12)


@pytest.mark.parametrize("full_gains", [False, True])
def test_elastic_wrench_left_invariance(rng, full_gains):
    g, g_d = random_poses(rng, 100), random_poses(rng, 100)
    if full_gains:
        A, B = rng.normal(size=(2, 3, 3))
        kp, kr = A @ A.T + 3 * np.eye(3), B @ B.T + 3 * np.eye(3)
    else:
        kp, kr = rng.uniform(100, 1500, 3), rng.uniform(100, 1500, 3)
    g_l = random_poses(rng, 1)[0]
    f = geo.elastic_wrench(g, g_d, kp, kr)
    np.testing.assert_allclose(geo.elastic_wrench(g_l @ g, g_l @ g_d, kp, kr), f, atol=1e-8 * np.abs(f).max())
    np.testing.assert_allclose(geo.elastic_wrench(g_d, g_d, kp, kr), 0.0, atol=1e-9)


def test_elastic_wrench_is_a_restoring_spring(rng):
    """Small displacement along the desired frame's x: f_p = R^T R_d Kp R_d^T dp points back."""
    g_d = random_poses(rng, 1)[0]
    kp = np.array([100.0, 200.0, 300.0])
    dp = 1e-3 * g_d[:3, 0]
    g = g_d.copy()
    g[:3, 3] += dp
    f = geo.elastic_wrench(g, g_d, kp, np.ones(3))
    np.testing.assert_allclose(f[:3], np.array([1e-3 * 100.0, 0, 0]), atol=1e-12)


def test_spatial_equivariance_of_wrench_proposition_2(rng):
    """Proposition 2: the body wrench f_G, mapped to the spatial frame, transforms as
    Ad_{g_l^-1}^T under a left move: f^s(g_l g, g_l g_d) = Ad_{g_l^-1}^T f^s(g, g_d),
    with f^s(g, g_d) = Ad_{g^-1}^T f_G(g, g_d)."""
    g, g_d = random_poses(rng, 50), random_poses(rng, 50)
    g_l = random_poses(rng, 1)[0]
    kp, kr = rng.uniform(100, 1000, 3), rng.uniform(100, 1000, 3)

    def spatial(g_, gd_):
        return geo.act_on_wrench(g_, geo.elastic_wrench(g_, gd_, kp, kr))

    lhs = spatial(g_l @ g, g_l @ g_d)
    rhs = geo.act_on_wrench(np.broadcast_to(g_l, g.shape), spatial(g, g_d))
    np.testing.assert_allclose(lhs, rhs, atol=1e-8 * np.abs(rhs).max())


# ---------------------------------------------------------------- numpy vs torch


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_torch_matches_numpy(rng, dtype):
    xi = rng.normal(size=(64, 6))
    g_np = geo.se3_exp(xi)
    g_t = geo.se3_exp(torch.tensor(xi, dtype=dtype))
    assert g_t.dtype == dtype
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    np.testing.assert_allclose(g_t.numpy(), g_np, atol=tol)
    g_ref = geo.se3_exp(rng.normal(size=(64, 6)))
    e_t = geo.gcev(torch.tensor(g_np, dtype=dtype), torch.tensor(g_ref, dtype=dtype))
    np.testing.assert_allclose(e_t.numpy(), geo.gcev(g_np, g_ref), atol=tol * 10)
    r6 = geo.pose_to_pos_rot6d(torch.tensor(g_np, dtype=dtype))
    np.testing.assert_allclose(r6.numpy(), geo.pose_to_pos_rot6d(g_np), atol=tol)
    q = geo.matrix_to_quat(torch.tensor(g_np[:, :3, :3], dtype=dtype))
    np.testing.assert_allclose(q.numpy(), geo.matrix_to_quat(g_np[:, :3, :3]), atol=tol * 10)
    lg = geo.se3_log(torch.tensor(g_np, dtype=torch.float64))
    np.testing.assert_allclose(lg.numpy(), geo.se3_log(g_np), atol=1e-9)


def test_torch_is_differentiable():
    xi = torch.tensor([[0.1, -0.2, 0.3, 0.4, 0.1, -0.3]], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: geo.se3_log(geo.se3_exp(x)), (xi,))
    g_ref = geo.se3_exp(torch.tensor([[0.0, 0.1, 0.0, 0.2, 0.0, 0.1]], dtype=torch.float64))
    assert torch.autograd.gradcheck(lambda x: geo.gcev(geo.se3_exp(x), g_ref), (xi,))
    # gradients stay finite at the identity (Taylor branches)
    zero = torch.zeros(1, 6, dtype=torch.float64, requires_grad=True)
    geo.se3_log(geo.se3_exp(zero)).sum().backward()
    assert torch.isfinite(zero.grad).all()


# ---------------------------------------------------------------- bad input


def test_bad_inputs_raise_clear_errors(rng):
    g = random_poses(rng, 3)
    bad_rot = g.copy()
    bad_rot[0, :3, :3] *= 1.1
    with pytest.raises(ValueError, match=r"^gcev: g \(rotation block\) is not orthonormal"):
        geo.gcev(bad_rot, g)
    nan = g.copy()
    nan[1, 0, 3] = np.nan
    with pytest.raises(ValueError, match="^gcev: g_ref contains NaN"):
        geo.gcev(g, nan)
    with pytest.raises(ValueError, match=r"^se3_inverse: g must have shape \(\.\.\., 4, 4\)"):
        geo.se3_inverse(np.eye(3))
    reflection = np.diag([1.0, 1.0, -1.0])
    with pytest.raises(ValueError, match="^so3_log: R has determinant -1"):
        geo.so3_log(reflection)
    with pytest.raises(ValueError, match="^hat: x must have shape"):
        geo.hat(np.zeros(4))
    with pytest.raises(ValueError, match="^quat_to_matrix: q is a zero quaternion"):
        geo.quat_to_matrix(np.zeros(4))
    with pytest.raises(ValueError, match="^elastic_wrench: kp must be"):
        geo.elastic_wrench(g, g, np.ones(4), np.ones(3))
    # the checks can be switched off for hot loops
    with geo.checks_disabled():
        geo.gcev(bad_rot, g)
    assert geo.checks_enabled()


@pytest.mark.parametrize("angle", [0.0, 1e-6, 0.7, 3.0, np.pi - 1e-6])
def test_single_pose_fast_paths_agree_with_batched_code(rng, angle):
    for n in unit(rng, 10):
        w = n * angle
        xi = np.r_[rng.normal(size=3), w]
        R = geo.so3_exp(w)
        np.testing.assert_allclose(R, geo.so3_exp(w[None])[0], atol=1e-12)
        np.testing.assert_allclose(geo.so3_exp(geo.so3_log(R)), R, atol=1e-9)
        np.testing.assert_allclose(geo.so3_log(R), geo.so3_log(R[None])[0], atol=1e-9)
        g = geo.se3_exp(xi)
        np.testing.assert_allclose(g, geo.se3_exp(xi[None])[0], atol=1e-12)
        np.testing.assert_allclose(geo.se3_inverse(g), geo.se3_inverse(g[None])[0], atol=1e-12)
        F, g_d, kp, kr = rng.normal(size=6), geo.se3_exp(rng.normal(size=6)), rng.uniform(1, 500, 3), rng.uniform(1, 50, 3)
        np.testing.assert_allclose(geo.act_on_wrench(g, F), geo.act_on_wrench(g[None], F[None])[0], atol=1e-12)
        np.testing.assert_allclose(geo.elastic_wrench(g, g_d, kp, kr), geo.elastic_wrench(g[None], g_d[None], kp[None], kr[None])[0],
                                   rtol=1e-12, atol=1e-9)


def test_wxyz_quaternions_match_mujoco(rng):
    """MuJoCo's (w, x, y, z) order: geometry's helpers agree with mju_mat2Quat / mju_quat2Mat."""
    mujoco = pytest.importorskip("mujoco")
    for _ in range(20):
        R = geo.quat_to_matrix(rng.normal(size=4))
        q = geo.matrix_to_quat_wxyz(R)
        ref = np.zeros(4)
        mujoco.mju_mat2Quat(ref, R.reshape(-1))
        np.testing.assert_allclose(q * np.sign(q[0]), ref * np.sign(ref[0]), atol=1e-12)
        M = np.zeros(9)
        mujoco.mju_quat2Mat(M, ref)
        np.testing.assert_allclose(geo.quat_wxyz_to_matrix(ref), M.reshape(3, 3), atol=1e-12)
    batch = geo.quat_to_matrix(rng.normal(size=(5, 4)))
    np.testing.assert_allclose(geo.quat_wxyz_to_matrix(geo.matrix_to_quat_wxyz(batch)), batch, atol=1e-12)
