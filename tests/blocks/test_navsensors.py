"""Navigation sensors (IMU, GPS, Barometer, Magnetometer): hand values, Allan deviation,
latency, seeds and batches (issue 12, item 3)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from blockrun.blocks import navsensors
from blockrun.blocks.rigidbody import quaternion_from_angles, rotation_columns
from blockrun.blocks.sensors import gaussian_noise
from blockrun.engine import DiagramError, ShapeError, Simulation, compile, load_text
from blockrun.engine.testing import BlockUnderTest

V3 = (3,)
QUIET_IMU = {"gyro_noise_density": 0.0, "gyro_bias_random_walk": 0.0, "accel_noise_density": 0.0,
             "accel_bias_random_walk": 0.0}


def imu(params=None, **kw):
    return BlockUnderTest("IMU", params, in_shapes=[V3, V3], **kw)


def gps(params=None, **kw):
    return BlockUnderTest("GPS", params, in_shapes=[V3, V3], **kw)


def overlapping_adev(y: np.ndarray, ts: float, ms: list[int]) -> np.ndarray:
    """Overlapping Allan deviation of samples y (T, ...) taken every ts, at tau = m ts for m in ms.

    With theta the running integral of y (theta_0 = 0, theta_k = ts sum_{i<k} y_i):
    sigma^2(tau) = sum_k (theta_{k+2m} - 2 theta_{k+m} + theta_k)^2 / (2 tau^2 (T + 1 - 2m)),
    the mean taken over every k and over the trailing axes (independent series)."""
    theta = np.concatenate([np.zeros((1,) + y.shape[1:]), np.cumsum(y, axis=0) * ts])
    out = []
    for m in ms:
        d = theta[2 * m:] - 2.0 * theta[m:-m] + theta[:-2 * m]
        out.append(math.sqrt(np.mean(d * d) / (2.0 * (m * ts) ** 2)))
    return np.array(out)


def test_overlapping_adev_of_white_noise_and_of_a_random_walk():
    """The helper itself, on textbook series: white noise of std s at ts has ADEV s sqrt(ts / tau)."""
    z = gaussian_noise(np.arange(8)[None, :], np.arange(20000)[:, None], 0)   # (T, 8)
    np.testing.assert_allclose(overlapping_adev(z, 0.5, [1])[0], 1.0, rtol=0.03)
    np.testing.assert_allclose(overlapping_adev(z, 0.5, [4])[0], 0.5, rtol=0.03)
    walk = np.cumsum(z, axis=0)   # K sqrt(ts) = 1 per sample at ts = 1: ADEV = sqrt(tau / 3)
    np.testing.assert_allclose(overlapping_adev(walk, 1.0, [300])[0], math.sqrt(100.0), rtol=0.15)


# -- IMU ------------------------------------------------------------------------------------------


def test_imu_defaults_are_the_icm20602_data_sheet_figures():
    p = navsensors._IMUParams()
    assert p.gyro_noise_density == pytest.approx(0.004 * math.pi / 180)       # 4 mdps/sqrt(Hz)
    assert p.accel_noise_density == pytest.approx(100e-6 * 9.80665)           # 100 ug/sqrt(Hz)
    assert p.gyro_range == pytest.approx(2000 * math.pi / 180)                # +-2000 dps
    assert p.accel_range == pytest.approx(16 * 9.80665)                       # +-16 g
    assert p.sample_time == 1e-3                                              # 1 kHz


def test_imu_one_sample_by_hand():
    b = imu(sample_time=0.01, gyro_noise_density=0.02, gyro_bias_random_walk=0.5, gyro_bias=[0.1, 0.0, -0.1],
            accel_noise_density=0.3, accel_bias_random_walk=0.04, accel_bias=0.2, seed=7)
    bias = np.array([0.1, 0.0, -0.1, 0.2, 0.2, 0.2])
    np.testing.assert_array_equal(b.initial_dstate(), bias)
    rates, force = np.array([0.5, -1.0, 2.0]), np.array([0.0, 1.0, 9.8])
    gyro, accel = b.output(rates, force, t=0.03)                       # sample j = 3
    z = gaussian_noise(7, 3, np.arange(12))
    np.testing.assert_allclose(gyro, rates + bias[:3] + 0.02 / math.sqrt(0.01) * z[0:3], rtol=1e-14)
    np.testing.assert_allclose(accel, force + bias[3:] + 0.3 / math.sqrt(0.01) * z[3:6], rtol=1e-14)
    walk = np.r_[[0.5] * 3, [0.04] * 3] * math.sqrt(0.01)
    np.testing.assert_allclose(b.update(rates, force, t=0.03), bias + walk * z[6:12], rtol=1e-14)


def test_imu_saturates_at_its_full_scale():
    b = imu(QUIET_IMU, gyro_range=1.0, accel_range=20.0)
    gyro, accel = b.output([3.0, -0.5, -7.0], [0.0, 25.0, -30.0])
    np.testing.assert_array_equal(gyro, [1.0, -0.5, -1.0])
    np.testing.assert_array_equal(accel, [0.0, 20.0, -20.0])


def test_imu_per_axis_densities_and_batch_invariance():
    params = [{"seed": s, "gyro_noise_density": [0.01, 0.02, 0.03], "accel_bias": [0.0, 0.1, 0.2]} for s in (1, 2, 1)]
    BlockUnderTest.batch_invariant("IMU", params, inputs=[([0.1, 0.2, 0.3], [0.0, 0.0, 9.8])] * 3,
                                   in_shapes=[V3, V3], t=0.005, xd=[np.arange(6) * 0.01] * 3)
    b = imu(params)
    g = b.output_batch(np.zeros((3, 3)), np.zeros((3, 3)), t=0.002)[0]
    np.testing.assert_array_equal(g[0], g[2])                            # same seed, same noise
    assert np.all(g[0] != g[1])


def _stationary_imu_samples(n_samples: int, ts: float, cfg: dict, seeds: int) -> tuple[np.ndarray, np.ndarray]:
    """gyro and accel (T, seeds, 3) of a stationary IMU, stepped through its own output/update."""
    b = imu([{"seed": s} for s in range(seeds)], sample_time=ts, gyro_range=1e9, accel_range=1e9, **cfg)
    blk, p = b.block, b.p
    u = (np.zeros((seeds, 3)), np.zeros((seeds, 3)))
    xd = b.initial_dstate_batch()
    gyro, accel = np.empty((n_samples, seeds, 3)), np.empty((n_samples, seeds, 3))
    for j in range(n_samples):
        gyro[j], accel[j] = blk.output(j * ts, u, None, xd, p)
        xd = blk.update(j * ts, u, None, xd, p)
    return gyro, accel


# White noise dominates at tau = Ts, 2 Ts (the walk adds < 0.2 %), the walk at tau = 200, 400 Ts
# (the white noise adds < 0.5 %): ADEV = N / sqrt(tau) there, and K sqrt(tau / 3) here.
ALLAN = {"gyro_noise_density": 0.01, "gyro_bias_random_walk": 1e-3,
         "accel_noise_density": 0.02, "accel_bias_random_walk": 3e-3}
WHITE_M, WALK_M = [1, 2], [200, 400]


def _allan_ratios(y: np.ndarray, ts: float, density: float, walk: float) -> tuple[np.ndarray, np.ndarray]:
    """Measured / configured: N estimated as ADEV sqrt(tau), K as ADEV sqrt(3 / tau)."""
    white_tau, walk_tau = np.array(WHITE_M) * ts, np.array(WALK_M) * ts
    white = overlapping_adev(y, ts, WHITE_M) * np.sqrt(white_tau) / density
    walked = overlapping_adev(y, ts, WALK_M) * np.sqrt(3.0 / walk_tau) / walk
    return white, walked


def test_allan_deviation_of_a_stationary_imu_matches_its_data_sheet_parameters():
    ts = 0.5
    gyro, accel = _stationary_imu_samples(4000, ts, ALLAN, seeds=64)
    for y, name in ((gyro, "gyro"), (accel, "accel")):
        white, walk = _allan_ratios(y, ts, ALLAN[f"{name}_noise_density"], ALLAN[f"{name}_bias_random_walk"])
        np.testing.assert_allclose(white, 1.0, rtol=0.15, err_msg=f"{name} noise density (slope -1/2)")
        np.testing.assert_allclose(walk, 1.0, rtol=0.15, err_msg=f"{name} bias random walk (slope +1/2)")


def test_allan_deviation_through_the_engine():
    """The same check end to end: a compiled diagram, a batch of 32 seeds, the recorded gyro."""
    text = f"""
