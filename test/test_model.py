"""Robot model: the centroidal quantities of paper sections II-III against independent
computations (pinocchio crba / centroidal momentum), and the URDF against its source."""
from __future__ import annotations

import numpy as np
import pytest

from spacebot.model import urdf_gen

from conftest import REPO


def _random_state(robot, rng):
    quat = rng.normal(size=4)
    gamma = rng.uniform(-1, 1, robot.vscmg.count) if robot.idx_v_gimbal.size else None
    q = robot.configuration(rng.normal(size=3), quat, rng.uniform(-1.5, 1.5, robot.n_arm),
                            gamma, None if gamma is None else rng.uniform(0, 6, gamma.size))
    v = rng.normal(scale=0.3, size=robot.nv)
    return q, v


def test_urdf_matches_description():
    """config/robot.urdf is exactly what config/robot_description.yaml generates."""
    assert urdf_gen.main(["--config", str(REPO / "config"), "--check"]) == 0


def test_mass_and_links(robot):
    """Total mass is Table 1's sum (the VSCMG masses are part of the base, eq. 65)."""
    assert robot.mass == pytest.approx(150 + 2.71 + 2.71 + 2.54 + 2.50 + 1.30 + 1.57 + 0.2)
    assert robot.n_arm == 7 and robot.n_int == 7 + 8


@pytest.mark.parametrize("seed", range(5))
def test_decoupling_eq13(robot, seed):
    """Gamma^-T M Gamma^-1 = blockdiag(m E, M*) (eq. 13): the translational block is m E
    with zero coupling, and M* (eq. 33) is its lower-right block. Tolerance 1e-10
    relative: two linear solves on a matrix with condition number ~1e4."""
    rng = np.random.default_rng(seed)
    q, _ = _random_state(robot, rng)
    c = robot.centroidal(q)
    Gi = np.linalg.inv(c.Gamma)
    T = Gi.T @ c.M @ Gi
    scale = np.abs(c.M).max()
    np.testing.assert_allclose(T[0:3, 0:3], c.m * np.eye(3), atol=1e-10 * scale)
    np.testing.assert_allclose(T[0:3, 3:], 0.0, atol=1e-10 * scale)
    np.testing.assert_allclose(T[3:, 3:], c.M_star, atol=1e-10 * scale)
    np.testing.assert_allclose(c.M_star, c.M_star.T, atol=1e-12 * scale)


