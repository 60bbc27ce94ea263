"""The measurement model (ftc_pin.sim.sensors) against closed forms.

Quantisation: every reading a multiple of Δ = 2π/2^bits, the error within Δ/2 and of variance
Δ²/12 on a ramp; the delay: a command applied exactly d periods later; the noise's mean and
variance within their sampling errors (σ/√n, σ²√(2/(n−1))); the velocity estimate on a
sinusoid: gain and phase of H(z) = (1 − α)(1 − z⁻¹)/(dt (1 − α z⁻¹)) at z = e^{jω dt}; each
sensor fault's reading written out.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import spin_arm

import ftc_pin
from ftc_pin.exceptions import FtcPinError, InvalidParameter
from ftc_pin.sim.sensors import (
    SENSOR_PRESETS,
    SensorFault,
    SensorModel,
    delayed,
    initial_state,
    measure,
)

DT = 1e-3


@pytest.fixture(scope="module")
def arm():
    return ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())


def _read(sensors, model, q, v=None):
    """Measured (q̃, ṽ) of the true sequences q (n, nv), v (n, nv) (zeros if None)."""
    n, nv = q.shape
    v = np.zeros_like(q) if v is None else v
    pack = sensors.pack(model, DT, n - 1)
    state = initial_state(pack, nv)
    out_q, out_v = np.empty_like(q), np.empty_like(q)
    for k in range(n):
        measure(pack, state, k, DT, q[k], v[k], out_q[k], out_v[k])
    return out_q, out_v


def test_encoder_readings_are_multiples_of_the_step_within_half_a_step(arm):
    bits = 12
    step = 2 * math.pi / 2 ** bits
    q = np.linspace(-1.0, 1.0, 20001)[:, None].repeat(2, axis=1)
    q[:, 1] *= 0.37
    got, _ = _read(SensorModel(encoder_bits=bits), arm, q)
    counts = got / step
    assert np.abs(counts - np.round(counts)).max() < 1e-9
    error = got - q
    assert np.abs(error).max() <= step / 2 * (1 + 1e-12)
    assert np.var(error[:, 0]) == pytest.approx(step ** 2 / 12, rel=0.02)   # uniform error


def test_the_delay_is_exactly_d_periods():
    for d in (0, 1, 3):
        sensors = SensorModel(delay=d)
        pack = sensors.pack(SimpleArm(2), DT, 10)
        state = initial_state(pack, 2)
        applied = []
        out = np.empty(2)
        for k in range(10):
            delayed(state, np.array([k + 1.0, -(k + 1.0)]), out)
            applied.append(out.copy())
        applied = np.array(applied)
        expected = np.array([max(k + 1 - d, 0) if k >= d else 0.0 for k in range(10)], float)
        np.testing.assert_array_equal(applied[:, 0], expected)
        np.testing.assert_array_equal(applied[:, 1], -expected)


class SimpleArm:
    """The two fields :meth:`SensorModel.pack` reads of an arm, and its units' source."""

    def __init__(self, nv):
        self.joint_names = tuple(f"j{i}" for i in range(nv))
        self.nv = nv
        self.is_euclidean = True
        self.name = "simple"


def test_the_noise_has_its_mean_and_variance(arm):
    sigma, n = 1e-3, 40001
    got, _ = _read(SensorModel(position_noise=sigma, seed=7), arm, np.zeros((n, 2)))
    for j in range(2):
        assert abs(got[:, j].mean()) < 4 * sigma / math.sqrt(n)
        assert got[:, j].var(ddof=1) == pytest.approx(sigma ** 2,
                                                      abs=4 * sigma ** 2 * math.sqrt(2 / (n - 1)))
    again, _ = _read(SensorModel(position_noise=sigma, seed=7), arm, np.zeros((n, 2)))
    other, _ = _read(SensorModel(position_noise=sigma, seed=8), arm, np.zeros((n, 2)))
    assert np.array_equal(got, again) and not np.array_equal(got, other)   # seeded


def test_the_velocity_estimate_on_a_sinusoid_has_the_filters_gain_and_lag(arm):
    sensors = SensorModel(velocity="difference", velocity_cutoff=100.0)
    omega, A = 2 * math.pi * 5.0, 0.2
    t = np.arange(0.0, 2.0, DT)
    q = np.stack([A * np.sin(omega * t), np.zeros_like(t)], axis=1)
    v = np.stack([A * omega * np.cos(omega * t), np.zeros_like(t)], axis=1)
    _, est = _read(sensors, arm, q, v)
    alpha = sensors.velocity_alpha(DT)
    z = np.exp(1j * omega * DT)
    H = (1 - alpha) * (1 - 1 / z) / (DT * (1 - alpha / z))
    late = t > 0.5                                    # the start's transient is α^500 ≈ 0
    basis = np.stack([np.sin(omega * t[late]), np.cos(omega * t[late])], axis=1)
    (s, c), *_ = np.linalg.lstsq(basis, est[late, 0], rcond=None)
    response = (s + 1j * c) / A            # q = Im(A e^{jωt}) → est = Im(A H e^{jωt})
    assert response == pytest.approx(H, rel=1e-9)
    assert abs(H) < omega and np.angle(H) < math.pi / 2     # below ω, lagging the true v
    assert est[0, 0] == v[0, 0]                              # starts at the initial velocity


