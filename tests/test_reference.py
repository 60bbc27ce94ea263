"""Reference kinds (issue 34): set-point, quintic and trapezoidal waypoints, the sinusoid.

Expectations are closed forms (the quintic's boundary conditions, the trapezoid's limits),
central differences of each kind's own position, and the TOML round trip; runs on the paper
arm check that either engine tracks them.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from conftest import spin_arm

from ftc_pin.control.reference import Reference, SinusoidReference
from ftc_pin.control.waypoints import (
    QUINTIC_PEAK_ACCELERATION,
    QUINTIC_PEAK_VELOCITY,
    HoldReference,
    WaypointReference,
    least_duration,
    quintic,
)
from ftc_pin.exceptions import InvalidReference, InvalidType, ReferenceBeyondLimits, ScenarioError
from ftc_pin.plant.actuators import Saturation
from ftc_pin.presets.paper import PAPER_GAINS, paper_robot
from ftc_pin.sim.scenario import Scenario
from ftc_pin.sim.scenario_file import apply_overrides, load_scenario_file, reference_table
from ftc_pin.sim.simulator import simulate

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

POINTS = [[0.0, 0.0], [0.6, -0.4], [0.2, 0.3], [0.2, 0.3], [-0.5, 0.1]]
TIMES = [0.5, 2.5, 4.0, 5.0, 7.0]


@pytest.fixture(scope="module")
def arm():
    return paper_robot()


def _kinds():
    return {
        "sinusoid": SinusoidReference.paper(),
        "hold": HoldReference(offset=[0.3, -0.2]),
        "quintic": WaypointReference(points=POINTS, times=TIMES),
        "trapezoid": WaypointReference(points=POINTS, times=TIMES, profile="trapezoid"),
        "trapezoid_timed": WaypointReference(points=POINTS[:3], profile="trapezoid",
                                             v_max=[0.5, 0.8], a_max=[1.0, 3.0]),
        "quintic_timed": WaypointReference(points=POINTS[:3], v_max=0.5, a_max=1.0),
    }


def test_every_kind_is_a_reference():
    for name, ref in _kinds().items():
        assert isinstance(ref, Reference), name


def test_quintic_closed_form():
    s, ds, dds = quintic(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(s, [0.0, 0.5, 1.0], atol=1e-15)
    np.testing.assert_allclose(ds, [0.0, QUINTIC_PEAK_VELOCITY, 0.0], atol=1e-15)
    np.testing.assert_allclose(dds, [0.0, 0.0, 0.0], atol=1e-15)
    tau = np.linspace(0, 1, 100001)
    _, ds, dds = quintic(tau)
    assert abs(ds.max() - 15 / 8) < 1e-12
    assert abs(np.abs(dds).max() - QUINTIC_PEAK_ACCELERATION) < 1e-6


@pytest.mark.parametrize("profile", ["quintic", "trapezoid"])
def test_each_segment_starts_and_ends_at_rest_on_its_waypoints(profile):
    """Position at both ends of every segment is the waypoint; velocity (and the quintic's
    acceleration) zero there, approached from inside the segment."""
    ref = WaypointReference(points=POINTS, times=TIMES, profile=profile)
    P, T = np.array(POINTS), np.array(TIMES)
    eps = 1e-9
    for k in range(len(T) - 1):
        ends = ref.sample_many(np.array([T[k], T[k] + eps, T[k + 1] - eps, T[k + 1]]), 2)
        np.testing.assert_allclose(ends.offset[[0, 1]], P[[k, k]], atol=1e-8)
        np.testing.assert_allclose(ends.offset[[2, 3]], P[[k + 1, k + 1]], atol=1e-8)
        assert np.array_equal(ends.offset[3], P[k + 1])   # exactly on the waypoint
        np.testing.assert_allclose(ends.velocity[[0, 1, 2, 3]], 0.0, atol=1e-7)
        if profile == "quintic":
            np.testing.assert_allclose(ends.acceleration, 0.0, atol=1e-6)
    before = ref.sample_many(np.array([0.0, 0.2]), 2)
    assert np.array_equal(before.offset, P[[0, 0]])
    assert not before.velocity.any() and not before.acceleration.any()
    after = ref.sample(9.0, 2)
    assert np.array_equal(after.offset, P[-1]) and not after.velocity.any()
    assert not after.acceleration.any()


def test_quintic_peaks_are_the_closed_form():
    ref = WaypointReference(points=[[0.0], [0.8]], times=[1.0, 3.0])
    t = np.linspace(1.0, 3.0, 200001)
    r = ref.sample_many(t, 1)
    assert abs(np.abs(r.velocity).max() - 15 / 8 * 0.8 / 2.0) < 1e-9
    assert abs(np.abs(r.acceleration).max() - 10 / math.sqrt(3) * 0.8 / 4.0) < 1e-6


def test_trapezoid_respects_its_limits_and_is_synchronised():
    """|v| ≤ v_max, |a| ≤ a_max on every joint; the derived time makes the slowest joint
    reach its limit; all joints accelerate over the same interval and arrive together."""
    v_max, a_max = np.array([0.5, 0.8]), np.array([1.0, 3.0])
    ref = WaypointReference(points=POINTS[:3], profile="trapezoid", v_max=v_max, a_max=a_max)
    T = ref._times
    t = np.linspace(0.0, T[-1], 400001)
    r = ref.sample_many(t, 2)
    assert np.all(np.abs(r.velocity) <= v_max * (1 + 1e-12))
    assert np.all(np.abs(r.acceleration) <= a_max * (1 + 1e-12))
    # The segment time is the least the limits allow: one joint reaches v_max or a_max.
    for k in range(len(T) - 1):
        inside = (t >= T[k]) & (t < T[k + 1])
        hit = (np.abs(r.velocity[inside]).max(axis=0) / v_max).max() > 1 - 1e-4 or \
              (np.abs(r.acceleration[inside]).max(axis=0) / a_max).max() > 1 - 1e-12
        assert hit, k
        accelerating = r.acceleration[inside] != 0
        moving = np.diff(np.array(POINTS[:3]), axis=0)[k] != 0
        assert (accelerating[:, moving] == accelerating[:, [np.argmax(moving)]]).all()
    np.testing.assert_array_equal(ref.sample(T[1], 2).offset, POINTS[1])
    np.testing.assert_array_equal(ref.sample(T[2], 2).offset, POINTS[2])


def test_trapezoid_given_times_within_given_limits():
    ref = WaypointReference(points=[[0.0, 0.0], [1.0, -0.2]], times=[0.0, 3.0],
                            profile="trapezoid", v_max=0.5, a_max=0.5)
    r = ref.sample_many(np.linspace(0, 3, 30001), 2)
    assert np.abs(r.velocity).max() <= 0.5 + 1e-12 and np.abs(r.acceleration).max() <= 0.5 + 1e-12
    np.testing.assert_allclose(ref.sample(3.0 - 1e-12, 2).offset, [1.0, -0.2], atol=1e-9)


def _difference_errors(ref, t, h):
    """Max |central difference − closed form| of v (from δ) and a (from ẋd) at times t."""
    mid, up, down = (ref.sample_many(t + s, 2) for s in (0.0, h, -h))
    ev = np.abs((up.offset - down.offset) / (2 * h) - mid.velocity).max()
    ea = np.abs((up.velocity - down.velocity) / (2 * h) - mid.acceleration).max()
    ea2 = np.abs((up.offset - 2 * mid.offset + down.offset) / h ** 2 - mid.acceleration).max()
    return ev, ea, ea2


@pytest.mark.parametrize("name", ["sinusoid", "quintic", "quintic_timed"])
def test_velocity_and_acceleration_are_the_derivatives_to_second_order(name):
    """Central differences of δ (and of ẋd) approach ẋd (ẍd) as h²: halving h divides the
    error by about 4."""
    ref = _kinds()[name]
    if "timed" in name:   # inside segments (the jerk jumps at a waypoint)
        T = ref._times
        t = np.concatenate([T[:-1] + f * np.diff(T) for f in (0.2, 0.5, 0.7)])
    else:
        t = np.array([0.7, 1.3, 2.1, 3.3, 4.4, 6.1])
    e1 = _difference_errors(ref, t, 1e-2)
    e2 = _difference_errors(ref, t, 5e-3)
    for a, b in zip(e1[:2], e2[:2]):
        assert a > 1e-9, "the test needs a measurable error"
        assert 3.5 < a / b < 4.5, (a, b)
    assert e2[2] < 1e-4


@pytest.mark.parametrize("name", ["hold", "trapezoid", "trapezoid_timed"])
def test_piecewise_quadratic_kinds_have_exact_derivatives(name):
    """The set-point and the trapezoid are piecewise polynomials of degree ≤ 2: away from the
    switch times, central differences are exact (round-off only)."""
    ref = _kinds()[name]
    if name == "hold":
        t = np.array([0.0, 1.0, 5.0])
    else:
        T, ta = ref._times, ref._accel_time
        switches = np.sort(np.concatenate([T, T[:-1] + ta, T[1:] - ta]))
        t = 0.5 * (switches[:-1] + switches[1:])
        t = t[np.diff(switches) > 0.01]
    for h in (1e-3, 5e-4):
        ev, ea, ea2 = _difference_errors(ref, t, h)
        assert ev < 1e-9 and ea < 1e-9 and ea2 < 1e-5, (ev, ea, ea2)


def _toml(table: dict) -> str:
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v))
    return "[reference]\n" + "".join(f"{k} = {value(v)}\n" for k, v in table.items())


@pytest.mark.parametrize("name", list(_kinds()))
def test_toml_round_trip(name, tmp_path):
    """reference → [reference] table → TOML file → scenario: the same samples, bit for bit."""
    ref = _kinds()[name]
    path = tmp_path / "s.toml"
    path.write_text(_toml(reference_table(ref)))
    scenario, _ = load_scenario_file(path, Scenario())
    back = scenario.reference
    assert type(back) is type(ref)
    t = np.linspace(0.0, 8.0, 801)
    for mine, theirs in zip(ref.sample_many(t, 2), back.sample_many(t, 2)):
        assert np.array_equal(mine, theirs)


def test_toml_without_kind_is_todays_sinusoid_and_kinds_keep_the_centre():
    base = Scenario(reference=SinusoidReference(amplitude=0.2, centre=[0.1, -0.3]))
    sc, _ = apply_overrides({"reference": {"frequency": 0.5}}, base)
    assert isinstance(sc.reference, SinusoidReference)
    assert sc.reference.amplitude[0] == 0.2 and sc.reference.frequency[0] == 0.5
    sc, _ = apply_overrides(tomllib.loads('[reference]\nkind = "hold"\noffset = [0.1, 0.0]\n'), base)
    assert isinstance(sc.reference, HoldReference)
    np.testing.assert_array_equal(sc.reference.centre, [0.1, -0.3])
    sc, _ = apply_overrides({"reference": {"kind": "waypoints", "points": [[0, 0], [0.1, 0.2]],
                                           "v_max": 1.0, "a_max": 2.0}}, base)
    np.testing.assert_array_equal(sc.reference.centre, [0.1, -0.3])


def test_absolute_waypoints_are_the_positions(arm):
    ref = WaypointReference(points=[[0.2, -0.1], [0.5, 0.4]], times=[0.0, 1.0], absolute=True)
    centre = ref.centre_for(arm)
    np.testing.assert_array_equal(centre + ref.sample(0.0, 2).offset, [0.2, -0.1])
    np.testing.assert_allclose(centre + ref.sample(1.0, 2).offset, [0.5, 0.4], atol=1e-15)


def _one_line(exc_info, *words):
    text = str(exc_info.value)
    assert "\n" not in text
    for w in words:
        assert w in text, (w, text)


BAD_TOML = [
    ({"kind": "spline"}, ["kind must be one of sinusoid, hold, waypoints", "spline"]),
    ({"kind": ["hold"]}, ["kind must be one of sinusoid, hold, waypoints", "['hold']"]),
    ({"kind": "hold", "amplitude": 0.1}, ["unknown key 'amplitude'", "centre, offset"]),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1], [0, 1]], "times": [0, 2, 1]},
     ["times must increase", "times[2] = 1 s", "times[1] = 2 s"]),
    ({"kind": "waypoints", "points": [[0, 0], [1, float("nan")]], "times": [0, 1]},
     ["waypoint 1, joint 1 is nan"]),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1]]}, ["need v_max and a_max"]),
    ({"kind": "waypoints", "points": [[0, 0], [1, 1]], "times": [0, 1], "profile": "cubic"},
     ["profile must be one of quintic, trapezoid"]),
    ({"kind": "waypoints", "points": [0, 1], "times": [0, 1]}, ["at least 2 waypoints"]),
]


@pytest.mark.parametrize("table, words", BAD_TOML)
def test_bad_reference_tables_are_refused_in_one_line(table, words):
    with pytest.raises(ScenarioError) as info:
        apply_overrides({"reference": table}, Scenario())
    _one_line(info, *words)


def test_bad_references_are_refused_by_name(arm):
    with pytest.raises(InvalidReference) as info:
        WaypointReference(points=[[0, 0], [0.1, 0], [0.1, 0]], v_max=1.0, a_max=1.0)
    _one_line(info, "waypoints 1 and 2 are equal")
    with pytest.raises(InvalidReference) as info:
        WaypointReference(points=[[0, 0], [1.0, 0]], times=[0, 1], v_max=1.0)
    _one_line(info, "segment 0 → 1", "peak speed of joint 0", "1.875")
    with pytest.raises(InvalidReference) as info:
        WaypointReference(points=[[0, 0], [1.0, 0]], times=[0, 1], profile="trapezoid",
                          v_max=1.5, a_max=1.0)
    _one_line(info, "segment 0 → 1", "joint 0 cannot move 1", "longer segment time")
    with pytest.raises(InvalidReference) as info:
        HoldReference(offset=[0.1, math.nan])
    _one_line(info, "offset must be finite")
    with pytest.raises(InvalidType):
        Scenario(reference="sinusoid")
    with pytest.raises(InvalidReference) as info:
        WaypointReference(points=[[0, 0, 0], [1, 1, 1]], times=[0, 1]).check(arm)
    _one_line(info, "3 values each", "2 joints (joint1, joint2)")


def test_references_beyond_the_arms_limits_are_refused(arm):
    """The paper arm's joints are limited to ±π rad and 10 rad/s (its URDF)."""
    far = WaypointReference(points=[[0, 0], [0.5, 3.5], [0, 0]], times=[0, 2, 4])
    with pytest.raises(ReferenceBeyondLimits) as info:
        far.check(arm)
    _one_line(info, "joint 'joint2'", "waypoint 1 (t = 2 s)", "position 3.5", "upper position "
              "limit 3.14159", "inside [-3.14159, 3.14159]")
    with pytest.raises(ReferenceBeyondLimits) as info:   # and no run starts
        simulate(PAPER_GAINS.controller("bc", arm), Scenario(duration=1.0, reference=far))
    _one_line(info, "joint 'joint2'", "waypoint 1")
    fast = WaypointReference(points=[[0, 0], [3.0, 0]], times=[0, 0.5])
    with pytest.raises(ReferenceBeyondLimits) as info:
        fast.check(arm)
    _one_line(info, "joint 'joint1'", "segment 0 → 1", "velocity 11.25", "velocity limit 10",
              "below 10 rad/s")
    with pytest.raises(ReferenceBeyondLimits) as info:
        HoldReference(offset=[0.0, -3.2]).check(arm)
    _one_line(info, "joint 'joint2'", "the set-point", "lower position limit -3.14159")
    with pytest.raises(ReferenceBeyondLimits) as info:
        SinusoidReference(amplitude=3.0, bias=0.5).check(arm)
    _one_line(info, "joint 'joint1'", "its maximum b + A", "position 3.5")
    for ref in _kinds().values():
        ref.check(arm)