blockrun: 1
simulation: {{t_end: 1999.0, dt: 1.0, solver: euler}}
blocks:
  rates: {{type: Constant, value: [0.0, 0.0, 0.0]}}
  force: {{type: Constant, value: [0.0, 0.0, 9.8]}}
  imu:   {{type: IMU, sample_time: 1.0, gyro_noise_density: {ALLAN['gyro_noise_density']},
           gyro_bias_random_walk: {ALLAN['gyro_bias_random_walk']}, accel_noise_density: 0.0,
           accel_bias_random_walk: 0.0, inputs: [rates, force]}}
record: {{gyro: imu.gyro, accel: imu.accel}}
"""
    rec = Simulation(compile(load_text(text), batch=[{"imu.seed": s} for s in range(32)])).run()
    gyro = rec.column("gyro")                                          # (2000, 32, 3)
    assert gyro.shape == (2000, 32, 3)
    np.testing.assert_array_equal(rec.column("accel")[:, :, 2], 9.8)   # quiet accelerometer
    white, walk = _allan_ratios(gyro, 1.0, ALLAN["gyro_noise_density"], ALLAN["gyro_bias_random_walk"])
    np.testing.assert_allclose(white, 1.0, rtol=0.15)
    np.testing.assert_allclose(walk, 1.0, rtol=0.15)


def test_imu_param_validation():
    for bad in ({"gyro_noise_density": -1.0}, {"accel_bias_random_walk": [0.1, 0.2]}, {"gyro_range": 0.0},
                {"accel_range": float("inf")}, {"gyro_bias": [0.0, float("nan"), 0.0]}, {"seed": 0.5},
                {"sample_time": 0.0}):
        with pytest.raises(ValidationError):
            navsensors._IMUParams.model_validate(bad)


def test_imu_shape_error_names_the_port():
    with pytest.raises(ShapeError) as info:
        BlockUnderTest("IMU", in_shapes=[V3, (4,)])
    assert info.value.port == "specific_force"


# -- GPS ------------------------------------------------------------------------------------------


def _run(text: str, **kw):
    return Simulation(compile(load_text(text), **kw)).run()


GPS_RAMP = """
blockrun: 1
simulation: {{t_end: 0.3, dt: 0.01, solver: rk4}}
blocks:
  pos: {{type: Ramp, slope: [1.0, -2.0, 0.5], initial: [3.0, 0.0, 1.0]}}
  vel: {{type: Ramp, slope: [0.0, 0.0, 10.0]}}
  gps: {{type: GPS, sample_time: 0.05, latency: {latency}, position_std: 0.0, velocity_std: 0.0,
         inputs: [pos, vel]}}
