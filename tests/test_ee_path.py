"""End-effector paths → joint trajectories by damped least-squares CLIK (ftc_pin.control.ee_path).

The expectations are computed here independently: the desired points from the quintic time
law written out, the achieved points by a second forward-kinematics pass
(``pinocchio.framesForwardKinematics`` on a fresh ``Data``) of the returned joint samples.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

import ftc_pin
from ftc_pin.control.ee_path import EndEffectorPath, ee_path_reference, ee_tracking_error
from ftc_pin.control.recorded import RecordedReference
from ftc_pin.exceptions import InvalidReference, ScenarioError, UnreachablePath
from ftc_pin.presets.arms import default_gains
from ftc_pin.presets.paper import PAPER_GAINS
from ftc_pin.sim.scenario import Scenario
from ftc_pin.sim.scenario_file import apply_overrides, reference_table
from ftc_pin.sim.simulator import simulate

#: A bent elbow for the paper arm, whose home (0, 0) is stretched (singular); its plane is x-z.
BENT = [0.0, 1.0]


@pytest.fixture(scope="module")
def ur5():
    return ftc_pin.RobotModel.from_example("ur5", load_visuals=False)


@pytest.fixture(scope="module")
def arm():
    return ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())


def _fk(model, q) -> np.ndarray:
    """A second FK: a fresh Data, framesForwardKinematics, the end-effector translation."""
    data = model.model.createData()
    pin.framesForwardKinematics(model.model, data, np.asarray(q, dtype=float))
    return data.oMf[model.model.getFrameId(model.end_effector)].translation.copy()


def _s(tau):
    tau = np.clip(tau, 0.0, 1.0)
    return 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5


def _achieved(model, ref: RecordedReference, t) -> np.ndarray:
    """FK of the reference's q_d at the times t: the samples (knots) or between them."""
    centre = ref.centre_for(model)
    offsets = ref.sample_many(np.asarray(t, dtype=float), model.nv).offset
    return np.array([_fk(model, pin.integrate(model.model, centre, d)) for d in offsets])


def _one_line(exc_info, *words):
    text = str(exc_info.value)
    assert "\n" not in text
    for w in words:
        assert w in text, (w, text)


def test_a_line_on_the_ur5_is_followed_and_stays_on_its_line(ur5):
    a, b, T = np.array([0.0, 0.02, 0.0]), np.array([-0.1, 0.1, 0.1]), 2.0
    sol = ee_path_reference(ur5, EndEffectorPath(shape="line", duration=T, start=a, end=b))
    home = _fk(ur5, ur5.home)
    ref = sol.reference
    assert ref.joints == tuple(ur5.joint_names)
    knots = np.array([_fk(ur5, pin.integrate(ur5.model, ur5.neutral(), p))
                      for p in ref.positions])
    want = home + a + np.outer(_s(ref.times / T), b - a)
    assert np.abs(knots - want).max() < 1e-4
    assert sol.max_error < 1e-4 and sol.rms_error <= sol.max_error
    between = _achieved(ur5, ref, np.linspace(0.0, T, 777))   # the spline between the knots
    u = (b - a) / np.linalg.norm(b - a)
    rel = between - (home + a)
    off_line = rel - np.outer(rel @ u, u)
    assert np.linalg.norm(off_line, axis=1).max() < 1e-4
    assert np.all(rel @ u > -1e-4) and np.all(rel @ u < np.linalg.norm(b - a) + 1e-4)
    ref.check(ur5)


def test_a_circle_on_the_paper_arm_keeps_its_radius_in_its_plane(arm):
    c, r, T = np.array([-0.3, 0.0, 0.0]), 0.08, 2.0
    path = EndEffectorPath(shape="circle", duration=T, centre=c, radius=r, normal="y", seed=BENT)
    sol = ee_path_reference(arm, path)
    centre = _fk(arm, arm.home) + c
    for p in (_achieved(arm, sol.reference, sol.reference.times),
              _achieved(arm, sol.reference, np.linspace(0.0, T, 501))):
        assert np.abs(np.hypot(p[:, 0] - centre[0], p[:, 2] - centre[2]) - r).max() < 1e-4
        assert np.abs(p[:, 1] - centre[1]).max() < 1e-4
    theta = 2 * np.pi * _s(np.array([0.0, 0.25, 0.5]))     # normal y: u = z, w = x
    want = centre + r * np.stack([np.sin(theta), 0 * theta, np.cos(theta)], axis=1)
    got = _achieved(arm, sol.reference, [0.0, 0.25 * T, 0.5 * T])
    assert np.abs(got - want).max() < 1e-4


