"""Contact isolation over the episode (issue 4): the link surfaces, the compiled episode
likelihood against its direct definition, its derivatives, its Gauss-Newton search, and
proximal contacts isolated without noise."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from spacebot.model.robot import skew
from spacebot.observer.isolation import Isolator, IsolatorParams, Surfaces, link_geometries
from spacebot.runner.sim import Simulation
from spacebot.scenario import load_scenario

from conftest import REPO


@pytest.fixture(scope="module")
def iso(cfg, robot):
    return Isolator(robot, IsolatorParams.from_config(cfg, robot.n_arm))


def _inside(geo, p):
    d = p - geo.center
    if geo.kind == "cylinder":
        return np.hypot(d[0], d[1]) < geo.radius and abs(d[2]) < geo.length / 2
    return bool(np.all(np.abs(d) < geo.half))


def test_surfaces_project_frame_entry(robot, rng):
    """Projected points lie on the surface that can be hit and are fixed points of the
    projection; normals and tangents are orthonormal; an entry point lies on its line
    and on the surface, the line is outside the solid just before it and inside after."""
    geoms = link_geometries(robot)
    links = list(geoms)
    S = Surfaces([geoms[l] for l in links])
    P = S.project(rng.normal(scale=0.4, size=(len(links), 50, 3)))
    np.testing.assert_allclose(S.project(P), P, atol=1e-12)
    n, T = S.frame(P)
    for i, l in enumerate(links):
        g = geoms[l]
        d = P[i] - g.center
        if g.kind == "cylinder":
            np.testing.assert_allclose(np.hypot(d[:, 0], d[:, 1]), g.radius, atol=1e-12)
            assert np.all(np.abs(d[:, 2]) <= g.length / 2 + 1e-12)
        else:
            np.testing.assert_allclose(np.max(np.abs(d) / g.half, axis=1), 1.0, atol=1e-12)
    B = np.concatenate([n[..., None], T], axis=-1)                  # (L, k, 3, 3)
    np.testing.assert_allclose(B.swapaxes(-1, -2) @ B, np.broadcast_to(np.eye(3), B.shape), atol=1e-12)
    hits = 0
    for _ in range(40):
        # lines through a point inside each solid, random directions
        O = np.stack([geoms[l].center + 0.3 * rng.uniform(-1, 1, 3) * (geoms[l].half if geoms[l].kind == "box"
                      else np.r_[geoms[l].radius, geoms[l].radius, geoms[l].length / 2]) for l in links])
        Dv = rng.normal(size=(len(links), 3))
        Dv /= np.linalg.norm(Dv, axis=1, keepdims=True)
        start = O - 2.0 * Dv
        E, hit = S.entry(start, Dv)
        assert hit.all()
        for i, l in enumerate(links):
            t = (E[i] - start[i]) @ Dv[i]
            np.testing.assert_allclose(E[i], start[i] + t * Dv[i], atol=1e-12)
            assert not _inside(geoms[l], E[i] - 1e-6 * Dv[i]) and _inside(geoms[l], E[i] + 1e-6 * Dv[i])
            hits += 1
    assert hits == 40 * len(links)
    # a line that misses gives a surface point
    E, hit = S.entry(np.stack([g.center + np.r_[2.0, 2.0, 0.0] for g in geoms.values()]),
                     np.tile([0.0, 0.0, 1.0], (len(links), 1)))
    assert not hit.any()
    np.testing.assert_allclose(S.project(E[:, None])[:, 0], E, atol=1e-12)


def _random_episode(iso, rng, n_samples=12):
    """Feed the episode buffer random whitened samples (the algebra does not care where
    they come from); returns them for the direct evaluation."""
    iso.reset()
    L, m = len(iso.links), iso.rows.size
    samples = []
    for k in range(n_samples):
        Af, Am, b = rng.normal(size=(L, m, 3)), rng.normal(size=(L, m, 3)), rng.normal(size=m)
        R = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(L)])
        R *= np.sign(np.linalg.det(R))[:, None, None]
        iso._ep.add(0.025 * k, 0.025, Af, Am, b, R)
        samples.append((Af, Am, b, R))
    return samples


def _direct(samples, i, p, n_out):
    """D and push from the definition: per sample, the world-aligned map of a pure force
    at p, A = Af + Am [R p]^, solved by lstsq."""
    D, push = 0.0, 0.0
    for Af, Am, b, R in samples:
        A = Af[i] + Am[i] @ skew(R[i] @ p)
        f, *_ = np.linalg.lstsq(A, b, rcond=None)
        D += float(np.sum((A @ f - b) ** 2))
        push += float(n_out @ (R[i].T @ f))
    return D, push


def test_episode_cost_matches_its_definition(iso, rng):
    """The compiled polynomial (Gram) form of D_L and push equals the direct
    least-squares definition at random surface points, to 1e-9 relative."""
    samples = _random_episode(iso, rng)
    P = iso.surfaces.project(rng.normal(scale=0.3, size=(len(iso.links), 3, 3)))
    D, push = iso._episode_eval(P)
    n = iso.surfaces.normals(P)
    for i in range(len(iso.links)):
        for j in range(3):
            d_ref, p_ref = _direct(samples, i, P[i, j], n[i, j])
            assert D[i, j] == pytest.approx(d_ref, rel=1e-9)
            assert push[i, j] == pytest.approx(p_ref, rel=1e-9, abs=1e-9)


def test_episode_gradient_and_gauss_newton(iso, rng):
    """The gradient along the surface tangents equals central finite differences of D;
    the Gauss-Newton matrix is symmetric positive semi-definite; and on noise-free
    samples of a fixed point (force changing per sample) repeated steps converge to that
    point within 1e-6 m from 2 cm away, with D -> 0."""
    _random_episode(iso, rng)
    # interior points of the faces: central differences stay on one face
    P = iso.surfaces.project(rng.normal(scale=0.3, size=(len(iso.links), 1, 3)))
    c = iso.surfaces.center
    P = iso.surfaces.project(c[:, None] + 0.6 * (P - c[:, None]) + 1e-3 * rng.normal(size=P.shape))
    n, T = iso.surfaces.frame(P)
    D, _, g, H = iso._episode_eval(P, derivatives=True)
    h = 1e-6
    for t in range(2):
        Dp, _ = iso._episode_eval(iso.surfaces.project(P + h * T[..., t]))
        Dm, _ = iso._episode_eval(iso.surfaces.project(P - h * T[..., t]))
        np.testing.assert_allclose(g[:, 0, t], (Dp - Dm)[:, 0] / (2 * h), rtol=1e-4, atol=1e-6 * np.abs(D).max())
    np.testing.assert_allclose(H, H.swapaxes(-1, -2), rtol=1e-12, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(H) >= -1e-9 * np.abs(H).max())

    # noise-free: b = A(p*) f_k exactly at a point p* of each link
    iso.reset()
    L, m = len(iso.links), iso.rows.size
    p_true = iso.surfaces.project(c[:, None] + np.array([0.03, -0.02, 0.01]) * np.r_[1, 1, 1])[:, 0]
    n_true = iso.surfaces.normals(p_true[:, None])[:, 0]
    for k in range(15):
        Af, Am = rng.normal(size=(L, m, 3)), rng.normal(size=(L, m, 3))
        R = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(L)])
        R *= np.sign(np.linalg.det(R))[:, None, None]
        i = 0                              # one shared b: its link is link i; others just fit worse
        f_l = -(3.0 + k) * n_true[i] + rng.normal(size=3)        # pushes in
        b = (Af[i] @ R[i] + Am[i] @ R[i] @ skew(p_true[i])) @ f_l
        iso._ep.add(0.025 * k, 0.025, Af, Am, b, R)
    _, T0 = iso.surfaces.frame(p_true[:, None])
    start = iso.surfaces.project(p_true[:, None] + 0.02 * T0[..., 0])[:, 0]
    iso._points = start.copy()
    for _ in range(30):
        D_per = iso._episode_step(start)
    assert np.linalg.norm(iso._points[0] - p_true[0]) < 1e-6
    assert D_per[0] < 1e-12 and np.argmin(D_per) == 0


def test_whitening_inverts_the_residual_covariance(iso, robot, rng):
    """The compiled whitening W of Sigma = diag(residual_sigma^2) + thrust_sigma^2 G G^T
    (G: the thrusters' columns in [m_ext_c; tau*], built here with numpy from the
    thrusters' unit wrenches) is lower triangular with W Sigma W^T = E, i.e. numpy's
    inverse Cholesky factor."""
    q = robot.configuration(rng.normal(size=3), rng.normal(size=4), rng.uniform(-1.0, 1.0, robot.n_arm))
    ct = robot.com_terms(q, robot.mass_matrix(q))
    _, p_bc, _, Jv_bar = ct
    D = iso.p.thruster_wrench_b
    G = np.vstack([D[3:6] - skew(p_bc) @ D[0:3], -Jv_bar[:, iso.arm - 6].T @ D[0:3]])
    Sigma = np.diag(iso.p.residual_sigma ** 2) + iso.p.thrust_sigma ** 2 * (G @ G.T)
    assert iso.p.thrust_sigma > 0.0
    W = iso._whitening(ct)
    np.testing.assert_allclose(np.triu(W, 1), 0.0, atol=0.0)
    np.testing.assert_allclose(W @ Sigma @ W.T, np.eye(Sigma.shape[0]), atol=1e-10)
    np.testing.assert_allclose(W, np.linalg.inv(np.linalg.cholesky(Sigma)), rtol=1e-9, atol=1e-9 * np.abs(W).max())
    # with the f_ext_t rows (T) in front: a deviation enters them as R_tb d_i
    sig_f = np.array([2.0, 2.5, 3.0])
    G_f = np.vstack([ct[2] @ D[0:3], G])
    Sigma_f = np.diag(np.r_[sig_f, iso.p.residual_sigma] ** 2) + iso.p.thrust_sigma ** 2 * (G_f @ G_f.T)
    iso_f = Isolator(robot, dataclasses.replace(iso.p, force_sigma=sig_f, force_rows="filtered"))
    W_f = iso_f._whitening(ct, episode=True)
    np.testing.assert_allclose(W_f @ Sigma_f @ W_f.T, np.eye(Sigma_f.shape[0]), atol=1e-10)


def test_candidate_lines_match_eqs_25_to_30(iso, robot, rng):
    """The compiled per-sample candidates (eq. 27 wrench, eqs. 28-29 line and entry
    point, eq. 30 delta) equal their numpy forms: lstsq of the whitened map, the line's
    entry from Surfaces.entry, the whitened residual of a pure force there; and a map with
    a dead column is flagged rank-deficient with the minimum-norm solution (pinv)."""
    from spacebot.observer.episode_kernel import candidate_lines
    L, m = len(iso.links), iso.rows.size
    A_os = rng.normal(size=(L, m, 6))
    A_os[-1, :, 4] = 0.0                       # the last candidate cannot see a moment about y
    W = np.tril(rng.normal(size=(m, m))) + 5.0 * np.eye(m)
    r = rng.normal(size=m)
    Rs = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(L)])
    Rs *= np.sign(np.linalg.det(Rs))[:, None, None]
    S = iso.surfaces
    F, ok, p_ls, entries, hit, delta = candidate_lines(A_os, W, r, Rs, 1e-6, S.kind, S.center, S.radius,
                                                       S.hl, S.half)
    assert ok[:-1].all() and not ok[-1]
    for i in range(L):
        F_ref = np.linalg.pinv(W @ A_os[i], rcond=1e-6) @ (W @ r)
        np.testing.assert_allclose(F[i], F_ref, rtol=1e-9, atol=1e-12)
    f, mo = F[:, 0:3], F[:, 3:6]
    u = f / np.linalg.norm(f, axis=1)[:, None]
    s_perp = np.cross(f, mo) / np.sum(f ** 2, axis=1)[:, None]
    E_ref, hit_ref = S.entry(np.einsum("lji,lj->li", Rs, s_perp), np.einsum("lji,lj->li", Rs, u))
    np.testing.assert_allclose(p_ls, E_ref, atol=1e-12)
    np.testing.assert_array_equal(hit, hit_ref)
    np.testing.assert_allclose(entries, S.project(E_ref[:, None])[:, 0], atol=1e-12)
    for i in range(L):
        rw = Rs[i] @ p_ls[i]
        pred = A_os[i] @ np.r_[f[i], np.cross(rw, f[i])]
        assert delta[i] == pytest.approx(np.linalg.norm(W @ (pred - r)), rel=1e-10)


@pytest.mark.parametrize("link, point, force", [
    ("base_link", [0.6, 0.1, -0.2], [-8.0, 1.0, 2.0]),         # +x face, pushed in
    ("link1", [0.0, 0.04, 0.12], [3.0, -6.0, 1.5]),             # inward, tangential and axial parts
    ("link2", [-0.04, 0.0, 0.05], [7.0, 2.0, -1.0]),
])
@pytest.mark.parametrize("f_rows", [None, "filtered", "period_mean"])
def test_proximal_contacts_without_noise(cfg, link, point, force, f_rows):
    """Noise and non-idealities off, hold: a contact on the base or the first arm links
    (short lever arms; the paper's per-sample choice has only its line of action) is
    isolated on the right link within 2 mm once 0.25 s of evidence is in, without the
    f_ext_t rows in the episode likelihood and with either kind of them."""
    sc = dataclasses.replace(load_scenario(REPO / "config/scenarios/observer_validation.yaml"),
                             noise=False, actuator_nonidealities=False, duration=2.2)
    c0 = sc.applied_forces[0]
    sc = dataclasses.replace(sc, applied_forces=(dataclasses.replace(
        c0, link=link, point=np.array(point), force=np.array(force), frame="link", start=1.0, duration=1.0),))
    sim = Simulation(cfg, sc)
    core = sim.pipeline.isolator.core
    sim.pipeline.isolator.core = Isolator(core.robot, dataclasses.replace(
        core.p, force_sigma=np.full(3, 2.0) if f_rows else None, force_rows=f_rows or "filtered"))
    sim.keep_outputs = True
    sim.run()
    robot = sim.pipeline.robot
    n_checked = 0
    for tr, o in sim.outputs:
        t = tr.t_ns * 1e-9
        if 1.3 <= t <= 2.0 and o.contact is not None and o.contact.valid:
            assert o.contact.link == link, t
            X = robot.link_placements(robot.configuration(tr.p_tb, tr.quat_tb, tr.q, tr.gamma))[link]
            assert np.linalg.norm(X.act(o.contact.point_link) - tr.contacts[0].point_world) <= 0.002, t
            n_checked += 1
    assert n_checked > 100


def _link3_push(robot, iso):
    """A fixed configuration and a 10 N push on link3's surface: (q, link, p_link, f)."""
    q = robot.configuration(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.3, -0.5, 0.2, 1.1, -0.4, 0.6, 0.1]),
                            np.zeros(robot.idx_q_gimbal.size) if robot.idx_q_gimbal.size else None)
    link, f = "link3", np.array([4.0, -9.0, 3.0])
    geo = link_geometries(robot)[link]
    p_l = iso.surfaces.project(np.tile(geo.center + np.array([geo.radius, 0.0, 0.02]), (len(iso.links), 1, 1)))[
        iso.links.index(link), 0]
    return q, link, p_l, f


