"""allocator node: thrusters and VSCMG steering (spacebot.actuation); its
/actuators/command stamped t_k releases the plant's tick (lock-step)."""
from __future__ import annotations

import sys

from geometry_msgs.msg import TwistStamped
from spacebot_msgs.msg import ActuatorCommand as ActuatorCommandMsg
from spacebot_msgs.msg import ControlWrench, VscmgState

from ..model.robot import load_robot
from ..runner.stages import AllocatorStage
from ..scenario import load_scenario
from ..timing import TimeParams
from . import convert
from .common import SpacebotNode, qos_for, run
from .ticksync import Input, TickSync


class AllocatorNode(SpacebotNode):
    def __init__(self):
        super().__init__("allocator")
        self.time = TimeParams.from_config(self.cfg)
        robot = load_robot(self.cfg)
        self.k_vs = robot.vscmg.count
        self.stage = AllocatorStage(self.cfg, robot, load_scenario(self.param("scenario", "")), self.time)
        self.pub = self.create_publisher(ActuatorCommandMsg, "/actuators/command", qos_for("/actuators/command"))
        self.sync = TickSync(self, self.time.tick_ns, [
            Input("/control/wrench", ControlWrench), Input("/estimation/velocity", TwistStamped),
            Input("/sensors/vscmg", VscmgState)], self.on_tick)

    def on_tick(self, k, t_ns, m):
        omega_b = convert.vec(m["/estimation/velocity"].twist.angular)
        try:
            vs = convert.vscmg_from_msg(m["/sensors/vscmg"], self.k_vs)
        except ValueError as exc:      # still a command this tick: the zero one
            self.fault("bad_input", str(exc), t_ns)
            cmd = self.stage.step(k, None, omega_b, None)
        else:
            out = convert.wrench_from_msg(m["/control/wrench"])
            try:
                cmd = self.stage.step(k, out, omega_b, vs)
            except ValueError as exc:
                self.fault("allocation", str(exc), t_ns)
                cmd = self.stage.step(k, None, omega_b, vs)
        self.emit(self.pub, convert.actuator_command_msg(t_ns, cmd))


def main(args=None):
    sys.exit(run(AllocatorNode, args))
