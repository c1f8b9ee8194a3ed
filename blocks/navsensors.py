"""Navigation sensors with data-sheet noise models: IMU, GPS, Barometer, Magnetometer.

Each is a sampled block with its own `sample_time` (a multiple of the base step, or -1 for
the base step): it reads its inputs at its sample hits and holds its outputs in between.
Noise comes from the engine's counter-based generator (``ops.gaussian``, engine/model/noise.py,
also ``blockrun.blocks.sensors.gaussian_noise``): draw e of sample j of an instance with seed s
is ``gaussian_noise(s, j, e)``, a pure function, so a run repeats exactly, a snapshot replays
the same noise, a batch equals separate runs and every backend (numba included) draws the same
numbers bit for bit; give each instance of a Monte Carlo batch its own `seed`.

Noise as data sheets define it:
- white noise of density N [unit/sqrt(Hz)] sampled at Ts has the per-sample standard deviation
  ``N / sqrt(Ts)`` (its Allan deviation is ``N / sqrt(tau)``);
- a bias random walk of density K [unit/s/sqrt(Hz)] is the discrete state
  ``b[j+1] = b[j] + K sqrt(Ts) w[j]``, w standard normal (Allan deviation ``K sqrt(tau / 3)``).

Default values and their sources are in docs/sensors.md; in short: IMU = TDK InvenSense
ICM-20602 (DS-000176), GPS = u-blox NEO-M8N, Barometer = TE/MEAS MS5611-01BA03,
Magnetometer = Honeywell HMC5883L. Units are SI (the magnetic field in microtesla).
"""
from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field

from blockrun.engine import INHERIT, Array, Bounds, Length, ParamsModel, Port, Scalar, ShapeError, register
from blockrun.engine.base import limits
from blockrun.engine.model.block import param_error, shape_text

from .discrete import SampleTime, _Sampled
from .quadcopter import _non_negative, _positive
from .rigidbody import rotation_columns
from .sensors import Offset, Seed, Std, gaussian_noise

G0 = 9.80665                 #: standard gravity [m/s^2], for data-sheet figures in g
DEG = math.pi / 180.0

# TDK InvenSense ICM-20602 data sheet (DS-000176 rev. 1.0): gyro rate noise spectral density
# 0.004 dps/sqrt(Hz), accelerometer noise spectral density 100 ug/sqrt(Hz), full-scale ranges
# +-2000 dps and +-16 g, output data rate 1 kHz. The data sheet gives no in-run bias stability;
# the bias random walks are those of the Kalibr / rotors_simulator IMU model (ADIS16448-derived).
IMU_SAMPLE_TIME = 1e-3
GYRO_NOISE_DENSITY = 0.004 * DEG                 # 6.98e-5 rad/s/sqrt(Hz)
GYRO_BIAS_RANDOM_WALK = 2.0 * 4.0 / 3600.0 * DEG  # 3.88e-5 rad/s^2/sqrt(Hz)
GYRO_RANGE = 2000.0 * DEG                        # 34.9 rad/s
ACCEL_NOISE_DENSITY = 100e-6 * G0                # 9.81e-4 m/s^2/sqrt(Hz)
ACCEL_BIAS_RANDOM_WALK = 6.0e-3                  # m/s^3/sqrt(Hz)
ACCEL_RANGE = 16.0 * G0                          # 156.9 m/s^2

# u-blox NEO-M8N data sheet: horizontal position accuracy 2.5 m CEP (sigma = CEP / 1.1774 per
# axis for a circular Gaussian), velocity accuracy 0.05 m/s, navigation update up to 10 Hz.
# The vertical figure is not in the data sheet: twice the horizontal one (typical VDOP / HDOP).
GPS_SAMPLE_TIME = 0.2
GPS_HORIZONTAL_STD = 2.5 / 1.1774
GPS_POSITION_STD = [GPS_HORIZONTAL_STD, GPS_HORIZONTAL_STD, 2.0 * GPS_HORIZONTAL_STD]
GPS_VELOCITY_STD = 0.05

