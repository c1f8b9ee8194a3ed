"""Virtual sensors (the paper's section 4): PositionSensor, AttitudeSensor, AngularRateSensor.

Each sensor passes a true 3-vector through a measurement model

    measured = true + bias + noise,     noise[e] ~ N(0, noise_std[e]^2),

with `bias` and `noise_std` scalars or 3-vectors in the signal's unit. Ideal by default
(``bias = noise_std = 0``, no `sample_time`): the output equals the input and is computed at
every solver stage, like any continuous block.

Sampling: with ``sample_time = Ts`` (a positive multiple of the base step, or -1 for the base
step) the outputs are computed only at the sample hits t_j = j * Ts and held in between, as in
Simulink's sampled blocks. A noisy sensor without a `sample_time` is sampled at the base step
dt: noise is one draw per sample, held until the next one (white noise evaluated at each
solver stage would make the solver's stages disagree and cost RK4 its order).

Noise is deterministic and pure: element e of sample j of an instance with seed s is a function
of (s, j, e) only, j = round(t / Ts) (Ts the sample time, or dt). So a run repeats exactly, a
snapshot/restore replays the same noise, and a batch of N instances equals N single runs.
`seed` is a *numeric* parameter (a whole number 0 <= seed < 2**53) so that it may differ per
batch instance: give each instance of a Monte Carlo batch its own seed (e.g.
``batch=[{"sensor.seed": i} for i in range(N)]``); instances with the same seed see the same
noise. `sample_time` must be the same for every batch instance (the engine schedules one
sample time per block).
"""
from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from blockrun.engine import INHERIT, Array, Block, Bounds, Length, ParamsModel, Port, Scalar, ShapeError, ops, register
from blockrun.engine.model.block import shape_text
from blockrun.engine.model.params import field_error

# -- the noise generator -------------------------------------------------------------------------

#: ``gaussian_noise(seed, sample, element)``: the engine's counter-based standard normal numbers
#: (splitmix64 and Box-Muller, one definition for every backend: engine/model/noise.py)
gaussian_noise = ops.gaussian


# -- params -----------------------------------------------------------------------------------------


#: The sensors measure 3-vectors: a number (every axis) or one value per axis.
Std = Annotated[Array, Length(3, number=True), Bounds(ge=0)]
Offset = Annotated[Array, Length(3, number=True), Bounds()]
Seed = Annotated[Scalar, Bounds(ge=0, lt=2 ** 53, whole=True)]
SampleTime = Annotated[Optional[Scalar], Bounds(gt=0, or_value=INHERIT)]

_TS_DOC = ("sample time Ts > 0 (a multiple of the base step), -1 for the base step, or unset: "
           "continuous when ideal, the base step when noisy [s]")


class _SensorParams(ParamsModel):
    sample_time: SampleTime = Field(None, description=_TS_DOC)
    noise_std: Std = Field(0.0, description="standard deviation of the Gaussian noise, a number or "
                                            "one per axis [signal unit]")
    bias: Offset = Field(0.0, description="constant offset added to the reading, a number or one per axis "
                                          "[signal unit]")
    seed: Seed = Field(0.0, description="noise seed, a whole number; may differ per batch instance [-]")


# -- the shared measurement model ------------------------------------------------------------------


class _Sensor(Block):
    """Sampling, bias and noise shared by the sensors (not registered)."""

    family = "sensors"
    example = {"noise_std": 0.01, "seed": 2}  # noisy, so that the conformance test covers the noise
    Params = _SensorParams
    broadcast_params = ("noise_std", "bias")
    #: Params whose nonzero value makes the sensor noisy (hence sampled).
    noise_fields: ClassVar[tuple[str, ...]] = ("noise_std",)
    runtime_params = ("seed",)  # bind casts it to the uint64 counter seed_col

    def _always_sampled(self) -> bool:
        return False

    def infer_shapes(self, in_shapes):
        for port, s in zip(self.input_ports(), in_shapes):
            if s is not None and tuple(s) != port.shape:
                raise ShapeError(f"{port.name} is a {shape_text(tuple(s))}; "
                                 f"expected a {shape_text(port.shape)}", port.name,
                                 "the sensors measure 3-vectors (x, y, z components)")
        return [port.shape for port in self.output_ports()]

    def sample_time(self):
        ts = self.params.sample_time
        if ts is not None:
            return INHERIT if ts == INHERIT else float(ts)
        noisy = any(np.any(np.asarray(getattr(self.params, f)) != 0) for f in self.noise_fields)
        return INHERIT if noisy or self._always_sampled() else None

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        name = type(self).type_name
        if "sample_time" in values and np.any(values["sample_time"] != float(self.params.sample_time)):
            raise ValueError(f"{name}: sample_time must be the same for every batch instance, "
                             f"got {np.unique(values['sample_time']).tolist()}")
        p.noisy = any(bool(np.any(getattr(p, f) != 0)) for f in self.noise_fields)
        ts = self.sample_time()
        if p.noisy and ts is None:
            # Whether to sample is decided once for the block, from the first instance.
            raise ValueError(f"{name}: noise is zero in the first batch instance but not in all of them, "
                             "so it would not be sampled; set sample_time (e.g. -1 for the base step)")
        p.Ts = float(ts) if ts is not None and ts != INHERIT else dt
        p.seed_col = p.seed.astype(np.uint64)[:, None]  # (N, 1) against the element axis
        # a zero offset is left out, so an ideal sensor passes its input through unchanged
        # (true + 0.0 would turn a true -0.0 into +0.0) and costs nothing in generated code
        p.offset = {f: bool(np.any(getattr(p, f) != 0)) for f in ("bias", "velocity_bias") if hasattr(p, f)}
        return p

    def _measure(self, t: float, true: np.ndarray, std: np.ndarray, bias: str, p: Any,
                 first_element: int = 0) -> np.ndarray:
        """``true + bias + std * z`` with z the sample's noise for elements first_element.. +3;
        `bias` names the offset param."""
        out = true + getattr(p, bias) if p.offset[bias] else true
        if p.noisy:
            j = round(t / p.Ts)
            out = out + std * gaussian_noise(p.seed_col, j, np.arange(first_element, first_element + 3))
        return out