def test_waypoints_are_reached_at_their_times(ur5):
    points = [[0.0, 0.0, 0.0], [0.0, 0.1, 0.05], [-0.08, 0.1, 0.0]]
    path = EndEffectorPath(shape="waypoints", points=points, times=[0.0, 1.0, 2.5])
    sol = ee_path_reference(ur5, path)
    got = _achieved(ur5, sol.reference, [0.0, 1.0, 2.5, 4.0])   # held after the end
    want = _fk(ur5, ur5.home) + np.array(points + [points[-1]])
    assert np.abs(got - want).max() < 1e-4
    v = sol.reference.sample_many(np.array([0.0, 1.0, 2.5]), ur5.nv).velocity
    assert np.abs(v).max() < 1e-2     # at rest at each waypoint (the spline through q)


def test_a_line_with_the_orientation_held_keeps_the_home_rotation(ur5):
    path = EndEffectorPath(shape="line", duration=2.0, end=[-0.1, 0.1, 0.1], orientation="hold")
    sol = ee_path_reference(ur5, path)
    data = ur5.model.createData()
    frame = ur5.model.getFrameId(ur5.end_effector)
    pin.framesForwardKinematics(ur5.model, data, ur5.home)
    home = data.oMf[frame].copy()
    t = np.linspace(0.0, 2.0, 301)
    offsets = sol.reference.sample_many(t, ur5.nv).offset
    centre = sol.reference.centre_for(ur5)
    for tk, d in zip(t, offsets):
        pin.framesForwardKinematics(ur5.model, data, pin.integrate(ur5.model, centre, d))
        pose = data.oMf[frame]
        # the angle of R Rₕᵀ from its trace, not log3: a second computation
        cos = np.clip((np.trace(pose.rotation @ home.rotation.T) - 1) / 2, -1, 1)
        assert np.arccos(cos) < 1e-3
        want = home.translation + np.array([-0.1, 0.1, 0.1]) * _s(tk / 2.0)
        assert np.linalg.norm(pose.translation - want) < 1e-4
    assert 0 < sol.max_angle_error < 1e-3
    with pytest.raises(UnreachablePath) as info:   # the wrist held, a stretched arm cannot go sideways
        ee_path_reference(ur5, EndEffectorPath(shape="line", duration=2.0, end=[0, 0.1, 0],
                                               orientation="hold"))
    _one_line(info, "rad off", "orientation = \"free\"")


@pytest.mark.parametrize("path, words", [
    (EndEffectorPath(shape="line", duration=2.0, end=[5.0, 0.0, 0.0]),
     ["cannot be followed at t = ", "residual", "mm (tolerance 1 mm)", "make the path smaller"]),
])
def test_an_unreachable_path_on_the_ur5_is_refused_in_one_line(ur5, path, words):
    with pytest.raises(UnreachablePath) as info:
        ee_path_reference(ur5, path)
    _one_line(info, *words)


def test_the_paper_arm_refuses_a_path_out_of_its_plane_or_from_its_singular_home(arm):
    with pytest.raises(UnreachablePath) as info:   # its plane is x-z: y is out of reach
        EndEffectorPath(shape="line", duration=1.0, start=[-0.3, 0, 0], end=[-0.3, 0.1, 0],
                        seed=BENT).check(arm)
    _one_line(info, "at t = ", "make the path smaller")
    with pytest.raises(UnreachablePath) as info:   # radial from the stretched home: J^T err = 0
        EndEffectorPath(shape="line", duration=1.0, start=[-0.3, 0, 0],
                        end=[-0.3, 0, 0.1]).check(arm)
    _one_line(info, "at t = 0 s", "seed = a bent configuration")