@pytest.mark.parametrize("seed", range(5))
def test_angular_momentum_matches_pinocchio(robot, seed):
    """h_c = I_c (omega_b + Jw_bar qdot) equals pinocchio's centroidal angular momentum
    (rotated to C), and m v_c (eq. 9) its linear momentum."""
    rng = np.random.default_rng(100 + seed)
    q, v = _random_state(robot, rng)
    c = robot.centroidal(q)
    L_t, H_t = robot.momentum_world(q, v)
    h_c = c.I_c @ (v[3:6] + c.Jw_bar @ v[6:])
    np.testing.assert_allclose(h_c, c.R_tb.T @ H_t, rtol=1e-10, atol=1e-12)
    v_c = (c.Gamma @ v)[0:3]
    np.testing.assert_allclose(c.m * v_c, L_t, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(c.p_tc, robot.com(q), atol=1e-12)


def test_kinetic_energy_split(robot, rng):
    """T = 1/2 m v_c^2 + 1/2 w^T M* w (eq. A.8) equals pinocchio's kinetic energy."""
    q, v = _random_state(robot, rng)
    c = robot.centroidal(q)
    v_c = (c.Gamma @ v)[0:3]
    w = v[3:]
    T = 0.5 * c.m * v_c @ v_c + 0.5 * w @ c.M_star @ w
    assert T == pytest.approx(robot.kinetic_energy(q, v), rel=1e-11)


def test_vscmg_pyramid_momentum_cancels(robot):
    """With all gimbals at 0 and equal wheel speeds the pyramid's momentum is zero."""
    vs = robot.vscmg
    _, u_s, _ = vs.axes(np.zeros(vs.count))
    np.testing.assert_allclose(u_s.sum(axis=1), 0.0, atol=1e-15)
    g, s, t = vs.axes(np.array([0.3, -0.2, 0.1, 0.5]))
    for i in range(vs.count):   # right-handed orthonormal (s, t, g)
        np.testing.assert_allclose(np.cross(s[:, i], t[:, i]), g[:, i], atol=1e-15)


def test_packing_slices_select_the_index_sets(robot):
    """RobotModel packs q and nu through slices where its index sets are evenly spaced:
    each must select exactly its index set, in order (random index sets too), and the
    packed vectors carry every part at its pinocchio index."""
    from spacebot.model.robot import _as_slice
    rng = np.random.default_rng(5)
    a = np.arange(40.0)
    for _ in range(500):
        idx = np.sort(rng.choice(30, rng.integers(0, 6), replace=False)) if rng.random() < 0.5 else \
            np.arange(rng.integers(0, 10), 40, rng.integers(1, 4))[: rng.integers(0, 6)]
        assert np.array_equal(a[_as_slice(idx)], a[idx]), idx
    n, k = robot.n_arm, robot.idx_q_gimbal.size
    parts = [rng.normal(size=s) for s in (3, n, k, k)]
    q = robot.configuration(parts[0], [0.1, 0.2, 0.3, 0.9], parts[1], parts[2], parts[3])
    assert np.array_equal(q[robot.idx_q_arm], parts[1]) and np.array_equal(q[robot.idx_q_gimbal], parts[2])
    assert np.array_equal(q[robot.idx_q_wheel], parts[3]) and np.array_equal(q[0:3], parts[0])
    v_parts = [rng.normal(size=s) for s in (3, 3, n, k, k)]
    v = robot.velocity(*v_parts)
    for idx, part in zip((np.arange(3), np.arange(3, 6), robot.idx_v_arm, robot.idx_v_gimbal, robot.idx_v_wheel), v_parts):
        assert np.array_equal(v[idx], part)
    assert np.count_nonzero(q) == robot.nq and np.count_nonzero(v) == robot.nv     # nothing left unset


def test_quaternion_helpers_are_pinocchios_bit_for_bit():
    """model/jit_util.py's quaternion arithmetic (what the cores call instead of
    pinocchio's Quaternion, whose wrapping costs ~5 us a call) against pinocchio's own,
    bit for bit, over random unnormalised quaternions of many magnitudes: normalized,
    the product (Eigen's SSE2 kernel), the conjugate product, toRotationMatrix, and the
    callers' forms (RobotModel's R_tb, the stages' base position, the control law's
    attitude error, whose scalar part is made >= 0)."""
    import pinocchio as pin
    from spacebot.control.law import quaternion_error
    from spacebot.model.jit_util import quat_normalized, quat_product, quat_to_rotation
    from spacebot.model.robot import rotation_tb
    from spacebot.runner.stages import base_position
    rng = np.random.default_rng(12)
    for _ in range(20000):
        a, b = rng.normal(size=(2, 4)) * 10.0 ** rng.uniform(-3, 3, (2, 1))
        p = rng.normal(size=3)
        qa, qb = pin.Quaternion(a), pin.Quaternion(b)
        assert np.array_equal(quat_normalized(a), qa.normalized().coeffs())
        assert np.array_equal(quat_product(a, b), (qa * qb).coeffs())
        assert np.array_equal(quat_to_rotation(a), qa.toRotationMatrix())
        assert np.array_equal(rotation_tb(a), qa.normalized().toRotationMatrix())
        assert np.array_equal(base_position(a, p), -qa.toRotationMatrix() @ p)
        e = (qb.normalized().conjugate() * qa.normalized()).coeffs()
        e = -e if e[3] < 0.0 else e
        eps, eta = quaternion_error(a, b)
        assert np.array_equal(eps, e[0:3]) and eta == e[3]
    assert np.array_equal(quat_normalized(np.zeros(4)), np.zeros(4))     # Eigen leaves a zero one as it is
    for f in (quat_normalized, quat_to_rotation, lambda q: quat_product(q, np.ones(4)), lambda q: base_position(q, p)):
        with pytest.raises(ValueError, match="4 coefficients"):
            f(np.ones(3))                                                  # not read past its end


def test_norm_is_numpys_bit_for_bit():
    """model.robot.norm (the cores' fast path) gives np.linalg.norm's value exactly, for
    3- to 21-vectors over many magnitudes, and propagates NaN and inf as it does."""
    from spacebot.model.robot import norm
    rng = np.random.default_rng(4)
    for n in (3, 4, 7, 21):
        for _ in range(2000):
            v = rng.normal(size=n) * 10.0 ** rng.uniform(-8, 8)
            assert norm(v) == np.linalg.norm(v)
    assert np.isnan(norm(np.array([1.0, np.nan, 0.0]))) and norm(np.array([np.inf, 1.0, 0.0])) == np.inf


def test_centroidal_in_one_call_equals_its_steps(robot):
    """RobotModel.centroidal(q) (crba's upper triangle, the symmetric M, R_tb and the
    terms in one compiled call) equals the steps one at a time bit for bit: M is crba's
    upper triangle mirrored (numpy's indexing), R_tb pinocchio's normalized rotation, and
    the terms centroidal_terms' on them; read-only q as a node's messages give it. The
    controller's com_frame gives its quantities the same values."""
    import pinocchio as pin
    from spacebot.model.centroidal_kernel import centroidal_terms
    rng = np.random.default_rng(8)
    for _ in range(20):
        q, _ = _random_state(robot, rng)
        q.setflags(write=False)
        c = robot.centroidal(q)
        M = np.array(pin.crba(robot.model, robot.data, q))
        lower = np.tril_indices(robot.nv, -1)
        M[lower] = M.T[lower]
        assert np.array_equal(c.M, M) and np.array_equal(robot.mass_matrix(q), M)
        R = pin.Quaternion(q[3:7]).normalized().toRotationMatrix()
        assert np.array_equal(c.R_tb, R)
        want = centroidal_terms(np.ascontiguousarray(M), np.ascontiguousarray(R), np.array(q[0:3]))
        got = (c.m, c.p_tc, c.p_bc, c.Gamma, c.Jv_bar, c.Jw_bar, c.Mm_tilde, c.I_c, c.M_star)
        assert all(np.array_equal(g, w) for g, w in zip(got, want))
        d = robot.centroidal(q, M)          # (M given: the terms on it)
        assert all(np.array_equal(getattr(d, f), getattr(c, f)) for f in ("M", "R_tb", "Gamma", "M_star", "p_tc"))
        f = robot.com_frame(q)              # (the controller's part: the same values)
        assert all(np.array_equal(getattr(f, k), getattr(c, k)) for k in ("m", "p_tc", "p_bc", "R_tb", "Gamma", "Jv_bar"))
