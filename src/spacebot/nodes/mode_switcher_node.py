"""mode_switcher node: NOMINAL -> REACTION on the first alarm, latched
(spacebot.control.mode). ``~/resume`` and ``~/hold`` (std_srvs/Trigger) switch back,
refused with a reason while an alarm is active."""
from __future__ import annotations

import sys

from geometry_msgs.msg import PointStamped, QuaternionStamped
from sensor_msgs.msg import JointState
from spacebot_msgs.msg import ContactEstimate, ControlMode, EscapeDirections, Residual, VscmgState
from std_srvs.srv import Trigger

from ..control.mode import MODE_NAMES
from ..model.robot import load_robot
from ..runner.stages import ModeStage
from ..scenario import load_scenario
from ..timing import TimeParams
from . import convert
from .common import SpacebotNode, qos_for, run
from .ticksync import Input, TickSync


class ModeSwitcherNode(SpacebotNode):
    def __init__(self):
        super().__init__("mode_switcher")
        self.time = TimeParams.from_config(self.cfg)
        self.robot = load_robot(self.cfg)
        self.stage = ModeStage(self.cfg, self.robot, load_scenario(self.param("scenario", "")))
        self.pub_mode = self.create_publisher(ControlMode, "/control/mode", qos_for("/control/mode"))
        self.pub_esc = self.create_publisher(EscapeDirections, "/control/escape", qos_for("/control/escape"))
        self.create_service(Trigger, "~/resume", lambda rq, rs: self.on_request("resume", rs))
        self.create_service(Trigger, "~/hold", lambda rq, rs: self.on_request("hold", rs))
        self.t_ns = 0
        self._logged_mode = self.stage.core.state.mode   # last logged (a change is a mode or the escape latch)
        self.sync = TickSync(self, self.time.tick_ns, [
            Input("/observer/residual", Residual), Input("/isolator/contact", ContactEstimate),
            Input("/estimation/attitude", QuaternionStamped), Input("/estimation/target_position", PointStamped),
            Input("/sensors/joint_states", JointState), Input("/sensors/vscmg", VscmgState)], self.on_tick)

    def on_request(self, what, resp):
        ok, reason = self.stage.core.request(what, self.t_ns * 1e-9)
        resp.success, resp.message = ok, reason
        self.get_logger().info(f"~/{what}: {reason}")
        return resp

    def on_tick(self, k, t_ns, m):
        self.t_ns = t_ns
        try:
            res = convert.residual_from_msg(m["/observer/residual"], self.robot.n_arm)
            js = convert.joints_from_msg(m["/sensors/joint_states"], self.robot.n_arm)
            vs = convert.vscmg_from_msg(m["/sensors/vscmg"], self.robot.vscmg.count)
            quat_tb = convert.finite(convert.quat(m["/estimation/attitude"].quaternion), "attitude")
            p_bt = convert.finite(convert.vec(m["/estimation/target_position"].point), "target_position")
            contact = convert.contact_from_msg(m["/isolator/contact"])
        except ValueError as exc:      # no mode decision this tick (the mode is kept)
            self.fault("bad_input", str(exc), t_ns)
            return
        st = self.stage.step(t_ns, res.alarm_active, res.detection_time_ns, contact, res.tau_ext_star,
                             quat_tb, p_bt, js.q, vs.gamma)
        self.emit(self.pub_esc, convert.escape_msg(t_ns, st))
        if st.changed or self.time.every(k, self.time.alarm_rate):
            self.emit(self.pub_mode, convert.mode_msg(t_ns, st))
        if st.changed and st.mode != self._logged_mode:
            self._logged_mode = st.mode
            self.get_logger().warning(f"t={t_ns * 1e-9:.3f} s: mode {MODE_NAMES[st.mode]} ({st.reason})")
        elif st.changed and st.latch is not None and st.latch.f_hat_t is not None:
            f = st.latch.f_hat_t
            self.get_logger().info(f"t={t_ns * 1e-9:.3f} s: escape latched on the estimated contact "
                                   f"force f_hat_t = [{f[0]:.2f}, {f[1]:.2f}, {f[2]:.2f}] N (eq. 59), "
                                   f"{1e3 * (t_ns * 1e-9 - st.latch.t_detect):.0f} ms after detection, "
                                   f"{contact.force_period_means} f_ext_t period mean(s) in")


def main(args=None):
    sys.exit(run(ModeSwitcherNode, args))
