"""The one time scheme of the suite (README "How time works").

Simulated time is an integer count of nanoseconds, published by the plant on /clock.
The control tick runs at ``control_rate`` (200 Hz): at each tick time t_k the plant
publishes its truth, the sensors sample, the filters, observer, isolator, mode switcher,
controller and allocator compute in that order (the controller on the mode switcher's
output of an earlier tick when ``escape_delay_ticks`` > 0, below), and the allocator's ActuatorCommand
stamped t_k releases the plant, which then integrates ``plant_steps_per_tick`` RK4
steps (1 kHz) to t_{k+1}. Nothing advances before the command of the current tick has
arrived (lock-step), so a run is a pure function of scenario and seed.

``actuation_delay_ticks`` = D > 0 models a flight computer's output latency: the
command computed from the samples of t_k is applied over [t_{k+D}, t_{k+D+1}] (zero
before t_D), so the plant steps to t_{k+1} once the command of t_{k+1-D} is in, and D + 1
ticks are in flight along the chain at once (in lock-step too: the run is still a pure
function of scenario, seed and D).

``escape_delay_ticks`` = E (1 by default) takes the detection branch off the control
loop's critical path: the controller at t_k uses the mode switcher's output
(``/control/escape``: mode and reaction latch) of t_{k-E} (the initial mode before t_E), so
observer, isolator and mode switcher run beside the controller and allocator instead of
before them, as a flight computer runs its fault detection beside the control task and
applies a mode change at the next control cycle. The reaction then starts E ticks (5 ms
each) after the mode switch; E = 0 is the paper's loop, everything in one chain.

The velocity filter takes the attitude filter's gyro bias of t_{k-1} (it changes only at
star-tracker updates), so the two filters run side by side (runner/pipeline.py).

Slow sensors (star tracker, camera at ``slow_rate`` = 3 Hz) sample at the first tick at
or after each ``j / slow_rate``; with 200 / 3 not an integer their spacing alternates
between 66 and 67 ticks, and their count over any whole second is exactly 3.
The thruster PWM period starts every ``pwm_period / tick`` ticks.
"""
from __future__ import annotations

from dataclasses import dataclass

from .config import Config

NS = 1_000_000_000


@dataclass(frozen=True)
class TimeParams:
    """Rates of the suite [Hz] (config/sim.yaml ``time``)."""

    plant_rate: int
    control_rate: int
    slow_rate: int
    alarm_rate: int
    diagnostics_rate: int
    actuation_delay_ticks: int = 0     # [ticks] command computed at t_k applied from t_{k+D}
    escape_delay_ticks: int = 0        # [ticks] the controller at t_k uses the mode switcher's output of t_{k-E}

    @classmethod
    def from_config(cls, cfg: Config) -> "TimeParams":
        s = cfg.section("time")
        s.check_keys(["plant_rate", "control_rate", "slow_rate", "alarm_rate", "diagnostics_rate",
                      "actuation_delay_ticks", "escape_delay_ticks"])
        p = cls(plant_rate=s.int("plant_rate", positive=True),
                control_rate=s.int("control_rate", positive=True),
                slow_rate=s.int("slow_rate", positive=True),
                alarm_rate=s.int("alarm_rate", positive=True),
                diagnostics_rate=s.int("diagnostics_rate", positive=True),
                actuation_delay_ticks=s.int("actuation_delay_ticks"),
                escape_delay_ticks=s.int("escape_delay_ticks"))
        for key in ("actuation_delay_ticks", "escape_delay_ticks"):
            if getattr(p, key) < 0:
                raise s.error(key, f"must be 0 or more, got {getattr(p, key)}")
        if p.plant_rate % p.control_rate:
            raise s.error("plant_rate", "must be a multiple of control_rate")
        if NS % p.plant_rate:
            raise s.error("plant_rate", "must divide 1e9 (integer nanosecond steps)")
        if p.control_rate % p.alarm_rate or p.control_rate % p.diagnostics_rate:
            raise s.error("alarm_rate", "alarm_rate and diagnostics_rate must divide control_rate")
        return p

    @property
    def tick_ns(self) -> int:
        return NS // self.control_rate

    @property
    def tick(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate

    @property
    def actuation_delay_ns(self) -> int:
        """How long after its stamp a command is applied [ns] (``actuation_delay_ticks``)."""
        return self.actuation_delay_ticks * self.tick_ns

    @property
    def plant_step_ns(self) -> int:
        return NS // self.plant_rate

    @property
    def plant_step(self) -> float:
        return self.plant_step_ns * 1e-9

    @property
    def plant_steps_per_tick(self) -> int:
        return self.plant_rate // self.control_rate

    def tick_time_ns(self, k: int) -> int:
        return k * self.tick_ns

    def n_ticks(self, duration: float) -> int:
        """Ticks in a run of ``duration`` seconds (t_0 = 0 ... t_N = duration)."""
        return int(round(duration * self.control_rate))

    def is_slow_sample(self, k: int) -> bool:
        """True at the first tick at or after each j / slow_rate (j = 0, 1, ...)."""
        c, s = self.control_rate, self.slow_rate
        if k == 0:
            return True
        # a slow instant j/s lies in (t_{k-1}, t_k]  <=>  floor(k s / c) > floor((k-1) s / c)
        return (k * s) // c != ((k - 1) * s) // c

    def every(self, k: int, rate: int) -> bool:
        """True on ticks that are a multiple of control_rate / rate."""
        return k % (self.control_rate // rate) == 0

    def pwm_ticks(self, pwm_period: float) -> int:
        """Control ticks per thruster PWM period of ``pwm_period`` [s]."""
        return int(round(pwm_period * self.control_rate))

    def is_pwm_start(self, k: int, pwm_period: float) -> bool:
        return k % max(self.pwm_ticks(pwm_period), 1) == 0


def stamp_to_ns(sec: int, nanosec: int) -> int:
    return int(sec) * NS + int(nanosec)


def ns_to_stamp(t_ns: int) -> tuple[int, int]:
    return int(t_ns // NS), int(t_ns % NS)