@pytest.mark.parametrize("name", ["hold", "quintic", "trapezoid"])
def test_a_run_tracks_the_reference_in_both_engines(name, arm):
    """FTBCESO on the paper arm, no faults: the tracking error stays small and ends at ~0, and
    the compiled engine gives the Python loop's trajectory bit for bit."""
    ref = _kinds()[name]
    sc = Scenario(duration=8.0, reference=ref, initial_offset=ref.sample(0.0, 2).offset + 0.02,
                  saturation=Saturation(100.0), metrics_window=(0.0, 8.0))
    fast = simulate(PAPER_GAINS.controller("ftbceso", arm), sc)
    slow = simulate(PAPER_GAINS.controller("ftbceso", arm), sc, engine="python")
    for key in ("q", "v", "u", "tau", "x_hat", "e"):
        assert np.array_equal(fast.arrays[key], slow.arrays[key]), key
    assert np.abs(fast.e[fast.t >= 1.0]).max() < 5e-3
    assert np.abs(fast.e[-1]).max() < 1e-5
    np.testing.assert_array_equal(fast.arrays["q_ref"][-1],
                                  ref.centre_for(arm) + ref.sample(8.0, 2).offset)


def test_times_from_the_arms_velocity_limits(arm):
    """timed(): v_max = ½ × the URDF's 10 rad/s, a_max = v_max / 0.5 s; each segment the least
    time those allow, so the reference stays within them and reaches each waypoint."""
    points = [[0.0, 0.0], [1.5, -1.0], [-0.5, 0.5]]
    for profile in ("quintic", "trapezoid"):
        ref = WaypointReference.timed(arm, points, profile=profile)
        np.testing.assert_array_equal(ref.v_max, [5.0, 5.0])
        np.testing.assert_array_equal(ref.a_max, [10.0, 10.0])
        T = ref._times
        for k in range(2):
            D = np.subtract(points[k + 1], points[k])
            assert T[k + 1] - T[k] == pytest.approx(least_duration(profile, D, ref.v_max,
                                                                   ref.a_max), rel=1e-12)
        r = ref.sample_many(np.linspace(0, ref.final_time, 100001), 2)
        assert np.abs(r.velocity).max() <= 5.0 * (1 + 1e-9)
        assert np.abs(r.acceleration).max() <= 10.0 * (1 + 1e-6)
        np.testing.assert_allclose(ref.sample(T[1], 2).offset, points[1], atol=1e-12)
        ref.check(arm)


