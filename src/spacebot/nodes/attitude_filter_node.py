"""attitude_filter node: quaternion MEKF (spacebot.estimation.attitude)."""
from __future__ import annotations

import sys

from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from sensor_msgs.msg import Imu

from ..runner.stages import AttitudeStage
from ..timing import TimeParams
from . import convert
from .common import SpacebotNode, qos_for, run
from .ticksync import Input, TickSync


class AttitudeFilterNode(SpacebotNode):
    def __init__(self):
        super().__init__("attitude_filter")
        self.time = TimeParams.from_config(self.cfg)
        self.stage = AttitudeStage(self.cfg, self.time)
        self.pub_att = self.create_publisher(QuaternionStamped, "/estimation/attitude", qos_for("/estimation/attitude"))
        self.pub_bias = self.create_publisher(Vector3Stamped, "/estimation/gyro_bias", qos_for("/estimation/gyro_bias"))
        self.sync = TickSync(self, self.time.tick_ns, [
            Input("/sensors/imu", Imu),
            Input("/sensors/star_tracker", QuaternionStamped, due=self.time.is_slow_sample,
                  optional_after_timeout=True)], self.on_tick)

    def on_tick(self, k, t_ns, m):
        imu = convert.imu_from_msg(m["/sensors/imu"])
        st = m.get("/sensors/star_tracker")
        est = self.stage.step(t_ns, imu.omega_m, convert.quat(st.quaternion) if st is not None else None)
        self.report_rejections(self.stage.core.rej, t_ns)
        # the bias first: the velocity filter, next in the chain, waits for it (the
        # attitude's consumers come later)
        self.emit(self.pub_bias, convert.vector_msg(t_ns, est.gyro_bias, convert.BASE_FRAME))
        self.emit(self.pub_att, convert.star_tracker_msg(t_ns, est.quat_tb))


def main(args=None):
    sys.exit(run(AttitudeFilterNode, args))
