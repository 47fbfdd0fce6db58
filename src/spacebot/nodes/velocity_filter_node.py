"""velocity_filter node: kinematic KF of eqs. (75)-(76) (spacebot.estimation.velocity)."""
from __future__ import annotations

import sys

from geometry_msgs.msg import PointStamped, TwistStamped, Vector3Stamped
from sensor_msgs.msg import Imu

from ..runner.stages import VelocityStage
from ..timing import TimeParams
from . import convert
from .common import SpacebotNode, qos_for, run
from .ticksync import Input, TickSync


class VelocityFilterNode(SpacebotNode):
    def __init__(self):
        super().__init__("velocity_filter")
        self.time = TimeParams.from_config(self.cfg)
        self.stage = VelocityStage(self.cfg, self.time)
        self.pub_vel = self.create_publisher(TwistStamped, "/estimation/velocity", qos_for("/estimation/velocity"))
        self.pub_pos = self.create_publisher(PointStamped, "/estimation/target_position",
                                             qos_for("/estimation/target_position"))
        self.sync = TickSync(self, self.time.tick_ns, [
            Input("/sensors/imu", Imu), Input("/estimation/gyro_bias", Vector3Stamped),
            Input("/sensors/camera/target_position", PointStamped, due=self.time.is_slow_sample,
                  optional_after_timeout=True)], self.on_tick)

    def on_tick(self, k, t_ns, m):
        imu = convert.imu_from_msg(m["/sensors/imu"])
        cam = m.get("/sensors/camera/target_position")
        est, omega = self.stage.step(t_ns, imu.omega_m, convert.vec(m["/estimation/gyro_bias"].vector), imu.f_m,
                                     convert.vec(cam.point) if cam is not None else None)
        self.report_rejections(self.stage.core.rej, t_ns)
        self.emit(self.pub_vel, convert.twist_msg(t_ns, est.v_b, omega))
        self.emit(self.pub_pos, convert.point_msg(t_ns, est.p_bt, convert.BASE_FRAME))


def main(args=None):
    sys.exit(run(VelocityFilterNode, args))