def test_a_continuous_joint_takes_offsets_on_its_circle():
    """A revolute-unbounded joint (nq = 2, no range) and a limited one: the waypoint offset of
    7 rad is added on the circle, only the limited joint is checked against its range."""
    robot = spin_arm(velocity_limit=3.0)
    assert not robot.is_euclidean
    with pytest.raises(ReferenceBeyondLimits) as info:
        WaypointReference(points=[[0, 0], [4.0, 1.5]], times=[0, 3]).check(robot)
    _one_line(info, "joint 'elbow'", "waypoint 1", "upper position limit 1")
    with pytest.raises(InvalidReference, match="continuous joints"):
        WaypointReference(points=[[0, 0], [4.0, 0.5]], times=[0, 3], absolute=True).check(robot)
    ref = WaypointReference(points=[[0, 0], [4.0, 0.5], [7.0, -0.5]], times=[0, 3, 6])
    sc = Scenario(duration=7.0, reference=ref, saturation=Saturation(50.0),
                  metrics_window=(0.0, 7.0))
    r = simulate(PAPER_GAINS.controller("ftbceso", robot), sc, engine="python")
    np.testing.assert_allclose(r.arrays["position_ref"][-1], [7.0 - 2 * np.pi, -0.5], atol=1e-12)
    assert np.abs(r.e).max() < 1e-3