# MS5611-01BA03 data sheet: resolution RMS 0.012 mbar at OSR 4096 (1.2 Pa, i.e. 0.10 m near sea
# level, dp/dz = rho g = 12 Pa/m: "high resolution module, 10 cm"), conversion 8.22 ms, read
# alternately with the temperature: 50 Hz. Long-term stability +-1 mbar/yr (8.3 m/yr) read as a
# random walk reaching that in a year: 8.3 m / sqrt(3.156e7 s) = 1.5e-3 m/s/sqrt(Hz).
BARO_SAMPLE_TIME = 0.02
BARO_NOISE_STD = 0.10
BARO_BIAS_RANDOM_WALK = 1.5e-3

# HMC5883L data sheet: noise floor 2 milligauss (0.2 uT) standard deviation; single-measurement
# mode up to 160 Hz (50 Hz here). The world field: horizontal 20 uT along X_W (magnetic north),
# 45 uT down (a mid-latitude northern field, inclination 66 degrees).
MAG_SAMPLE_TIME = 0.02
MAG_NOISE_STD = 0.2
FIELD_WORLD = [20.0, 0.0, -45.0]


Vec3 = Offset

_TS_DOC = "sample time Ts > 0 (a multiple of the base step), or -1 for the base step [s]"
_SEED_DOC = "noise seed, a whole number; may differ per batch instance [-]"


def _whole_steps(value: float, dt: float) -> int | None:
    """value / dt when it is a whole number of steps (to rounding), else None."""
    if not value / dt <= limits.get("steps"):  # also an infinite ratio
        return None
    m = round(value / dt)
    return m if abs(m * dt - value) <= 1e-9 * max(value, dt) else None


class _NavSensor(_Sampled):
    """Shape checks, seeds and noise draws shared by the navigation sensors (not registered)."""

    family = "sensors"
    runtime_params = ("seed",)  # bind casts it to the uint64 counter seed_col

    def infer_shapes(self, in_shapes):
        for port, s in zip(self.input_ports(), in_shapes):
            if s is not None and tuple(s) != port.shape:
                raise ShapeError(f"{port.name} is a {shape_text(tuple(s))}; expected a "
                                 f"{shape_text(port.shape)}", port.name)
        return self.fallback_shapes()

    def fallback_shapes(self):
        return [port.shape for port in self.output_ports()]

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        p.seed_col = p.seed.astype(np.uint64)[:, None]  # (N, 1) against the element axis
        return p

    @staticmethod
    def _noise(p, sample, first: int, count: int) -> np.ndarray:
        """Standard normal draws (N, count) of elements first.. of `sample`."""
        return gaussian_noise(p.seed_col, sample, np.arange(first, first + count))


# -- IMU ------------------------------------------------------------------------------------------


class _IMUParams(ParamsModel):
    sample_time: SampleTime = Field(IMU_SAMPLE_TIME, description=_TS_DOC)
    gyro_noise_density: Std = Field(GYRO_NOISE_DENSITY, description="gyro white-noise density N_g, a number "
                                    "or one per axis [rad/s/sqrt(Hz)]")
    gyro_bias_random_walk: Std = Field(GYRO_BIAS_RANDOM_WALK, description="gyro bias random walk K_g, a "
                                       "number or one per axis [rad/s^2/sqrt(Hz)]")
    gyro_bias: Vec3 = Field(0.0, description="gyro bias at t = 0, a number or one per axis [rad/s]")
    gyro_range: _positive("rad/s") = Field(GYRO_RANGE, description="gyro full scale: readings "
                                                  "saturate at +-gyro_range [rad/s]")
    accel_noise_density: Std = Field(ACCEL_NOISE_DENSITY, description="accelerometer white-noise density "
                                     "N_a, a number or one per axis [m/s^2/sqrt(Hz)]")
    accel_bias_random_walk: Std = Field(ACCEL_BIAS_RANDOM_WALK, description="accelerometer bias random "
                                        "walk K_a, a number or one per axis [m/s^3/sqrt(Hz)]")
    accel_bias: Vec3 = Field(0.0, description="accelerometer bias at t = 0, a number or one per axis [m/s^2]")
    accel_range: _positive("m/s^2") = Field(ACCEL_RANGE, description="accelerometer full scale: "
                                                   "readings saturate at +-accel_range [m/s^2]")
    seed: Seed = Field(0.0, description=_SEED_DOC)