record: {{pos: gps.position, vel: gps.velocity}}
"""


@pytest.mark.parametrize("latency", [0.0, 0.01, 0.03, 0.05, 0.12])
def test_gps_latency_is_exact_to_the_step(latency):
    rec = _run(GPS_RAMP.format(latency=latency))
    k = np.round(rec.time / 0.01).astype(int)
    delay = round(latency / 0.01)
    fix_step = np.maximum((k - delay) // 5 * 5, 0)          # the last fix taken at or before t - latency
    t_fix = fix_step * 0.01
    expected = np.stack([3.0 + t_fix, -2.0 * t_fix, 1.0 + 0.5 * t_fix], axis=1)
    np.testing.assert_allclose(rec["pos"], expected, atol=1e-12)
    np.testing.assert_allclose(rec["vel"][:, 2], 10.0 * t_fix, atol=1e-12)


def test_gps_one_sample_by_hand():
    b = gps(sample_time=0.2, position_std=[1.0, 2.0, 3.0], velocity_std=0.5, seed=11, dt=0.01)
    pos, vel = b.output([1.0, 2.0, 3.0], [0.1, 0.2, 0.3], t=0.4)        # fix j = 2 at step 40
    z = gaussian_noise(11, 2, np.arange(6))
    np.testing.assert_allclose(pos, np.array([1.0, 2.0, 3.0]) + np.array([1.0, 2.0, 3.0]) * z[:3], rtol=1e-14)
    np.testing.assert_allclose(vel, np.array([0.1, 0.2, 0.3]) + 0.5 * z[3:], rtol=1e-14)


def test_gps_holds_its_fix_between_samples():
    b = gps(sample_time=0.2, seed=3, dt=0.01)
    xd = np.r_[np.zeros(6), [5.0, 6.0, 7.0, 0.5, 0.6, 0.7]]              # fix 0, held fix (no latency)
    pos, vel = b.output([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], t=0.25, xd=xd)   # step 25: no fix
    np.testing.assert_array_equal(pos, [5.0, 6.0, 7.0])
    np.testing.assert_array_equal(vel, [0.5, 0.6, 0.7])


def test_gps_defaults_are_the_neo_m8n_data_sheet_figures():
    p = navsensors._GPSParams()
    assert p.position_std[0] == pytest.approx(2.5 / 1.1774)            # 2.5 m CEP
    assert p.velocity_std == 0.05 and p.sample_time == 0.2 and p.latency == 0.0


@pytest.mark.parametrize("latency, match", [(0.015, "not a whole number of steps"),
                                            (1e6, "signal_size limit"), (1e300, "more than")])
def test_gps_refuses_a_latency_that_is_not_whole_steps(latency, match):
    with pytest.raises(DiagramError, match=match) as info:
        compile(load_text(GPS_RAMP.format(latency=latency)))
    line = GPS_RAMP.format(latency=latency).split("\n")[info.value.loc.line - 1]
    assert line[:info.value.loc.col - 1].endswith("latency: ")         # located at the param's value
    assert "latency" in str(info.value)


def test_gps_refuses_a_sample_time_off_the_grid_and_a_batch_of_latencies():
    with pytest.raises(DiagramError, match="sample_time 0.055 s is not a whole multiple"):
        compile(load_text(GPS_RAMP.format(latency=0.0).replace("sample_time: 0.05", "sample_time: 0.055")))
    with pytest.raises(DiagramError, match="latency must be the same for every batch instance"):
        compile(load_text(GPS_RAMP.format(latency=0.0)), batch=[{"gps.latency": 0.0}, {"gps.latency": 0.02}])


def test_gps_batch_invariance_with_latency():
    params = [{"seed": s, "latency": 0.002} for s in (4, 5, 4)]       # 2 steps of the harness's dt = 1 ms
    xd = [np.r_[np.arange(18) * 0.1 + i] for i in range(3)]          # fix 0 and the line of 2 fixes
    BlockUnderTest.batch_invariant("GPS", params, inputs=[([1.0, 2.0, 3.0], [0.0, 0.0, 1.0])] * 3,
                                   in_shapes=[V3, V3], t=0.4, xd=xd)


# -- Barometer ------------------------------------------------------------------------------------


def test_barometer_one_sample_by_hand():
    b = BlockUnderTest("Barometer", in_shapes=[V3], sample_time=0.02, noise_std=0.1, bias_random_walk=0.01,
                       bias=0.5, seed=2)
    assert b.initial_dstate() == 0.5
    z = gaussian_noise(2, 5, np.arange(2))                              # sample j = 5 at t = 0.1
    assert b.output([1.0, 2.0, 30.0], t=0.1) == pytest.approx(30.0 + 0.5 + 0.1 * z[0], rel=1e-14)
    assert b.update([1.0, 2.0, 30.0], t=0.1) == pytest.approx(0.5 + 0.01 * math.sqrt(0.02) * z[1], rel=1e-14)


def test_barometer_defaults_are_the_ms5611_data_sheet_figures():
    p = navsensors._BarometerParams()
    assert p.noise_std == pytest.approx(0.10)          # 0.012 mbar RMS at OSR 4096, 12 Pa/m
    assert p.bias_random_walk == pytest.approx(8.3 / math.sqrt(3.156e7), rel=0.02)   # 1 mbar/yr


def test_barometer_bias_walk_spreads_as_its_density_says():
    """After n samples the walk's spread over seeds is K sqrt(n Ts)."""
    b = BlockUnderTest("Barometer", [{"seed": s} for s in range(400)], in_shapes=[V3], sample_time=0.5,
                       noise_std=0.0, bias_random_walk=0.2)
    xd = b.initial_dstate_batch()
    for j in range(100):
        xd = b.block.update(j * 0.5, (np.zeros((400, 3)),), None, xd, b.p)
    assert np.std(xd) == pytest.approx(0.2 * math.sqrt(100 * 0.5), rel=0.1)