def test_sensor_faults_read_as_written(arm):
    n = 1001
    t = np.arange(n) * DT
    q = np.stack([0.1 * t, -0.2 * t], axis=1)              # a ramp on each joint
    faults = (SensorFault("offset", "joint1", onset=0.2, value=0.05),
              SensorFault("drift", "joint2", onset=0.3, end=0.6, value=0.5),
              SensorFault("stuck", "joint1", onset=0.7),
              SensorFault("spike", "joint2", onset=0.8, value=1.0, period=0.05))
    got, _ = _read(SensorModel(faults=faults), arm, q)
    j1 = np.where(t >= 0.2, q[:, 0] + 0.05, q[:, 0])
    k_stuck = int(round(0.7 / DT))
    j1[k_stuck:] = j1[k_stuck - 1]                       # frozen at the last good reading
    np.testing.assert_allclose(got[:, 0], j1, atol=1e-15)
    j2 = q[:, 1] + np.where((t >= 0.3) & (t < 0.6), 0.5 * (t - 0.3), 0.0)
    spikes = (t >= 0.8 - 1e-12) & (np.abs((t - 0.8) / 0.05 - np.round((t - 0.8) / 0.05)) * 0.05
                                   < DT / 2)
    j2 = j2 + np.where(spikes, 1.0, 0.0)
    np.testing.assert_allclose(got[:, 1], j2, atol=1e-12)
    assert spikes.sum() == 5                               # 0.80, 0.85, …, 1.00 s


def test_a_dropout_holds_its_window_then_reads_again(arm):
    n = 501
    t = np.arange(n) * DT
    q = np.stack([np.sin(3 * t), np.cos(3 * t)], axis=1)
    got, _ = _read(SensorModel(faults=(SensorFault("dropout", None, onset=0.1, end=0.2),)),
                   arm, q)
    window = (t >= 0.1 - 1e-12) & (t < 0.2 - 1e-12)
    k0 = int(np.flatnonzero(window)[0])
    assert np.all(got[window] == q[k0 - 1])               # both joints: the last reading
    np.testing.assert_array_equal(got[~window], q[~window])


def test_presets_and_their_sources():
    assert SENSOR_PRESETS["ideal"].is_ideal
    r = SENSOR_PRESETS["realistic"]
    assert not r.is_ideal
    assert (r.encoder_bits, r.delay, r.velocity, r.velocity_cutoff, r.force_noise,
            r.friction_error) == (17, 1, "difference", 100.0, 0.01, 0.2)
    assert SensorModel.realistic(delay=2).delay == 2


@pytest.mark.parametrize("kwargs, words", [
    ({"encoder_bits": 0}, "encoder_bits"), ({"encoder_bits": 17.0}, "encoder_bits"),
    ({"position_noise": -1.0}, "position_noise"), ({"velocity": "kalman"}, "velocity"),
    ({"delay": 0.5}, "delay"), ({"delay": -1}, "delay"), ({"friction_error": -1.0}, "friction"),
    ({"velocity_cutoff": 0.0}, "velocity_cutoff"), ({"faults": ("offset",)}, "SensorFault"),
])
def test_bad_sensor_models_are_one_line(kwargs, words):
    with pytest.raises(InvalidParameter, match=words):
        SensorModel(**kwargs)


@pytest.mark.parametrize("kwargs, words", [
    ({"kind": "melted"}, "kind"), ({"kind": "dropout", "onset": 1.0}, "give its end"),
    ({"kind": "offset", "onset": 2.0, "end": 1.0}, "after its onset"),
    ({"kind": "spike", "period": 0.0}, "spike period"),
])
def test_bad_sensor_faults_are_one_line(kwargs, words):
    with pytest.raises(InvalidParameter, match=words):
        SensorFault(**kwargs)


def test_a_fault_on_a_joint_the_arm_lacks_and_a_continuous_joint_are_refused(arm):
    with pytest.raises(InvalidParameter, match="does not control"):
        SensorModel(faults=(SensorFault("offset", "wrist"),)).pack(arm, DT, 10)
    with pytest.raises(FtcPinError, match="continuous"):
        SensorModel.realistic().pack(spin_arm(2.0), DT, 10)
    SensorModel().pack(spin_arm(2.0), DT, 10)            # ideal: nothing to refuse
