"""Mode switcher core: NOMINAL -> REACTION on the first alarm, latched (and again on a new alarm).

On the first alarm it records the detection time, the CoM position and joint positions
at that time, and the escape directions (the isolator's force estimate in T and the
joint residual tau*_hat) from the first valid isolator estimate at least
``escape_settle_time`` after detection (0 takes the first one, as the paper); with
``escape_period_mean_wait`` (beyond the paper) an estimate that holds no f_ext_t
PWM-period mean yet (ContactEstimate.force_period_means) is passed over for at most
that much longer, unless its isolator keeps none (force_period_means_kept false:
ContactEstimate.period_means_for_latch). The
estimate of the first alarm samples, with a residual just over threshold, can be on a
wrong link with its force far off: ``spacebot sweep reaction`` measures what that
costs, an escape into the obstacle (the committed 100 ms and its figures:
config/control.yaml). With
``react_to_new_alarm`` (mode_switcher.react_to_new_alarm, beyond the paper) an alarm
that rises again in REACTION, the last one having cleared (another contact: the
obstacle moved on, or the escape ran into something), latches a new reaction from its
own detection, as the first. It goes back
to NOMINAL or to HOLD only on request (``request('resume' | 'hold')``) and only while
no alarm is active; a refused request returns its reason.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NOMINAL, REACTION, HOLD = 0, 1, 2
MODE_NAMES = {NOMINAL: "NOMINAL", REACTION: "REACTION", HOLD: "HOLD"}


@dataclass
class ReactionLatch:
    """What the reaction setpoints (eqs. 59-61) are built from."""

    t_detect: float
    p_tc: np.ndarray | None = None      # CoM at detection (estimate) [m]
    q: np.ndarray | None = None         # joints at detection [rad]
    f_hat_t: np.ndarray | None = None   # estimated contact force in T [N]
    tau_hat_star: np.ndarray | None = None


@dataclass
class ModeState:
    mode: int
    since: float
    reason: str
    latch: ReactionLatch | None = None
    changed: bool = False       # the mode or the latch changed at this step
    requested: bool = False     # set by a granted request, reported as changed at the next step

    def snapshot(self) -> "ModeState":
        """A copy the switcher's later steps leave alone (they change the state and its
        latch in place): what the controller receives ``time.escape_delay_ticks`` later.
        (The constructors, not dataclasses.replace: the same copy in ~1 us instead of
        ~8, once per tick; test_control checks it copies every field.)"""
        la = self.latch
        if la is not None:
            la = ReactionLatch(la.t_detect, la.p_tc, la.q, la.f_hat_t, la.tau_hat_star)
        return ModeState(self.mode, self.since, self.reason, la, self.changed, self.requested)


class ModeSwitcher:
    """Pure mode logic. ``controller`` is the scenario's controller key."""

    def __init__(self, controller: str, escape_settle_time: float = 0.0, react_to_new_alarm: bool = False,
                 escape_period_mean_wait: float = 0.0):
        self.controller = controller
        self.escape_settle_time = float(escape_settle_time)     # [s]
        # [s] past escape_settle_time: how long an estimate with no f_ext_t period mean
        # is passed over (0: latched as it is)
        self.escape_period_mean_wait = float(escape_period_mean_wait)
        # a new alarm (the last one cleared) in REACTION starts a new reaction from it
        self.react_to_new_alarm = bool(react_to_new_alarm)
        initial = HOLD if controller == "hold" else NOMINAL
        self.state = ModeState(initial, 0.0, "start")
        self.reacts = controller == "nominal_with_reaction"
        self.alarm_active = False

    def switches(self, alarm_active: bool) -> bool:
        """Whether a step with this alarm state switches to REACTION (and latches the CoM
        position, the one step that needs it)."""
        return self.reacts and alarm_active and (
            self.state.mode != REACTION or (self.react_to_new_alarm and not self.alarm_active))

    def step(self, t: float, alarm_active: bool, detection_time: float | None,
             estimate_force_t: np.ndarray | None, tau_hat_star: np.ndarray | None,
             p_tc: np.ndarray | None, q: np.ndarray, period_means: int | None = None) -> ModeState:
        """One step at t [s]. ``p_tc`` (CoM in T [m]) is read only when the step switches
        (:meth:`switches`); None is accepted on every other step. ``period_means``: the
        estimate's f_ext_t PWM-period means (ContactEstimate.force_period_means; None:
        not known, taken as enough)."""
        st = self.state
        st.changed = st.requested      # a granted request is this tick's change
        st.requested = False
        switches = self.switches(alarm_active)      # (against the last step's alarm)
        self.alarm_active = alarm_active
        if switches:
            if p_tc is None:
                raise ValueError("ModeSwitcher.step: the switch to REACTION latches the CoM position: p_tc is None")
            td = t if detection_time is None else detection_time
            again = st.mode == REACTION
            st.mode, st.since, st.reason = REACTION, t, "new collision alarm" if again else "collision alarm"
            st.latch = ReactionLatch(td, p_tc.copy(), q.copy())
            st.changed = True
        if st.mode == REACTION and st.latch is not None and st.latch.f_hat_t is None \
                and self.latch_due(t, st.latch.t_detect, period_means) \
                and estimate_force_t is not None and np.isfinite(estimate_force_t).all():
            st.latch.f_hat_t = np.asarray(estimate_force_t, float).copy()
            st.latch.tau_hat_star = None if tau_hat_star is None else np.asarray(tau_hat_star).copy()
            st.changed = True
        return st

    def latch_due(self, t: float, t_detect: float, period_means: int | None = None) -> bool:
        """Whether an estimate at t [s] holding ``period_means`` f_ext_t period means is
        the one to latch, for an alarm detected at t_detect [s]: escape_settle_time has
        passed, and (escape_period_mean_wait) it holds a period mean or the wait has run
        out. Without a period mean the link and the force rest on m_ext_c and tau* alone,
        which take a push near the base (link1, a short lever arm) for one on a longer arm
        with another force (``spacebot sweep reaction``, drifting obstacles: a link1
        contact isolated on link4, 57 deg off, latched 20 ms before its first period mean
        put it on link1, 2 deg off)."""
        if t < t_detect + self.escape_settle_time - 1e-9:
            return False
        waits = (self.escape_period_mean_wait > 0.0 and period_means is not None and period_means <= 0
                 and t < t_detect + self.escape_settle_time + self.escape_period_mean_wait - 1e-9)
        return not waits

    def request(self, what: str, t: float) -> tuple[bool, str]:
        target = {"resume": NOMINAL, "hold": HOLD}.get(what)
        if target is None:
            return False, f"unknown request {what!r}"
        if self.alarm_active:
            return False, "refused: a collision alarm is active"
        self.state = ModeState(target, t, f"{what} requested", None, requested=True)
        return True, f"mode {MODE_NAMES[target]}"
