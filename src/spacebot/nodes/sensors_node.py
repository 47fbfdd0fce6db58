"""sensors node: IMU, star tracker, camera, encoders, torque sensors and VSCMG sensing,
sampled from the plant's truth at each tick (spacebot.sensors.models)."""
from __future__ import annotations

import sys

from geometry_msgs.msg import AccelStamped, PointStamped, QuaternionStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState
from spacebot_msgs.msg import VscmgState

from ..scenario import load_scenario
from ..sensors.models import SensorParams, Sensors
from ..timing import TimeParams
from . import convert
from .common import SpacebotNode, qos_for, run
from .ticksync import Input, TickSync


class SensorsNode(SpacebotNode):
    CORE = ("core", ("sample", "wrist"))

    def __init__(self):
        super().__init__("sensors")
        sc = load_scenario(self.param("scenario", ""))
        self.time = TimeParams.from_config(self.cfg)
        seed = int(self.param("seed", -1))
        self.core = Sensors(SensorParams.from_config(self.cfg), self.time, sc.seed if seed < 0 else seed, sc.noise,
                            sc.sensor_dropouts)
        self.names = tuple(self.cfg.section("robot").str_list("arm_joints"))
        self.pub = {t: self.create_publisher(c, t, qos_for(t)) for t, c in (
            ("/sensors/imu", Imu), ("/sensors/joint_states", JointState), ("/sensors/vscmg", VscmgState),
            ("/sensors/star_tracker", QuaternionStamped), ("/sensors/camera/target_position", PointStamped),
            ("/sensors/wrist_wrench", WrenchStamped))}
        self.wrist = self.core.p.wrist_enabled
        self.sync = TickSync(self, self.time.tick_ns, [
            Input("/plant/base_odometry", Odometry), Input("/plant/joint_states", JointState),
            Input("/plant/vscmg_state", VscmgState), Input("/plant/accel", AccelStamped)]
            + ([Input("/plant/wrist_wrench", WrenchStamped)] if self.wrist else []), self.on_tick)

    def on_tick(self, k, t_ns, m):
        tr = convert.truth_from_msgs(t_ns, m["/plant/base_odometry"], m["/plant/joint_states"],
                                     m["/plant/vscmg_state"], m["/plant/accel"], m.get("/plant/wrist_wrench"))
        imu, js, vs, slow = self.core.sample(tr, k)
        # in the order the chain needs them: the slow samples (a tick that has one waits
        # for it; a dropped-out sensor sends nothing and the filters go on after TickSync's
        # slow-input timeout) and the IMU (the attitude filter, next in the chain), then
        # what the observer and later nodes take
        if slow is not None and slow.quat_tb is not None:
            self.emit(self.pub["/sensors/star_tracker"], convert.star_tracker_msg(t_ns, slow.quat_tb))
        if slow is not None and slow.p_bt is not None:
            self.emit(self.pub["/sensors/camera/target_position"],
                      convert.point_msg(t_ns, slow.p_bt, convert.BASE_FRAME))
        self.emit(self.pub["/sensors/imu"], convert.imu_msg(imu))
        self.emit(self.pub["/sensors/joint_states"], convert.joints_msg(js, self.names))
        self.emit(self.pub["/sensors/vscmg"], convert.vscmg_msg(vs))
        if self.wrist:
            self.emit(self.pub["/sensors/wrist_wrench"], convert.ee_wrench_msg(t_ns, self.core.wrist(tr)))


def main(args=None):
    sys.exit(run(SensorsNode, args))