# -- the sensors ------------------------------------------------------------------------------------


class _PositionParams(_SensorParams):
    velocity_mode: Literal["true", "differentiate"] = Field(
        "true", description="'true': measure the velocity input; 'differentiate': difference the sampled "
                            "measured positions, (p_j - p_{j-1}) / Ts, as the paper's sensor does")
    velocity_noise_std: Std = Field(0.0, description="velocity noise standard deviation, a number or one "
                                                     "per axis; velocity_mode 'true' only [m/s]")
    velocity_bias: Offset = Field(0.0, description="velocity offset, a number or one per axis; "
                                                   "velocity_mode 'true' only [m/s]")

    @model_validator(mode="after")
    def _check(self):
        if self.velocity_mode == "differentiate":
            for f in ("velocity_noise_std", "velocity_bias"):
                if np.any(np.asarray(getattr(self, f)) != 0):
                    raise field_error(self, f, f"{f} must be 0 with velocity_mode 'differentiate': the "
                                               "velocity is then the difference of the measured positions "
                                               "and inherits their bias (none) and noise "
                                               "(std sqrt(2) * noise_std / Ts)")
        return self


@register
class PositionSensor(_Sensor):
    """Measure position and linear velocity: ``position = p + bias + noise``, velocity per `velocity_mode`.

    ``velocity_mode: true``: ``velocity = v + velocity_bias + velocity_noise`` (independent noise).
    ``velocity_mode: differentiate`` (the paper's sensor, "linear velocities by differentiation of
    the receiving values"): the sensor is always sampled (the base step unless `sample_time` is
    set) and ``velocity_j = (position_j - position_{j-1}) / Ts`` from the measured positions; the
    first sample reads 0; position noise reaches the velocity amplified (std sqrt(2) noise_std / Ts).
    The previous measured position and a "have one" flag are the discrete state
    ``[p_{j-1}(3), flag]``. The ``velocity`` input is then not read: it stays a port (so a
    diagram's wiring does not change with the mode) but has no feedthrough.
    Ports: ``position`` (float, 3) [m], ``velocity`` (float, 3) [m/s] -> ``position`` (float, 3) [m],
    ``velocity`` (float, 3) [m/s]. Sampling, noise and seeds: see the module docstring.
    """

    outputs = (Port("position", shape=(3,), unit="m"), Port("velocity", shape=(3,), unit="m/s"))
    Params = _PositionParams
    broadcast_params = ("noise_std", "bias", "velocity_noise_std", "velocity_bias")
    noise_fields = ("noise_std", "velocity_noise_std")

    def _differentiate(self) -> bool:
        return self.params.velocity_mode == "differentiate"

    _always_sampled = _differentiate

    def input_ports(self):
        return (Port("position", shape=(3,)),
                Port("velocity", shape=(3,), feedthrough=not self._differentiate()))

    def dstate_shape(self, p):
        return (4,) if self._differentiate() else None

    def initial_dstate(self, p):
        return np.zeros(4)  # flag 0: no previous sample yet

    def output(self, t, u, x, xd, p):
        pos = self._measure(t, u[0], p.noise_std, "bias", p)
        if xd is None:
            return pos, self._measure(t, u[1], p.velocity_noise_std, "velocity_bias", p, first_element=3)
        have = xd[:, 3:] > 0.5
        return pos, np.where(have, (pos - xd[:, :3]) / p.Ts, 0.0)

    def update(self, t, u, x, xd, p):
        pos = self._measure(t, u[0], p.noise_std, "bias", p)  # the same draw as output's: pure in (seed, j)
        return np.concatenate([pos, np.ones((p.batch_size, 1))], axis=1)


@register
class AttitudeSensor(_Sensor):
    """Measure the Euler angles: ``angles = true + bias + noise``.

    Ports: ``angles`` (float, 3) -> ``angles`` (float, 3), ``[phi, theta, psi]`` in rad (phi about
    X_B, theta about Y_B, psi about Z_B; the paper calls theta "roll" and phi "pitch"). The reading
    is not wrapped. Sampling, noise and seeds: see the module docstring.
    """

    inputs = (Port("angles", shape=(3,), unit="rad"),)
    outputs = (Port("angles", shape=(3,), unit="rad"),)
    Params = _SensorParams

    def output(self, t, u, x, xd, p):
        return self._measure(t, u[0], p.noise_std, "bias", p)


@register
class AngularRateSensor(_Sensor):
    """Measure the Euler angle rates: ``rates = true + bias + noise``.

    Ports: ``rates`` (float, 3) -> ``rates`` (float, 3), ``[dphi/dt, dtheta/dt, dpsi/dt]`` in rad/s
    (the derivatives of the Euler angles, as the paper's sensor gives). Sampling, noise and
    seeds: see the module docstring.
    """

    inputs = (Port("rates", shape=(3,), unit="rad/s"),)
    outputs = (Port("rates", shape=(3,), unit="rad/s"),)
    Params = _SensorParams

    def output(self, t, u, x, xd, p):
        return self._measure(t, u[0], p.noise_std, "bias", p)