BAD_PATHS = [
    ({"shape": "spiral"}, "shape must be one of line, circle, waypoints"),
    ({"shape": "line", "duration": 1.0}, "needs end = [x, y, z]"),
    ({"shape": "line", "end": [0, 0, 0.1]}, "duration must be a finite number > 0"),
    ({"shape": "line", "duration": 1.0, "end": [0, 0.1]}, "end must be 3 finite numbers"),
    ({"shape": "line", "duration": 1.0, "end": [0, 0, 0.1], "radius": 0.1}, "has no radius"),
    ({"shape": "circle", "duration": 1.0, "radius": -0.1}, "radius must be a finite number > 0"),
    ({"shape": "circle", "duration": 1.0, "radius": 0.1, "normal": "w"},
     "normal must be one of x, y, z"),
    ({"shape": "waypoints", "points": [[0, 0, 0], [0, 0, 0.1]], "times": [0, 0]},
     "times must start at 0 and strictly increase"),
    ({"shape": "waypoints", "points": [[0, 0, 0]], "times": [0]}, "at least 2 finite"),
    ({"shape": "line", "duration": 1.0, "end": [0, 0, 0.1], "damping": 0.0},
     "damping must be a finite number > 0"),
    ({"shape": "line", "duration": 1.0, "end": [0, 0, 0.1], "orientation": "fixed"},
     "orientation must be one of free, hold"),
]


@pytest.mark.parametrize("fields, words", BAD_PATHS)
def test_bad_paths_are_refused_in_one_line(fields, words):
    with pytest.raises(InvalidReference) as info:
        EndEffectorPath(**fields)
    _one_line(info, words)
    with pytest.raises(ScenarioError) as info:   # and in a scenario file
        apply_overrides({"reference": {"kind": "ee_path", **fields}}, Scenario())
    _one_line(info, 'reference (kind = "ee_path")', words)


def test_unknown_ee_path_keys_are_refused_by_name():
    with pytest.raises(ScenarioError) as info:
        apply_overrides({"reference": {"kind": "ee_path", "shape": "line", "radious": 1}},
                        Scenario())
    _one_line(info, "unknown key 'radious'", "centre", "radius", "shape")


def test_an_unbound_path_refuses_to_be_sampled_and_a_seed_must_fit(arm):
    path = EndEffectorPath(shape="line", duration=1.0, end=[-0.1, 0.0, 0.0], seed=[0.0, 1.0, 0.0])
    with pytest.raises(InvalidReference) as info:
        path.sample(0.0, 2)
    _one_line(info, "bound_to(model)")
    with pytest.raises(InvalidReference) as info:
        path.bound_to(arm)
    _one_line(info, "seed has 3 entries", "nq = 2")


def test_the_toml_form_builds_the_same_reference(arm):
    path = EndEffectorPath(shape="circle", duration=1.5, centre=[-0.3, 0.0, 0.0], radius=0.05,
                           normal="y", seed=BENT)
    table = reference_table(path)
    assert table["kind"] == "ee_path" and table["shape"] == "circle"
    base = Scenario(initial_offset=[0.01, 0.0])
    sc, _ = apply_overrides({"reference": table}, base)
    assert isinstance(sc.reference, EndEffectorPath)
    np.testing.assert_array_equal(sc.reference.bound_to(arm).positions,
                                  ee_path_reference(arm, path).reference.positions)
    e0 = base.initial_offset - base.reference.sample(0.0, 2).offset
    np.testing.assert_allclose(sc.initial_offset, e0)   # e(0) kept: the path starts at δ = 0