@pytest.mark.parametrize("f_rows", [False, True])
def test_cramer_rao_bound_matches_the_episode_curvature(cfg, robot, f_rows):
    """The sweep's Cramer-Rao bound (pinocchio maps, finite differences on the surface)
    equals the one read from the isolator's own Gauss-Newton matrix (compiled Gram
    polynomials) on a noise-free episode of one fixed point and force: with W =
    diag(1 / residual_sigma), H / 2 sums each kept sample's Fisher information, and the
    innovations of n raw samples carry n (1 - a) / (1 + a) times one filtered sample's.
    It also falls as 1 / sqrt(n). With the f_ext_t rows in the episode (f_rows) both
    count them, and the bound is lower."""
    from spacebot.runner.sweeps import isolation_crb
    p = dataclasses.replace(IsolatorParams.from_config(cfg, robot.n_arm), thrust_sigma=0.0,
                            force_sigma=np.array([2.0, 2.5, 3.0]) if f_rows else None, force_rows="filtered")
    iso = Isolator(robot, p)
    q, link, p_l, f = _link3_push(robot, iso)
    r = iso.force_map(q, link, p_l) @ f
    for k in range(41):                      # 0.2 s at 200 Hz: one sample kept every 25 ms
        iso.isolate(q, r[:3], r[3:], t_ns=k * 5_000_000, f_ext_t=f)       # (f_ext_t = f, eq. 12)
    n_kept = iso._ep.count
    P = np.tile(p_l, (len(iso.links), 1, 1))
    _, _, _, H = iso._episode_eval(P, derivatives=True)
    a = np.exp(-20.0 * 0.005)
    n = 50
    info = H[iso.links.index(link), 0] / 2 / n_kept * n * (1 - a) / (1 + a)
    crb_gn = float(np.sqrt(np.trace(np.linalg.inv(info))))
    rows = iso.ep_rows.size
    crb = isolation_crb(iso, q, link, p_l, f, n, np.full(rows, a))
    assert crb == pytest.approx(crb_gn, rel=1e-4)
    assert isolation_crb(iso, q, link, p_l, f, 4 * n, np.full(rows, a)) == pytest.approx(crb / 2, rel=1e-9)
    if f_rows:
        assert rows == 3 + 3 + robot.n_arm
        without = Isolator(robot, dataclasses.replace(p, force_sigma=None))
        assert crb < isolation_crb(without, q, link, p_l, f, n, np.full(3 + robot.n_arm, a))


