"""isolator node: wrench reconstruction and isolation (spacebot.observer.isolation)."""
from __future__ import annotations

import sys

from geometry_msgs.msg import PointStamped, QuaternionStamped
from sensor_msgs.msg import JointState
from spacebot_msgs.msg import ContactEstimate, Residual, VscmgState

from ..model.robot import load_robot
from ..runner.stages import IsolatorStage
from ..timing import TimeParams
from . import convert
from .common import SpacebotNode, qos_for, run
from .ticksync import Input, TickSync


class IsolatorNode(SpacebotNode):
    def __init__(self):
        super().__init__("isolator")
        self.time = TimeParams.from_config(self.cfg)
        self.robot = load_robot(self.cfg)
        self.stage = IsolatorStage(self.cfg, self.robot)
        self.pub = self.create_publisher(ContactEstimate, "/isolator/contact", qos_for("/isolator/contact"))
        self.sync = TickSync(self, self.time.tick_ns, [
            Input("/observer/residual", Residual), Input("/estimation/attitude", QuaternionStamped),
            Input("/estimation/target_position", PointStamped), Input("/sensors/joint_states", JointState),
            Input("/sensors/vscmg", VscmgState)], self.on_tick)

    def on_tick(self, k, t_ns, m):
        try:
            js = convert.joints_from_msg(m["/sensors/joint_states"], self.robot.n_arm)
            vs = convert.vscmg_from_msg(m["/sensors/vscmg"], self.robot.vscmg.count)
            res = convert.residual_from_msg(m["/observer/residual"], self.robot.n_arm,
                                            f_ext_t=self.stage.core.nf > 0)
            quat_tb = convert.finite(convert.quat(m["/estimation/attitude"].quaternion), "attitude")
            p_bt = convert.finite(convert.vec(m["/estimation/target_position"].point), "target_position")
        except ValueError as exc:      # no estimate this tick (the episode is kept)
            self.fault("bad_input", str(exc), t_ns)
            return
        est = self.stage.step(res, quat_tb, p_bt, js.q, vs.gamma)
        self.emit(self.pub, convert.contact_msg(t_ns, est))


def main(args=None):
    sys.exit(run(IsolatorNode, args))
