"""velocity_filter node: kinematic KF of eqs. (75)-(76) (spacebot.estimation.velocity)."""
from __future__ import annotations

import sys

import numpy as np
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
        # the attitude filter's bias of t_{k-1} (Pipeline.estimate), so the two filters
        # run side by side; --realtime does not wait for it (a tick without it keeps the
        # last one: it changes at star-tracker updates only)
        self.gyro_bias = np.zeros(3)            # [rad/s]
        self.sync = TickSync(self, self.time.tick_ns, [
            Input("/sensors/imu", Imu),
            Input("/estimation/gyro_bias", Vector3Stamped, offset=1, wait_in_realtime=False),
            Input("/sensors/camera/target_position", PointStamped, due=self.time.is_slow_sample,
                  optional_after_timeout=True)], self.on_tick)

    def on_tick(self, k, t_ns, m):
        imu = convert.imu_from_msg(m["/sensors/imu"])
        cam = m.get("/sensors/camera/target_position")
        if "/estimation/gyro_bias" in m:
            self.gyro_bias = convert.vec(m["/estimation/gyro_bias"].vector)
        est, omega = self.stage.step(t_ns, imu.omega_m, self.gyro_bias, imu.f_m,
                                     convert.vec(cam.point) if cam is not None else None)
        self.report_rejections(self.stage.core.rej, t_ns)
        self.emit(self.pub_vel, convert.twist_msg(t_ns, est.v_b, omega))
        self.emit(self.pub_pos, convert.point_msg(t_ns, est.p_bt, convert.BASE_FRAME))


def main(args=None):
    sys.exit(run(VelocityFilterNode, args))