# -- Magnetometer ---------------------------------------------------------------------------------


def test_magnetometer_at_identity_reads_field_world():
    b = BlockUnderTest("Magnetometer", in_shapes=[(4,)], noise_std=0.0, field_world=[20.0, -3.0, -45.0])
    np.testing.assert_array_equal(b.output([1.0, 0.0, 0.0, 0.0]), [20.0, -3.0, -45.0])


def test_magnetometer_rotates_the_field_into_the_body_frame():
    b = BlockUnderTest("Magnetometer", in_shapes=[(4,)], noise_std=0.0, field_world=[20.0, 0.0, -45.0])
    q = quaternion_from_angles(np.array([0.0]), np.array([0.0]), np.array([math.pi / 2]))[0]   # yaw 90 deg
    np.testing.assert_allclose(b.output(q), [0.0, -20.0, -45.0], atol=1e-12)   # north is now -Y_B
    angles = np.array([[0.7], [-0.4], [2.0]])
    q = quaternion_from_angles(*angles)
    r = np.array(rotation_columns(*q.T)).reshape(3, 3)
    np.testing.assert_allclose(b.output(q[0]), r.T @ [20.0, 0.0, -45.0], atol=1e-12)


def test_magnetometer_noise_and_bias_by_hand():
    b = BlockUnderTest("Magnetometer", in_shapes=[(4,)], noise_std=[0.2, 0.3, 0.4], bias=1.0, seed=9,
                       sample_time=0.02, field_world=[20.0, 0.0, -45.0])
    z = gaussian_noise(9, 3, np.arange(3))
    np.testing.assert_allclose(b.output([1.0, 0.0, 0.0, 0.0], t=0.06),
                               np.array([21.0, 1.0, -44.0]) + np.array([0.2, 0.3, 0.4]) * z, rtol=1e-14)


