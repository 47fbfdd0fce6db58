"""Message conversions refuse bad input with one-line errors naming the field (the
nodes turn them into bad_input diagnostics, never a crash or a NaN passed on)."""
from __future__ import annotations

import numpy as np
import pytest

from spacebot.nodes import convert
from spacebot_msgs.msg import ContactEstimate, Residual


def _residual(m_c, tau):
    m = Residual()
    m.m_ext_c, m.tau_ext_star, m.f_ext_t = list(m_c), list(tau), [0.0] * 3
    m.alarm_active = True
    return m


def test_residual_checked_for_the_isolator():
    ok = convert.residual_from_msg(_residual([0.1, 0.2, 0.3], [0.0] * 7), 7)
    np.testing.assert_array_equal(ok.m_ext_c, [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match=r"Residual.tau_ext_star: expected 7 finite values"):
        convert.residual_from_msg(_residual([0.1, 0.2, 0.3], [0.0] * 6), 7)
    with pytest.raises(ValueError, match=r"Residual.m_ext_c: expected 3 finite values"):
        convert.residual_from_msg(_residual([0.1, float("nan"), 0.3], [0.0] * 7), 7)
    # f_ext_t is checked only for an isolator that fits it (isolator.f_ext_t_sigma)
    bad_f = _residual([0.1, 0.2, 0.3], [0.0] * 7)
    bad_f.f_ext_t = [0.0, float("nan"), 0.0]
    assert convert.residual_from_msg(bad_f, 7).m_ext_c.size == 3
    with pytest.raises(ValueError, match=r"Residual.f_ext_t: expected 3 finite values"):
        convert.residual_from_msg(bad_f, 7, f_ext_t=True)
    # without n (the recorder's analysis, the metrics): read as it is
    assert convert.residual_from_msg(_residual([0.1, 0.2, 0.3], [0.0] * 6)).tau_ext_star.size == 6


def test_contact_estimate_with_a_non_finite_force_is_refused():
    m = ContactEstimate()
    m.valid, m.link = True, "link5"
    m.force_world.x = float("inf")
    with pytest.raises(ValueError, match="ContactEstimate.force_world: non-finite"):
        convert.contact_from_msg(m)
    m.force_world.x = 1.0
    assert convert.contact_from_msg(m).link == "link5"
    # the force's covariance (NaN: none), the period-mean count and whether the isolator
    # keeps period means read back as written
    from spacebot.observer.contact import ContactEstimate as Estimate
    cov = np.diag([0.25, 0.5, 1.0]) + 0.01
    e = convert.contact_from_msg(convert.contact_msg(5_000_000, Estimate(
        True, "link3", np.zeros(3), np.zeros(3), np.r_[1.0, 2.0, 3.0], force_covariance=cov, force_period_means=2,
        force_period_means_kept=True)))
    np.testing.assert_array_equal(e.force_covariance, cov)
    assert e.force_period_means == 2 and e.force_period_means_kept and e.link == "link3"
    assert np.isnan(convert.contact_from_msg(convert.contact_msg(0, Estimate(True, "link3", np.zeros(3), np.zeros(3),
                                                                               np.ones(3)))).force_covariance).all()
    with pytest.raises(ValueError, match="attitude: non-finite"):
        convert.finite(np.r_[0.0, np.nan, 0.0, 1.0], "attitude")


def test_escape_directions_round_trip_and_refusals():
    """/control/escape, the controller's copy of the mode and the reaction latch: what
    escape_msg writes reads back equal; an unknown mode, or a latch field of the wrong
    length, or a non-finite force estimate, is refused naming the field (the controller
    node then holds its command with a diagnostic); a NaN in the latched CoM passes on
    to the controller core, which refuses the setpoint built from it as in ``sim``."""
    from spacebot.control.mode import REACTION, ModeState, ReactionLatch
    latch = ReactionLatch(2.995, np.array([0.4, -0.1, 0.9]), np.linspace(-0.3, 0.3, 7))
    latch.f_hat_t, latch.tau_hat_star = np.array([1.0, -2.0, 0.5]), np.arange(7.0)
    back = convert.mode_state_from_msgs(convert.escape_msg(3_000_000_000, ModeState(REACTION, 2.995, "", latch)), 7)
    assert back.mode == REACTION and back.latch.t_detect == pytest.approx(2.995, abs=1e-9)
    for name in ("p_tc", "q", "f_hat_t", "tau_hat_star"):
        np.testing.assert_array_equal(getattr(back.latch, name), getattr(latch, name))
    with pytest.raises(ValueError, match=r"EscapeDirections.q: expected 6 values, got 7"):
        convert.mode_state_from_msgs(convert.escape_msg(0, ModeState(REACTION, 0.0, "", latch)), 6)
    short = convert.escape_msg(0, ModeState(REACTION, 0.0, "", latch))
    short.tau_hat_star = short.tau_hat_star[:3]
    with pytest.raises(ValueError, match=r"EscapeDirections.tau_hat_star: expected 7 finite values"):
        convert.mode_state_from_msgs(short, 7)
    nan = convert.escape_msg(0, ModeState(REACTION, 0.0, "", latch))
    nan.f_hat_t.y = float("nan")
    with pytest.raises(ValueError, match=r"EscapeDirections.f_hat_t: expected 3 finite values"):
        convert.mode_state_from_msgs(nan, 7)
    nan = convert.escape_msg(0, ModeState(REACTION, 0.0, "", latch))
    nan.p_tc.x = float("nan")
    assert np.isnan(convert.mode_state_from_msgs(nan, 7).latch.p_tc[0])
    bad = convert.escape_msg(0, ModeState(REACTION, 0.0, "", None))
    bad.mode = 7
    with pytest.raises(ValueError, match="EscapeDirections.mode: unknown mode 7"):
        convert.mode_state_from_msgs(bad, 7)
