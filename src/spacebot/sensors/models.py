"""Sensor models, eqs. (74) and (77), sampled from the plant's truth.

Gyro:  omega_m = omega_b + b_omega + eta_omega,  b_omega' = eta_b   (eq. 74)
Accel: f_m = a_imu + b_a + eta_a,                b_a' = eta_ba      (eq. 74 form)
with white eta of density sigma (per-sample sigma / sqrt(dt)) and bias random walks of
density sigma_b (per-sample step sigma_b * sqrt(dt)); the initial biases have the
magnitude of Table 3 on each axis with a random sign. a_imu is the specific force at
the IMU (no gravity in orbit): the classical acceleration of that point, in B, as its
mean over the sample interval -- spacecraft IMUs output integrated delta-velocity, which
keeps the 1.5 ms thruster pulse edges that a point sample at 200 Hz would alias.
Encoders: white Gaussian noise on q and qdot. Torque sensors: uniform noise of standard
deviation sigma_tau (half-width sigma_tau sqrt(3)). Camera (p_bt in B, target at the
origin of T) and star tracker (attitude error angles): exponentially correlated noise,
eq. (77), eps_{k+1} = K eps_k + sqrt(1 - K^2) N(0, sigma), K = exp(-1 / (f_a T)),
started from its stationary distribution. VSCMG sensing: small white noise.

Every process draws from one ``numpy.random.Generator`` seeded by the run's seed (and a
fixed stream id per sensor), so a run is reproducible; ``noise: false`` turns all noise
and biases off.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..config import Config
from ..plant.plant import PlantTruth
from ..timing import TimeParams
from .imu_kernel import imu_measurement, warm_up as imu_warm_up

_STREAMS = {"gyro": 1, "accel": 2, "enc": 3, "tau": 4, "cam": 5, "st": 6, "vscmg": 7, "bias0": 8,
            "wrist": 9}
_UNIFORM_STREAMS = ("tau",)          # (the others draw normals, but cam, st and bias0: their own)


def _float3(a) -> np.ndarray:
    """``a`` as a writable float64 (3,) array for the IMU kernel, which reads three values
    unchecked (a copy when it is not one: a decoded message's arrays are read-only,
    another type for numba)."""
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.writeable and a.shape == (3,):
        return a
    a = np.array(a, dtype=float)
    if a.shape != (3,):
        raise ValueError(f"IMU input must have 3 values, got shape {a.shape}")
    return a


class BlockDraws:
    """One noise stream's draws, taken from blocks the generator fills ``BLOCK`` at a
    time: a tick's dozen draws then cost a slice and a product each instead of a numpy
    Generator call (~1 us each, `spacebot sim` pays them in its loop). ``normal(sigma,
    n)`` gives ``rng.normal(0, sigma, n)``'s values and ``uniform(h, n)``
    ``rng.uniform(-h, h, n)``'s, bit for bit and in the same order: numpy computes them
    as loc + scale z and low + (high - low) u of its standard normals z and doubles u,
    drawn one after another whatever the call's size (test_sensors checks it; a zero
    drawn, probability 2^-52, would come out as -0.0 where numpy gives 0.0). A stream
    draws one kind only (``kind``: "normal" or "uniform")."""

    BLOCK = 1024

    def __init__(self, rng: np.random.Generator, kind: str):
        if kind not in ("normal", "uniform"):
            raise ValueError(f"BlockDraws: kind must be normal or uniform, got {kind!r}")
        self.kind = kind
        self._fill = rng.standard_normal if kind == "normal" else rng.random
        self._buf = np.empty(0)
        self._i = 0

    def _take(self, n: int, kind: str) -> np.ndarray:
        if kind != self.kind:
            raise ValueError(f"BlockDraws: a {kind} draw from a {self.kind} stream")
        i = self._i
        if i + n > self._buf.size:
            self._buf = np.concatenate((self._buf[i:], self._fill(max(self.BLOCK, n))))
            i = 0
        self._i = i + n
        return self._buf[i:i + n]

    def normal(self, sigma: float, n: int) -> np.ndarray:
        return sigma * self._take(n, "normal")

    def uniform(self, h: float, n: int) -> np.ndarray:
        return -h + (h - -h) * self._take(n, "uniform")


@dataclass(frozen=True)
class SensorParams:
    imu_position_b: np.ndarray
    gyro_arw: float
    gyro_bias_rw: float
    gyro_bias_0: float
    accel_vrw: float
    accel_bias_rw: float
    accel_bias_0: float
    sigma_q: float
    sigma_qdot: float
    sigma_tau: float
    cam_sigma: float
    cam_T: float
    st_sigma: float
    st_T: float
    sigma_gimbal_angle: float
    sigma_gimbal_rate: float
    sigma_wheel_speed: float
    wrist_enabled: bool = False       # optional wrist force/torque sensor (section VII)
    wrist_sigma_force: float = 0.0    # white, per sample [N]
    wrist_sigma_torque: float = 0.0   # white, per sample [N m]

    @classmethod
    def from_config(cls, cfg: Config) -> "SensorParams":
        s = cfg.section("sensors")
        imu, enc, ts = s.section("imu"), s.section("encoders"), s.section("torque_sensors")
        cam, st, vs = s.section("camera"), s.section("star_tracker"), s.section("vscmg")
        return cls(imu_position_b=imu.vector("position_b", 3),
                   gyro_arw=imu.float("gyro_arw", nonneg=True),
                   gyro_bias_rw=imu.float("gyro_bias_rw", nonneg=True),
                   gyro_bias_0=imu.float("gyro_bias_0", nonneg=True),
                   accel_vrw=imu.float("accel_vrw", nonneg=True),
                   accel_bias_rw=imu.float("accel_bias_rw", nonneg=True),
                   accel_bias_0=imu.float("accel_bias_0", nonneg=True),
                   sigma_q=enc.float("sigma_q", nonneg=True), sigma_qdot=enc.float("sigma_qdot", nonneg=True),
                   sigma_tau=ts.float("sigma_tau", nonneg=True),
                   cam_sigma=cam.float("sigma", nonneg=True), cam_T=cam.float("correlation_time", positive=True),
                   st_sigma=st.float("sigma", nonneg=True), st_T=st.float("correlation_time", positive=True),
                   sigma_gimbal_angle=vs.float("sigma_gimbal_angle", nonneg=True),
                   sigma_gimbal_rate=vs.float("sigma_gimbal_rate", nonneg=True),
                   sigma_wheel_speed=vs.float("sigma_wheel_speed", nonneg=True),
                   **cls._wrist(s))

    @staticmethod
    def _wrist(s) -> dict:
        if not s.has("wrist_ft"):
            return {}
        w = s.section("wrist_ft")
        return dict(wrist_enabled=w.bool("enabled"), wrist_sigma_force=w.float("sigma_force", nonneg=True),
                    wrist_sigma_torque=w.float("sigma_torque", nonneg=True))


class ExpCorrelated:
    """Exponentially correlated noise of eq. (77), sampled at rate f_a [Hz]."""

    def __init__(self, sigma: float, T: float, f_a: float, dim: int, rng: np.random.Generator):
        self.K = float(np.exp(-1.0 / (f_a * T)))
        self.sigma = sigma
        self.rng = rng
        self.eps = rng.normal(0.0, sigma, dim)        # stationary start

    def sample(self) -> np.ndarray:
        return self.step(self.draw())

    def draw(self) -> np.ndarray:
        """The white draw of the next sample (N(0, sigma) per axis)."""
        return self.rng.normal(0.0, self.sigma, self.eps.shape)

    def step(self, z: np.ndarray) -> np.ndarray:
        """The next sample from its white draw z (:meth:`draw`): eq. (77)."""
        self.eps = self.K * self.eps + np.sqrt(1.0 - self.K ** 2) * z
        return self.eps.copy()


@dataclass
class ImuSample:
    t_ns: int
    omega_m: np.ndarray      # gyro [rad/s], B
    f_m: np.ndarray          # accelerometer specific force [m/s^2], B


@dataclass
class JointSample:
    t_ns: int
    q: np.ndarray
    qdot: np.ndarray
    tau: np.ndarray


@dataclass
class VscmgSample:
    t_ns: int
    gamma: np.ndarray
    gamma_dot: np.ndarray
    omega_w: np.ndarray


@dataclass
class SlowSample:
    t_ns: int
    p_bt: np.ndarray | None       # camera [m], B
    quat_tb: np.ndarray | None    # star tracker (x y z w)


@dataclass
class SensorTruth:
    """The sensors' true error states (for filter consistency tests only)."""

    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    cam_eps: np.ndarray
    st_eps: np.ndarray