def test_magnetometer_param_validation():
    with pytest.raises(ValidationError, match="field_world"):
        navsensors._MagnetometerParams(field_world=[1.0, 2.0])
    with pytest.raises(ValidationError, match="field_world"):
        navsensors._MagnetometerParams(field_world=3.0)


# -- all four through the engine: repeatable runs, batches of seeds ------------------------------


ALL_FOUR = """
blockrun: 1
simulation: {t_end: 0.5, dt: 0.01, solver: rk4}
blocks:
  rotors: {type: Constant, value: [250.0, -250.0, 250.0, -250.0]}
  body:   {type: QuadcopterRigidBody, rates0: [0.1, -0.2, 0.3], inputs: [rotors]}
  imu:    {type: IMU, sample_time: 0.01, inputs: [body.rates, body.specific_force]}
  gps:    {type: GPS, sample_time: 0.1, latency: 0.05, inputs: [body.position, body.velocity]}
  baro:   {type: Barometer, inputs: [body.position]}
  mag:    {type: Magnetometer, inputs: [body.quaternion]}
record: {gyro: imu.gyro, accel: imu.accel, pos: gps.position, vel: gps.velocity, alt: baro, field: mag}
"""
COLUMNS = ("gyro", "accel", "pos", "vel", "alt", "field")


def _seeds(s: int) -> dict:
    return {f"{b}.seed": s + i for i, b in enumerate(("imu", "gps", "baro", "mag"))}


def test_same_seed_same_run_and_a_batch_of_seeds_equals_separate_runs():
    a, again = _run(ALL_FOUR, params=_seeds(3)), _run(ALL_FOUR, params=_seeds(3))
    other = _run(ALL_FOUR, params=_seeds(10))
    batch = _run(ALL_FOUR, batch=[_seeds(3), _seeds(10), _seeds(3)])
    for c in COLUMNS:
        np.testing.assert_array_equal(a[c], again[c], err_msg=c)
        assert not np.array_equal(a[c], other[c]), c
        col = batch.column(c)
        np.testing.assert_array_equal(col[:, 0], a[c], err_msg=c)
        np.testing.assert_array_equal(col[:, 1], other[c], err_msg=c)
        np.testing.assert_array_equal(col[:, 2], a[c], err_msg=c)


def test_the_fused_backend_agrees_with_the_interpreter():
    """The sensors are not traced (counter-based noise): the fused backend calls their numpy methods,
    bit for bit. The estimator's code is traced; its math-module sin, cos, asin and atan2 may round
    an ulp differently from numpy's, and the estimate feeds back, so it agrees to rounding."""
    from blockrun.engine import FusedSimulation
    text = ALL_FOUR.replace("mag:    {type: Magnetometer,", "mag:    {type: Magnetometer, sample_time: 0.01,").replace(
        "record: {", "  est: {type: AttitudeEstimator, use_magnetometer: true, sample_time: 0.01,\n"
                    "        inputs: [imu.gyro, imu.accel, mag]}\nrecord: {est: est.angles, ")
    interpreted = _run(text, params=_seeds(1))
    fused = FusedSimulation(compile(load_text(text), params=_seeds(1))).run()
    for c in COLUMNS:
        np.testing.assert_array_equal(fused[c], interpreted[c], err_msg=c)
    np.testing.assert_allclose(fused["est"], interpreted["est"], rtol=1e-12, atol=1e-15)