def test_the_tracking_error_of_the_ik_samples_themselves_is_the_residual(arm):
    path = EndEffectorPath(shape="line", duration=1.0, start=[-0.3, 0, 0], end=[-0.3, 0, 0.1],
                           seed=BENT)
    sol = path.solve(arm)
    q = np.array([pin.integrate(arm.model, arm.neutral(), p) for p in sol.reference.positions])
    worst, rms = ee_tracking_error(SimpleNamespace(t=sol.times, q=q), arm, path)
    assert worst == pytest.approx(sol.max_error, abs=1e-12) and rms <= worst < 1e-6
    assert path.solve(arm) is sol        # cached for the arm


def test_a_run_on_the_paper_arm_tracks_a_circle(arm):
    path = EndEffectorPath(shape="circle", duration=1.5, centre=[-0.3, 0.0, 0.0], radius=0.05,
                           normal="y", seed=BENT)
    sc = Scenario(duration=1.5, reference=path, metrics_window=(0.0, 1.5))
    result = simulate(PAPER_GAINS.controller("ftbceso", arm), sc)
    worst, rms = ee_tracking_error(result, arm, path)
    assert worst < 1e-3 and rms < worst


def test_a_run_on_the_ur5_tracks_a_line(ur5):
    path = EndEffectorPath(shape="line", duration=1.0, end=[-0.05, 0.05, 0.05])
    sc = Scenario(duration=1.0, reference=path, initial_offset=np.full(6, 0.002),
                  metrics_window=(0.0, 1.0))
    result = simulate(default_gains(ur5, sc).controller("bc", ur5), sc)
    worst, rms = ee_tracking_error(result, ur5, path)
    assert worst < 5e-3 and rms < 2e-3


def test_metrics_json_reports_the_end_effector_error_of_an_ee_path_run(arm, tmp_path):
    from ftc_pin.experiments.arm_runs import run_arm, write_outputs

    path = EndEffectorPath(shape="line", duration=1.0, start=[-0.3, 0, 0], end=[-0.3, 0, 0.1],
                           seed=BENT)
    sc = Scenario(duration=1.0, reference=path, metrics_window=(0.5, 1.0))
    run = run_arm(arm, controllers=("ftbceso",), scenario=sc, gains=PAPER_GAINS)
    summary = write_outputs(run, arm, tmp_path, figures=False)
    worst, rms = ee_tracking_error(run["results"]["ftbceso"], arm, path, tuple(summary["window"]))
    entry = summary["ee_error"]["ftbceso"]
    assert (entry["max_m"], entry["rms_m"]) == (worst, rms)       # the same samples, the same sums
    assert (entry["max_mm"], entry["rms_mm"]) == (worst * 1e3, rms * 1e3)
    whole, _ = ee_tracking_error(run["results"]["ftbceso"], arm, path)
    assert summary["window"] == [0.5, 1.0] and worst < whole   # the initial error left out
    assert worst < 1e-3
    assert "ee_error" not in write_outputs(
        run_arm(arm, controllers=("bc",), scenario=Scenario(duration=0.2, metrics_window=(0.0, 0.2)),
                gains=PAPER_GAINS),
        arm, tmp_path / "sinusoid", figures=False)


def test_a_scenario_file_with_an_ee_path_runs_as_the_python_form(arm, tmp_path):
    from ftc_pin.sim.scenario_file import load_scenario_file

    file = tmp_path / "circle.toml"
    file.write_text('duration = 1.0\nmetrics_window = [0.0, 1.0]\n[reference]\nkind = "ee_path"\n'
                    'shape = "circle"\nduration = 1.0\ncentre = [-0.3, 0.0, 0.0]\n'
                    'radius = 0.04\nnormal = "y"\nseed = [0.0, 1.0]\n', encoding="utf-8")
    sc, _ = load_scenario_file(file, Scenario())
    path = EndEffectorPath(shape="circle", duration=1.0, centre=[-0.3, 0.0, 0.0], radius=0.04,
                           normal="y", seed=BENT)
    direct = Scenario(duration=1.0, metrics_window=(0.0, 1.0), reference=path,
                      initial_offset=sc.initial_offset)
    a = simulate(PAPER_GAINS.controller("bc", arm), sc)
    b = simulate(PAPER_GAINS.controller("bc", arm), direct)
    np.testing.assert_array_equal(a.q, b.q)