def test_cramer_rao_bound_with_period_means(cfg, robot):
    """With f_ext_t_rows: period_mean the bound counts the PWM-period means as direct
    measurements of the force: none gives the bound without f_ext_t; each adds
    diag(1 / force_sigma^2) to the force information, so the bound falls with their
    number, towards the bound of a known force."""
    from spacebot.runner.sweeps import isolation_crb
    p = dataclasses.replace(IsolatorParams.from_config(cfg, robot.n_arm), thrust_sigma=0.0,
                            force_sigma=np.full(3, 0.75), force_rows="period_mean")
    iso = Isolator(robot, p)
    without = Isolator(robot, dataclasses.replace(p, force_sigma=None))
    assert iso.nf == 3 and iso.nf_lagged == 0
    q, link, p_l, f = _link3_push(robot, iso)
    a = np.full(3 + robot.n_arm, np.exp(-20.0 * 0.005))
    n = 50
    b0 = isolation_crb(without, q, link, p_l, f, n, a)
    bs = [isolation_crb(iso, q, link, p_l, f, n, a, k) for k in (0, 1, 5, 25, 10**9)]
    assert bs[0] == pytest.approx(b0, rel=1e-12)
    assert all(x > y for x, y in zip(bs, bs[1:]))
    # a known force: the information of u alone
    h = 1e-6
    _, T = iso.surfaces.frame(np.tile(p_l, (len(iso.links), 1, 1)))
    t = T[iso.links.index(link), 0]
    sig = iso.p.residual_sigma * np.sqrt((1 + a) / (1 - a))
    Gu = np.column_stack([(iso.force_map(q, link, p_l + h * t[:, j]) - iso.force_map(q, link, p_l - h * t[:, j])) @ f
                          / (2 * h) for j in range(2)]) / sig[:, None]
    assert bs[-1] == pytest.approx(float(np.sqrt(np.trace(np.linalg.inv(n * Gu.T @ Gu)))), rel=1e-5)