class Sensors:
    """All sensors; ``sample(truth, k)`` returns the measurements due at tick k."""

    def __init__(self, p: SensorParams, time: TimeParams, seed: int, noise: bool, dropouts=()):
        self.p = p
        self.time = time
        self.noise = noise
        self.dropouts = tuple(dropouts)      # scenario.SensorDropout: camera / star_tracker silent
        self.rng = {name: np.random.default_rng(np.random.SeedSequence([seed, sid]))
                    for name, sid in _STREAMS.items()}
        # the per-tick streams, drawn a block at a time (BlockDraws: the same values)
        self._draws = {name: BlockDraws(self.rng[name], "uniform" if name in _UNIFORM_STREAMS else "normal")
                       for name in _STREAMS if name not in ("cam", "st", "bias0")}
        dt = time.tick
        self.dt = dt
        # per-sample sigmas of the IMU [rad/s, m/s^2]: the bias random walks' (sigma sqrt(dt))
        # and the white noises' (density / sqrt(dt)), fixed by the tick
        self._imu_sigmas = (p.gyro_bias_rw * np.sqrt(dt), p.accel_bias_rw * np.sqrt(dt),
                            p.gyro_arw / np.sqrt(dt), p.accel_vrw / np.sqrt(dt))
        r0 = self.rng["bias0"]
        if noise:
            self.b_g = p.gyro_bias_0 * r0.choice([-1.0, 1.0], 3)
            self.b_a = p.accel_bias_0 * r0.choice([-1.0, 1.0], 3)
        else:
            self.b_g = np.zeros(3)
            self.b_a = np.zeros(3)
        self.cam = ExpCorrelated(p.cam_sigma, p.cam_T, time.slow_rate, 3, self.rng["cam"])
        self.st = ExpCorrelated(p.st_sigma, p.st_T, time.slow_rate, 3, self.rng["st"])
        if not noise:
            self.cam.eps[:] = 0.0
            self.st.eps[:] = 0.0
        self._r_imu = np.array(p.imu_position_b, float)      # (float64, contiguous: imu_kernel)
        imu_warm_up()           # compile or load the kernel now, not at the first sample
        self._pending = None          # (tick, draws, wrist draws) of prepare
        self._wrist_pending = None    # the wrist's of the tick sampled last, until wrist() adds it

    def _n(self, stream: str, sigma: float, n: int) -> np.ndarray:
        """n draws of N(0, sigma) from ``stream`` (zeros without noise)."""
        if not self.noise or sigma == 0.0:
            return np.zeros(n)
        return self._draws[stream].normal(sigma, n)

    def prepare(self, k: int, n_arm: int, k_vscmg: int) -> None:
        """Draw tick k's noise now, for ``sample(tr, k)`` and ``wrist(tr)`` to add: the
        same draws, each stream in its order, so the samples are bit for bit the ones
        drawn at sampling time (`spacebot sim` draws the next tick's while the plant
        steps). n_arm, k_vscmg: the joints and VSCMG units sampled."""
        self._pending = (k, self._draw(k, n_arm, k_vscmg), self._draw_wrist())

    def _draw(self, k: int, n: int, kv: int) -> tuple:
        """Every random draw of tick k's samples but the wrist's, each sensor's as its
        method below draws it: (imu, joints, vscmg, slow or None)."""
        return (self._draw_imu(), self._draw_joints(n), self._draw_vscmg(kv),
                self._draw_slow() if self.time.is_slow_sample(k) else None)

    def _draw_imu(self) -> tuple:
        """((gyro, accel) bias steps or None, (gyro, accel) white noise)."""
        s_bg, s_ba, s_g, s_a = self._imu_sigmas
        bias = (self._n("gyro", s_bg, 3), self._n("accel", s_ba, 3)) if self.noise else None
        return bias, (self._n("gyro", s_g, 3), self._n("accel", s_a, 3))

    def _draw_joints(self, n: int) -> tuple:
        """(torque noise, (q, qdot) encoder noise) of n joints."""
        p = self.p
        if self.noise and p.sigma_tau > 0:
            h = p.sigma_tau * np.sqrt(3.0)
            tau = self._draws["tau"].uniform(h, n)
        else:
            tau = np.zeros(n)
        return tau, (self._n("enc", p.sigma_q, n), self._n("enc", p.sigma_qdot, n))

    def _draw_vscmg(self, kv: int) -> tuple:
        p = self.p
        return (self._n("vscmg", p.sigma_gimbal_angle, kv), self._n("vscmg", p.sigma_gimbal_rate, kv),
                self._n("vscmg", p.sigma_wheel_speed, kv))

    def _draw_slow(self):
        """(camera, star tracker) white draws of eq. (77), or None without noise."""
        return (self.cam.draw(), self.st.draw()) if self.noise else None

    def _draw_wrist(self):
        p = self.p
        if not p.wrist_enabled:
            return None
        return np.concatenate((self._n("wrist", p.wrist_sigma_force, 3), self._n("wrist", p.wrist_sigma_torque, 3)))

    # each sensor's sample from the truth and its noise (drawn now when not given)
    def imu(self, tr: PlantTruth, noise: tuple | None = None) -> ImuSample:
        bias, white = self._draw_imu() if noise is None else noise
        if bias is not None:
            self.b_g = self.b_g + bias[0]
            self.b_a = self.b_a + bias[1]
        # eq. (74) at the IMU's point (imu_kernel: the numpy form's operations, compiled)
        omega_m, f_m = np.empty(3), np.empty(3)
        imu_measurement(_float3(tr.a_b), _float3(tr.omega_dot_b), _float3(tr.omega_b), self._r_imu,
                        _float3(self.b_g), _float3(self.b_a), _float3(white[0]), _float3(white[1]), omega_m, f_m)
        return ImuSample(tr.t_ns, omega_m, f_m)

    def joints(self, tr: PlantTruth, noise: tuple | None = None) -> JointSample:
        tau, enc = self._draw_joints(tr.q.size) if noise is None else noise
        return JointSample(tr.t_ns, tr.q + enc[0], tr.qdot + enc[1], tr.tau + tau)

    def vscmg(self, tr: PlantTruth, noise: tuple | None = None) -> VscmgSample:
        vs = self._draw_vscmg(tr.gamma.size) if noise is None else noise
        return VscmgSample(tr.t_ns, tr.gamma + vs[0], tr.gamma_dot + vs[1], tr.omega_w + vs[2])

    def slow(self, tr: PlantTruth, noise: tuple | None = None) -> SlowSample:
        white = self._draw_slow() if noise is None else noise
        R = pin.Quaternion(tr.quat_tb).toRotationMatrix()
        p_bt = -R.T @ tr.p_tb
        cam = self.cam.step(white[0]) if white is not None else np.zeros(3)
        st = self.st.step(white[1]) if white is not None else np.zeros(3)
        q_true = pin.Quaternion(tr.quat_tb)
        dq = pin.Quaternion(pin.exp3(st))            # body-frame error rotation
        q_m = (q_true * dq).normalized().coeffs().copy()
        t = tr.t_ns * 1e-9
        off = {d.sensor for d in self.dropouts if d.active(t)}
        return SlowSample(tr.t_ns, None if "camera" in off else p_bt + cam,
                          None if "star_tracker" in off else q_m)

    def sample(self, tr: PlantTruth, k: int):
        """(imu, joints, vscmg, slow-or-None) for tick k; a slow sample's field is None
        while that sensor is in a scenario dropout. The noise is the one :meth:`prepare`
        drew for tick k, or drawn now."""
        pending = self._pending
        if pending is not None:
            if pending[0] != k:
                raise RuntimeError(f"Sensors.sample: tick {k}'s sample, but the noise drawn is tick {pending[0]}'s")
            draws = pending[1]
            sizes = (draws[1][0].size, draws[2][0].size)
            if sizes != (tr.q.size, tr.gamma.size):
                raise RuntimeError(f"Sensors.sample: noise drawn for {sizes[0]} joints and {sizes[1]} VSCMG "
                                   f"units, the truth has {tr.q.size} and {tr.gamma.size}")
            self._pending = None
            self._wrist_pending = pending[2]
        else:
            draws = self._draw(k, tr.q.size, tr.gamma.size)
        imu, joints, vscmg, slow = draws
        return (self.imu(tr, imu), self.joints(tr, joints), self.vscmg(tr, vscmg),
                self.slow(tr, slow) if self.time.is_slow_sample(k) else None)

    def wrist(self, tr: PlantTruth) -> np.ndarray | None:
        """Wrist F/T sample (f [N], m [N m] about the EE link origin, EE frame), or None
        when the sensor is not fitted (its noise: :meth:`prepare`'s for this tick, if it
        drew it)."""
        if not self.p.wrist_enabled:
            return None
        noise, self._wrist_pending = self._wrist_pending, None
        if noise is None:
            noise = self._draw_wrist()
        w = np.zeros(6) if tr.wrist_wrench is None else np.asarray(tr.wrist_wrench, float)
        return w + noise

    def truth(self) -> SensorTruth:
        return SensorTruth(self.b_g.copy(), self.b_a.copy(), self.cam.eps.copy(), self.st.eps.copy())