@register
class IMU(_NavSensor):
    """Strapdown gyro and accelerometer: ``gyro = sat(rates + b_g + n_g)``, ``accel = sat(f + b_a + n_a)``.

    At each sample j (t = j Ts): the white noises have the per-sample standard deviations
    ``N_g / sqrt(Ts)`` and ``N_a / sqrt(Ts)`` (N the data sheet's noise density); the biases
    b_g, b_a are the discrete state, starting at `gyro_bias`, `accel_bias` and walking
    ``b[j+1] = b[j] + K sqrt(Ts) w[j]`` (K the bias random walk); ``sat`` clips each axis to
    +-range (the full scale). Defaults: TDK ICM-20602 (0.004 dps/sqrt(Hz), 100 ug/sqrt(Hz),
    +-2000 dps, +-16 g, 1 kHz; bias walks from the Kalibr/rotors IMU model), see docs/sensors.md.
    Ports: ``rates`` (float, vector of 3: body rates p, q, r [rad/s]), ``specific_force``
    (float, vector of 3: body frame [m/s^2], QuadcopterRigidBody's) -> ``gyro`` (vector of 3
    [rad/s]), ``accel`` (vector of 3 [m/s^2]). Noise elements: white gyro 0-2, white accel
    3-5, gyro walk 6-8, accel walk 9-11.
    """

    example = {"sample_time": 0.01}
    inputs = (Port("rates", shape=(3,), unit="rad/s", description="true body rates"),
              Port("specific_force", shape=(3,), unit="m/s^2",
                   description="true specific force, body frame"))
    outputs = (Port("gyro", shape=(3,), unit="rad/s"), Port("accel", shape=(3,), unit="m/s^2"))
    Params = _IMUParams
    broadcast_params = ("gyro_noise_density", "gyro_bias_random_walk", "gyro_bias", "gyro_range",
                        "accel_noise_density", "accel_bias_random_walk", "accel_bias", "accel_range")

    def dstate_shape(self, p):
        return (6,)

    def initial_dstate(self, p):
        n = p.batch_size
        return np.concatenate([np.broadcast_to(p.gyro_bias, (n, 3)), np.broadcast_to(p.accel_bias, (n, 3))],
                              axis=1)

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        root = math.sqrt(p.Ts)
        with np.errstate(over="ignore"):  # an absurd density gives infinite noise: a fault the run names
            p.white = np.concatenate([np.broadcast_to(p.gyro_noise_density / root, (n, 3)),
                                      np.broadcast_to(p.accel_noise_density / root, (n, 3))], axis=1)
            p.walk = np.concatenate([np.broadcast_to(p.gyro_bias_random_walk * root, (n, 3)),
                                     np.broadcast_to(p.accel_bias_random_walk * root, (n, 3))], axis=1)
        return p

    def output(self, t, u, x, xd, p):
        j = round(t / p.Ts)
        noisy = xd + p.white * self._noise(p, j, 0, 6)
        gyro = np.clip(u[0] + noisy[:, 0:3], -p.gyro_range, p.gyro_range)
        accel = np.clip(u[1] + noisy[:, 3:6], -p.accel_range, p.accel_range)
        return gyro, accel

    def update(self, t, u, x, xd, p):
        return xd + p.walk * self._noise(p, round(t / p.Ts), 6, 6)


# -- GPS ------------------------------------------------------------------------------------------


class _GPSParams(ParamsModel):
    sample_time: SampleTime = Field(GPS_SAMPLE_TIME, description="time between fixes Ts > 0 (a multiple "
                                    "of the base step), or -1 for the base step [s]")
    position_std: Std = Field(GPS_POSITION_STD, description="position noise standard deviation, a number "
                              "or one per axis (x, y, z) [m]")
    velocity_std: Std = Field(GPS_VELOCITY_STD, description="velocity noise standard deviation, a number "
                              "or one per axis [m/s]")
    latency: _non_negative("s") = Field(0.0, description="delay from a fix to its output, a whole "
                                               "number of base steps [s]")
    seed: Seed = Field(0.0, description=_SEED_DOC)