@pytest.mark.parametrize("link, n_sigma", [("link1", 0.15), ("link3", 1.0)])
def test_force_estimate_with_the_period_mean(cfg, robot, link, n_sigma):
    """force_estimate sample_and_period_mean: the reported force is the weighted least
    squares of this sample's m_ext_c and tau* rows and the newest f_ext_t period mean
    (rows diag(1 / force_sigma)), checked against scipy's lstsq on the stacked system.
    A steady push whose moment and joint rows carry an error of n_sigma sigma, f_ext_t
    exact: the isolation is the same either way (right link), with the period mean the
    force is closer to the truth than the paper's sample-only estimate, and before the
    first period mean the two are the same. (On link1, a short lever arm, this
    persistent error pattern at 0.3 sigma already moves the isolation off the link.)"""
    from scipy.linalg import lstsq
    p = dataclasses.replace(IsolatorParams.from_config(cfg, robot.n_arm), thrust_sigma=0.0,
                            force_bias_window=None)
    assert p.force_rows == "period_mean"
    fused, plain = (Isolator(robot, dataclasses.replace(p, force_estimate=fe))
                    for fe in ("sample_and_period_mean", "sample"))
    q, _, _, f = _link3_push(robot, fused)
    geo = link_geometries(robot)[link]
    i = fused.links.index(link)
    p_l = fused.surfaces.project(np.tile(geo.center + np.array([geo.radius, 0.0, 0.01]),
                                         (len(fused.links), 1, 1)))[i, 0]
    f = -fused.surfaces.normals(np.tile(p_l, (len(fused.links), 1, 1)))[i, 0] * 8.0 + np.array([1.0, -0.5, 0.8])
    A = fused.force_map(q, link, p_l)
    err = n_sigma * p.residual_sigma * np.where(np.arange(A.shape[0]) % 2, 1.0, -1.0)
    r = A @ f + err
    before = None
    for k in range(60):          # 0.3 s: the first period mean comes at the second PWM start
        t_ns = k * 5_000_000
        cf, cp = (iso.isolate(q, r[:3], r[3:], t_ns=t_ns, f_ext_t=f) for iso in (fused, plain))
        if fused._f_mean is None:
            np.testing.assert_array_equal(cf.force_world, cp.force_world)
            np.testing.assert_array_equal(cf.force_covariance, cp.force_covariance)
            assert cf.force_period_means == 0
            before = k
    assert before is not None and before < 59
    assert cf.link == cp.link == link
    np.testing.assert_array_equal(cf.point_link, cp.point_link)
    np.testing.assert_allclose(fused._f_mean, f, atol=1e-9)      # steady: the mean is the force
    # the stacked weighted system at the isolated point (the rise of a steady residual: 1)
    A_p = fused.force_map(q, link, cf.point_link)
    W = np.diag(1.0 / p.residual_sigma)
    M = np.vstack([W @ A_p, np.diag(1.0 / p.force_sigma)])
    b = np.r_[W @ r, f / p.force_sigma]
    np.testing.assert_allclose(cf.force_world, lstsq(M, b)[0], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(cp.force_world, lstsq(W @ A_p, W @ r)[0], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(cf.f_hat_t, cf.force_world)
    assert np.linalg.norm(cf.force_world - f) < np.linalg.norm(cp.force_world - f)
    # the reported covariance: the stacked whitened system's (M^T M)^-1, scipy's pinv; the
    # period mean's rows only tighten it, and the count says it is in
    from scipy.linalg import pinv
    np.testing.assert_allclose(cf.force_covariance, pinv(M) @ pinv(M).T, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cp.force_covariance, pinv(W @ A_p) @ pinv(W @ A_p).T, rtol=1e-9, atol=1e-12)
    assert (np.linalg.eigvalsh(cp.force_covariance - cf.force_covariance) > 0).all()
    assert cf.force_period_means == cp.force_period_means == fused.f_periods >= 1
    assert cf.force_period_means_kept and cp.force_period_means_kept and cf.period_means_for_latch >= 1


def test_force_estimate_without_period_means_is_the_samples(cfg, robot):
    """With f_ext_t_rows: filtered (or no f_ext_t rows) the episode has no period mean,
    so sample_and_period_mean reports what sample does, bit for bit, and the estimate
    says it keeps no period means (force_period_means_kept: the mode switcher's latch
    does not wait for one), as with period_mean rows but per-sample isolation
    (episode_window 0); a name that is neither is refused."""
    p = dataclasses.replace(IsolatorParams.from_config(cfg, robot.n_arm), force_rows="filtered")
    fused, plain = (Isolator(robot, dataclasses.replace(p, force_estimate=fe))
                    for fe in ("sample_and_period_mean", "sample"))
    q, link, p_l, f = _link3_push(robot, fused)
    r = fused.force_map(q, link, p_l) @ f + 0.01
    for k in range(30):
        cf, cp = (iso.isolate(q, r[:3], r[3:], t_ns=k * 5_000_000, f_ext_t=f + 0.3) for iso in (fused, plain))
        np.testing.assert_array_equal(cf.force_world, cp.force_world)
        assert cf.force_period_means == 0 and not cf.force_period_means_kept and cf.period_means_for_latch is None
    assert cf.link == link
    per_sample = Isolator(robot, dataclasses.replace(p, force_rows="period_mean", episode_window=0.0))
    assert not per_sample.keeps_period_means
    assert not per_sample.isolate(q, r[:3], r[3:], t_ns=0, f_ext_t=f).force_period_means_kept
    with pytest.raises(ValueError, match="force_estimate must be one of"):
        Isolator(robot, dataclasses.replace(p, force_estimate="mean"))


def test_period_means_recover_the_mean_force(cfg, rng):
    """_PeriodMeans inverts the observer's exact filter (eq. 21), each component by its
    own gain: fed r_k = a r_{k-1} + (1 - a) x_k, it returns at each PWM start the mean of
    x over the period just ended (ticks j N + 1 .. j N + N), exactly, except for a period
    holding a camera tick (TimeParams.is_slow_sample: its velocity update steps f_ext_t)
    or a missing tick."""
    from spacebot.observer.isolation import _PeriodMeans
    from spacebot.timing import TimeParams
    tp = TimeParams.from_config(cfg)
    N = 10
    gain = np.array([20.0, 20.0, 20.0, 15.0, 30.0])
    pm = _PeriodMeans(gain, tp, N)
    a = np.exp(-gain * tp.tick)
    x = rng.normal(scale=3.0, size=(301, 5)) + np.array([5.0, -2.0, 1.0, 0.5, -0.3])
    r = np.zeros(5)
    got = {}
    for k in range(1, 301):
        r = a * r + (1.0 - a) * x[k]
        if k == 105:
            continue                       # a dropped sample
        out = pm.add(k * tp.tick_ns, r)
        if out is not None:
            assert k % N == 0
            got[k // N - 1] = out
    slow = [j for j in range(30) if any(tp.is_slow_sample(k) for k in range(j * N + 1, j * N + N + 1))]
    assert slow == [6, 13, 19, 26]
    expected = set(range(1, 30)) - set(slow) - {10}          # period 0 has no tick before its first
    assert set(got) == expected
    for j in expected:
        np.testing.assert_allclose(got[j], x[j * N + 1:j * N + N + 1].mean(axis=0), rtol=1e-9, atol=1e-9)


def test_f_ext_t_bias_is_taken_from_before_the_alarm(cfg, robot):
    """period_mean with a bias window: f_ext_t carrying a constant bias b (the velocity
    filter's accelerometer bias) before and during a steady push, the bias is the mean of
    the quiet period means in the window, and taking it off places the point on the
    truth; with the bias kept (no window) the same episode is pulled off it."""
    p = dataclasses.replace(IsolatorParams.from_config(cfg, robot.n_arm), thrust_sigma=0.0)
    assert p.force_rows == "period_mean" and p.force_bias_window == (0.6, 0.1)
    b = np.array([0.4, -0.45, 0.35])
    err = {}
    for window in ((0.6, 0.1), None):
        iso = Isolator(robot, dataclasses.replace(p, force_bias_window=window))
        q, link, p_l, _ = _link3_push(robot, iso)
        # 8 N into the surface and 2 N along the link (a point the force would pull is refused)
        n_out = iso.surfaces.normals(np.tile(p_l, (len(iso.links), 1, 1)))[iso.links.index(link), 0]
        f = robot.link_placements(q)[link].rotation @ (-8.0 * n_out + np.array([0.0, 0.0, 2.0]))
        r = iso.force_map(q, link, p_l) @ f
        tick = iso.p.time.tick_ns
        for k in range(1, 201):                      # 1 s without a contact
            iso.observe_quiet(k * tick, b)
        for k in range(201, 301):                    # 0.5 s of a steady push
            est = iso.isolate(q, r[:3], r[3:], t_ns=k * tick, f_ext_t=f + b)
        X = iso.data.oMi[robot.link_joint[link]]
        err[window] = np.linalg.norm(X.act(est.point_link) - X.act(p_l))
        assert est.link == link
        if window:
            np.testing.assert_allclose(iso.f_bias, b, atol=1e-9)
        else:
            assert np.all(iso.f_bias == 0.0)
    assert err[(0.6, 0.1)] < 1e-6 and err[None] > 2e-3


@pytest.mark.parametrize("lagged", [True, False])
def test_lagged_maps_remove_the_bias_of_a_moving_robot(cfg, lagged):
    """Noise and non-idealities off, hold: an 18 N push on link 5 (contact 16 of the
    seed-1 isolation sweep) makes the robot recoil during the contact, and the filtered
    residual lags the current force maps by ~d(J^T f)/dt / K. With the maps low-passed as
    the residual is (episode_lagged_maps, the default) the point is within 1 mm of the
    truth over the whole settled window; with the current maps (eq. 30 as written) the
    same episode is biased by more than 5 mm -- the error this option exists for."""
    contact = {"link": "link5", "point": np.array([0.028380015639694445, 0.02818820165052568, 0.13938218760400364]),
               "force": np.array([-11.852663878957134, -10.03454856124755, -9.00215075261103])}
    sc = dataclasses.replace(load_scenario(REPO / "config/scenarios/observer_validation.yaml"),
                             noise=False, actuator_nonidealities=False, controller="hold", duration=2.2)
    c0 = sc.applied_forces[0]
    sc = dataclasses.replace(sc, applied_forces=(dataclasses.replace(
        c0, link=contact["link"], point=contact["point"], force=contact["force"], frame="world",
        start=0.975, duration=1.0),))
    sim = Simulation(cfg, sc)
    core = sim.pipeline.isolator.core
    core.p = dataclasses.replace(core.p, residual_gain=core.p.residual_gain if lagged else None)
    sim.keep_outputs = True
    sim.run()
    robot = sim.pipeline.robot
    err = []
    for tr, o in sim.outputs:
        if 1.25 <= tr.t_ns * 1e-9 <= 1.97 and o.contact is not None and o.contact.valid:
            assert o.contact.link == "link5"
            X = robot.link_placements(robot.configuration(tr.p_tb, tr.quat_tb, tr.q, tr.gamma))["link5"]
            err.append(np.linalg.norm(X.act(o.contact.point_link) - tr.contacts[0].point_world))
    assert len(err) > 100
    print(f'lagged={lagged}: max error {max(err) * 1e3:.2f} mm')
    if lagged:
        assert max(err) < 0.001
    else:
        assert max(err) > 0.005


def test_lagged_maps_follow_the_observer_filter(cfg, robot):
    """The lagged maps are eq. (21)'s filter applied to the maps: a constant map passes
    unchanged (unit DC gain), a step of the map is approached as 1 - exp(-K t) (the
    residual's own response to a step of the force), and over an input gap longer than
    the observer's max_gap they only decay by exp(-K gap), as the residual does. Each
    episode row by its own gain (K_f for f_ext_t's rows when they are fitted as filtered
    samples; as PWM-period means they are not lagged, and only the 3 + n others are)."""
    p = dataclasses.replace(IsolatorParams.from_config(cfg, robot.n_arm), force_rows="filtered")
    assert Isolator(robot, dataclasses.replace(p, force_rows="period_mean")).ep_gain.size == 3 + robot.n_arm
    iso = Isolator(robot, p)
    L, m = len(iso.links), iso.ep_rows.size
    assert iso.nf == 3 and iso.ep_gain[0] == cfg.section("observer").float("gain_f")
    rng = np.random.default_rng(3)
    A, B = rng.normal(size=(L, m, 3)), rng.normal(size=(L, m, 3))
    tick = 5_000_000
    for k in range(5):
        Lf, Lm = iso._lagged_maps(k * tick, A, B)
        np.testing.assert_allclose(Lf, A, rtol=1e-12)
        np.testing.assert_allclose(Lm, B, rtol=1e-12)
    K = np.r_[[p.force_gain] * iso.nf, p.residual_gain][None, :, None]
    A2 = A + 1.0
    for j in range(1, 41):                  # a step of the map at the 5th tick
        Lf, _ = iso._lagged_maps((4 + j) * tick, A2, B)
    # the trapezoid puts half of the step in the first interval: the response to a step
    # between samples, as the observer's x (the interval mean) sees it
    t = 40 * tick * 1e-9
    expect = A + 1.0 - 0.5 * (1 + np.exp(K * tick * 1e-9)) * np.exp(-K * t)
    np.testing.assert_allclose(Lf, expect, rtol=1e-9)
    gap = 2.0 * p.max_gap
    Lg, _ = iso._lagged_maps(44 * tick + int(gap * 1e9), A2, B)
    np.testing.assert_allclose(Lg, np.exp(-K * gap) * Lf, rtol=1e-9)


@pytest.mark.parametrize("f_rows", [False, True])
def test_point_sigma_is_the_inverse_curvature_of_the_episode_likelihood(cfg, robot, f_rows):
    """ContactEstimate.point_sigma is the root of the trace of the inverse Fisher
    information of the point's two surface coordinates, H / 2 with H the curvature of the
    episode's D_L (the samples held times ``episode_cost``). On a noise-free link3 push the
    residuals vanish at the estimate, so the Gauss-Newton matrix is the Hessian: checked
    against a finite-difference Hessian of the likelihood itself on the surface. Identical
    samples add equal information: sigma falls as 1 / sqrt(samples held)."""
    p = dataclasses.replace(IsolatorParams.from_config(cfg, robot.n_arm), thrust_sigma=0.0, residual_gain=None,
                            force_sigma=np.array([2.0, 2.5, 3.0]) if f_rows else None, force_rows="filtered")
    iso = Isolator(robot, p)
    q, link, p_l, _ = _link3_push(robot, iso)
    # mostly along the inward normal (-x of link3 at this point): _link3_push's force is
    # nearly tangent in link axes, and its line of action meets the surface again 3.8 mm
    # away, an equally exact second solution
    f = robot.link_placements(q)[link].rotation @ np.array([-8.0, 2.0, 1.0])
    r = iso.force_map(q, link, p_l) @ f

    def run(ticks):
        iso.reset()
        for k in range(ticks):
            est = iso.isolate(q, r[:3], r[3:], t_ns=k * 5_000_000, f_ext_t=f)
        return est, iso._ep.count
    est, n = run(41)
    assert est.link == link and np.linalg.norm(est.point_link - p_l) < 1e-6, est.point_link - p_l
    i = iso.links.index(link)
    _, T = iso.surfaces.frame(np.tile(est.point_link, (len(iso.links), 1, 1)))
    t = T[i, 0]                                  # (3, 2) unit tangents at the estimate

    def D(u):
        P = np.tile(est.point_link + t @ u, (len(iso.links), 1, 1))
        return n * iso.episode_cost(link, iso.surfaces.project(P)[i, 0])
    h, E = 2e-4, np.eye(2)
    H = np.array([[(D(h * (E[a] + E[b])) - D(h * (E[a] - E[b])) - D(h * (E[b] - E[a])) + D(-h * (E[a] + E[b])))
                   / (4 * h * h) for b in range(2)] for a in range(2)])
    sigma_fd = float(np.sqrt(np.trace(np.linalg.inv(H / 2))))
    assert est.point_sigma == pytest.approx(sigma_fd, rel=1e-3)
    assert 1e-4 < est.point_sigma < 0.05
    est4, n4 = run(161)
    assert n4 > n and est4.point_sigma == pytest.approx(est.point_sigma * np.sqrt(n / n4), rel=1e-6)


def test_sweep_reports_when_the_isolated_link_settles():
    """The isolation sweep's link-settling figures on three random contacts: the last
    change of the isolated link comes after detection and before the contact's end; when
    it came before the escape latch, the link at the latch is the final one; the latched
    force's angle to the true one is an angle; the summary's statistics are the rows'."""
    from spacebot.runner.sweeps import isolation_sweep
    res = isolation_sweep(3, seed=0, jobs=1)
    rows = [r for r in res["rows"] if r["detected"]]
    from spacebot.config import Config
    latch = Config().section("mode_switcher").float("escape_settle_time")
    assert rows and res["escape_settle_time_s"] == pytest.approx(latch)
    for r in rows:
        assert 0.0 <= r["link_settled_after_s"] <= 1.0 + 1e-9            # (1 s contacts)
        if r["link_settled_after_s"] <= r["escape_settle_time_s"] + 1e-9:
            assert r["link_at_latch"] == r["isolated_link"]
    t = [r["link_settled_after_s"] for r in rows]
    assert res["link_settled_after_s"]["median"] == pytest.approx(float(np.median(t)))
    assert res["link_settled_after_s"]["max"] == pytest.approx(max(t))
    assert res["right_link_at_latch_fraction"] == pytest.approx(np.mean([r["link_at_latch"] == r["link"] for r in rows]))
    ang = [r["force_angle_at_latch_deg"] for r in rows]
    assert all(0.0 <= a <= 180.0 for a in ang) and res["force_angle_at_latch_deg"]["max"] == pytest.approx(max(ang))
    # the force covariance's check at settle: a squared Mahalanobis distance per right-link
    # contact, summarised against chi-square(3) (`spacebot sweep isolation`, seeds 0-3:
    # median 2.48-2.85 against 2.37, 88-94 % within the 95 % bound)
    m2 = [r["force_mahalanobis2_at_settle"] for r in rows if r["force_mahalanobis2_at_settle"] is not None]
    assert m2 and all(v >= 0.0 for v in m2)
    fc = res["force_covariance_calibration"]
    assert fc["contacts"] == len(m2) and fc["median_mahalanobis2"] == pytest.approx(float(np.median(m2)))
    assert fc["chi2_3_median"] == pytest.approx(2.366, abs=1e-3)