@register
class GPS(_NavSensor):
    """Satellite fixes every Ts, delivered `latency` later: ``position = r(t_j) + n_r``, ``velocity = v(t_j) + n_v``.

    Fix j is taken at ``t_j = j Ts`` from the true position and velocity plus independent
    Gaussian noise (standard deviations `position_std`, `velocity_std`; noise elements 0-2 and
    3-5 of sample j) and is the output from ``t_j + latency`` until the next one arrives.
    `latency` must be a whole number of base steps dt (checked at compile): the block runs at
    the base step and delays the held fix by ``n = latency / dt`` steps exactly, through a delay
    line in its discrete state ``[z[0], z[k-m], ..., z[k-1]]``, m = max(n, 1) (z the
    undelayed held fix, 6 floats each; the line moves by one fix a step, without a branch per
    value). Before the first fix arrives (t < latency) the output is fix 0, z[0]: the body is
    taken to have been at its initial state before t = 0. `sample_time` and `latency`
    must be the same for every batch instance. Defaults: u-blox NEO-M8N (2.5 m CEP horizontal,
    0.05 m/s), 5 Hz, see docs/sensors.md.
    Ports: ``position`` (float, vector of 3 [m]), ``velocity`` (float, vector of 3 [m/s]) ->
    ``position`` (vector of 3 [m]), ``velocity`` (vector of 3 [m/s]).
    """

    inputs = (Port("position", shape=(3,), unit="m"), Port("velocity", shape=(3,), unit="m/s"))
    outputs = (Port("position", shape=(3,), unit="m"), Port("velocity", shape=(3,), unit="m/s"))
    Params = _GPSParams
    broadcast_params = ("position_std", "velocity_std")

    def sample_time(self):
        return INHERIT  # the fixes are Ts apart, but latency is counted in base steps

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        ts = dt if float(self.params.sample_time) == INHERIT else float(self.params.sample_time)
        every = _whole_steps(ts, dt)
        if every is None:
            raise param_error("sample_time", f"sample_time {ts:g} s is not a whole multiple of the step "
                              f"dt = {dt:g} s", "use a multiple of dt, or change dt")
        lat = np.asarray(values.get("latency", self.params.latency), dtype=float)
        if np.any(lat != float(self.params.latency)):
            raise param_error("latency", "latency must be the same for every batch instance (it sets the "
                              f"delay line's length), got {np.unique(lat).tolist()}",
                              "run the latencies as separate simulations")
        latency = float(self.params.latency)
        if not latency / dt <= limits.get("steps"):
            raise param_error("latency", f"latency {latency:g} s is more than {limits.get('steps'):,} steps "
                              f"of dt = {dt:g} s", "a GPS latency is a fraction of a second")
        delay = _whole_steps(latency, dt)
        if delay is None:
            raise param_error("latency", f"latency {latency:g} s is not a whole number of steps dt = {dt:g} s",
                              f"use a multiple of dt such as {math.floor(latency / dt) * dt:g} s, or change dt")
        size = 6 * (1 + max(delay, 1))
        if size > limits.get("signal_size"):
            raise param_error("latency", f"latency {latency:g} s is {delay:,} steps of dt = {dt:g} s: a delay "
                              f"line of {size:,} values, more than the signal_size limit "
                              f"{limits.get('signal_size'):,}", limits.how_to_raise("signal_size"))
        p.every, p.delay = every, delay
        p.std = np.concatenate([np.broadcast_to(p.position_std, (n, 3)), np.broadcast_to(p.velocity_std, (n, 3))],
                               axis=1)
        return p

    def dstate_shape(self, p):
        return (6 * (1 + max(p.delay, 1)),)

    def initial_dstate(self, p):
        return 0.0  # fix 0 is stored at the first step (k = 0); the line fills from then on

    def _fixes(self, t, u, xd, p):
        """(k, fix 0, the held fix z[k] of this step, the line z[k-m] .. z[k-1] of the state)."""
        k = round(t / p.base_dt)
        fix = np.concatenate([u[0], u[1]], axis=1) + p.std * self._noise(p, k // p.every, 0, 6)
        line = xd[:, 6:]
        now = np.where(k % p.every == 0, fix, line[:, -6:])  # a new fix at every sample hit
        first = np.where(k == 0, now, xd[:, 0:6])
        return k, first, now, line

    def output(self, t, u, x, xd, p):
        k, first, now, line = self._fixes(t, u, xd, p)
        if p.delay == 0:
            out = now
        else:  # z[k-n], or fix 0 while k < n (the body was at its initial state before t = 0)
            out = np.where(k >= p.delay, line[:, 0:6], first)
        return out[:, 0:3], out[:, 3:6]

    def update(self, t, u, x, xd, p):
        k, first, now, line = self._fixes(t, u, xd, p)
        return np.concatenate([first, line[:, 6:], now], axis=1)  # the line moves on by one fix


# -- Barometer ------------------------------------------------------------------------------------


class _BarometerParams(ParamsModel):
    sample_time: SampleTime = Field(BARO_SAMPLE_TIME, description=_TS_DOC)
    noise_std: _non_negative("m") = Field(BARO_NOISE_STD, description="altitude noise standard "
                                                 "deviation per sample [m]")
    bias_random_walk: _non_negative("m/s/sqrt(Hz)") = Field(
        BARO_BIAS_RANDOM_WALK, description="altitude bias random walk K [m/s/sqrt(Hz)]")
    bias: Annotated[Scalar, Bounds()] = Field(0.0, description="altitude bias at t = 0 [m]")
    seed: Seed = Field(0.0, description=_SEED_DOC)


@register
class Barometer(_NavSensor):
    """Barometric altitude: ``altitude = z + b + n``, with a random-walk bias b.

    At each sample j: n has the standard deviation `noise_std` (noise element 0 of sample j);
    the bias is the discrete state, starting at `bias` and walking
    ``b[j+1] = b[j] + K sqrt(Ts) w[j]`` (K = `bias_random_walk`, element 1). Defaults: MS5611
    at OSR 4096 (0.012 mbar RMS = 0.10 m), 50 Hz, drift from its +-1 mbar/yr long-term
    stability, see docs/sensors.md.
    Ports: ``position`` (float, vector of 3, world, Z up [m]) -> ``altitude`` (float, scalar [m]).
    """

    inputs = (Port("position", shape=(3,), unit="m"),)
    outputs = (Port("altitude", shape=(), unit="m"),)
    Params = _BarometerParams

    def dstate_shape(self, p):
        return ()

    def initial_dstate(self, p):
        return p.bias

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        p.walk = p.bias_random_walk * math.sqrt(p.Ts)
        return p

    def output(self, t, u, x, xd, p):
        return u[0][:, 2] + xd + p.noise_std * self._noise(p, round(t / p.Ts), 0, 1)[:, 0]

    def update(self, t, u, x, xd, p):
        return xd + p.walk * self._noise(p, round(t / p.Ts), 1, 1)[:, 0]


# -- Magnetometer ---------------------------------------------------------------------------------


class _MagnetometerParams(ParamsModel):
    sample_time: SampleTime = Field(MAG_SAMPLE_TIME, description=_TS_DOC)
    field_world: Annotated[Array, Length(3), Bounds()] = Field(
        FIELD_WORLD, description="the magnetic field in the world frame (X_W magnetic north, Z_W up) [uT]")
    noise_std: Std = Field(MAG_NOISE_STD, description="noise standard deviation, a number or one per axis [uT]")
    bias: Vec3 = Field(0.0, description="constant offset (hard iron), a number or one per axis [uT]")
    seed: Seed = Field(0.0, description=_SEED_DOC)


@register
class Magnetometer(_NavSensor):
    """Three-axis magnetometer: ``field = R(q)^T field_world + bias + n``, in the body frame.

    R(q) is the body -> world rotation of the unit quaternion q = (w, x, y, z) (as
    QuadcopterRigidBody's); n has the standard deviation `noise_std` (noise elements 0-2 of
    sample j). At the identity attitude the reading is field_world (+ bias + noise).
    Defaults: HMC5883L (2 mG = 0.2 uT noise floor), 50 Hz, a 49 uT field inclined 66
    degrees, see docs/sensors.md.
    Ports: ``quaternion`` (float, vector of 4: w, x, y, z [1]) -> ``field`` (vector of 3, body [uT]).
    """

    inputs = (Port("quaternion", shape=(4,), unit="1"),)
    outputs = (Port("field", shape=(3,), unit="uT"),)
    Params = _MagnetometerParams
    broadcast_params = ("noise_std", "bias")

    def output(self, t, u, x, xd, p):
        q = u[0]
        r = rotation_columns(q[:, 0], q[:, 1], q[:, 2], q[:, 3])
        m = p.field_world
        body = np.stack([r[0] * m[:, 0] + r[3] * m[:, 1] + r[6] * m[:, 2],
                         r[1] * m[:, 0] + r[4] * m[:, 1] + r[7] * m[:, 2],
                         r[2] * m[:, 0] + r[5] * m[:, 1] + r[8] * m[:, 2]], axis=1)  # R^T m
        return body + p.bias + p.noise_std * self._noise(p, round(t / p.Ts), 0, 3)
