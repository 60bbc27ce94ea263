"""Task presets (ftc_pin.presets.tasks), their metrics (sim.task_metrics) and campaign phases.

Expectations are derived here independently: forward kinematics on a fresh Pinocchio ``Data``
of the CLIK's joint samples, the minimum-jerk profile's peak speed 15/8 Δ/T in closed form,
settling times of an exponential decay, e^{-t/τ} = band ⟺ t = τ ln(A / band), and the onset
map's phases counted on a grid of draws.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

import ftc_pin
from ftc_pin.campaign.spec import uniform_draw
from ftc_pin.campaign.task import TASK_COLUMNS, fault_phase, onset_draw
from ftc_pin.exceptions import InvalidParameter, InvalidReference
from ftc_pin.presets.arms import default_scenario, reach
from ftc_pin.presets.tasks import PickAndPlace, pick_and_place, task_directions
from ftc_pin.sim.task_metrics import _settling, task_metrics


@pytest.fixture(scope="module")
def ur5():
    return ftc_pin.RobotModel.from_example("ur5", load_visuals=False)


@pytest.fixture(scope="module")
def panda():
    return ftc_pin.RobotModel.from_example("panda", load_visuals=False)


def _fk(model, q) -> np.ndarray:
    data = model.model.createData()
    pin.framesForwardKinematics(model.model, data, q)
    return data.oMf[model.ee_frame_id].translation.copy()


def _joint_samples(model, solution) -> np.ndarray:
    """The CLIK's joint samples as configurations (the recorded reference at its own samples)."""
    ref = solution.reference
    centre = ref.centre_for(model)
    offsets = ref.sample_many(solution.times, model.nv).offset
    return np.array([pin.integrate(model.model, centre, d) for d in offsets])


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_pick_and_place_reaches_every_waypoint_within_a_micrometre(name, request):
    model = request.getfixturevalue(name)
    path = pick_and_place(model, 30.0)
    solution = path.solve(model)
    q = _joint_samples(model, solution)
    home = _fk(model, np.asarray(model.home))
    rests = path.rests(30.0)
    assert len(rests) >= 3                        # pick, place and home, at least once
    for a, b in rests:                            # at rest the path sits on a waypoint
        inside = (solution.times > a) & (solution.times < b)
        target = home + path.offsets(np.array([a]))[0]
        for k in np.flatnonzero(inside):
            assert np.linalg.norm(_fk(model, q[k]) - target) < 1e-6


def test_the_cycle_is_a_pick_and_a_place_above_a_table(ur5):
    task = PickAndPlace()
    path = pick_and_place(ur5, 30.0, task)
    up, across = task_directions(ur5)
    np.testing.assert_allclose(up, [0, 0, 1], atol=1e-9)          # the UR5 can lift at home
    assert abs(up @ across) < 1e-12 and abs(np.linalg.norm(across) - 1) < 1e-12
    P = path.points
    R = reach(ur5)
    span, drop = task.span * R, task.drop * R
    np.testing.assert_allclose(P[1], span * across, atol=1e-12)    # above the pick
    np.testing.assert_allclose(P[2], span * across - drop * up, atol=1e-12)   # the pick
    np.testing.assert_allclose(P[6], -span * across - drop * up, atol=1e-12)  # the place
    assert np.array_equal(P[2], P[3]) and np.array_equal(P[6], P[7])          # grasp pauses
    assert np.all(P[:, 2] <= 1e-12)              # never above the transfer height
    assert np.array_equal(P[0], P[-1]) and np.all(P[0] == 0)    # starts and ends at home
    T = path.times
    assert 2 * T[10] <= 30.0 < 3 * T[10] and len(T) == 21        # two cycles fit in 30 s
    np.testing.assert_allclose(np.diff(T)[[2, 6]], task.grasp)


def test_no_move_is_faster_than_the_task_speed(ur5):
    task = PickAndPlace()
    path = pick_and_place(ur5, 30.0, task)
    v = task.speed * reach(ur5)
    t = np.linspace(0.0, path.final_time, 200001)
    speed = np.linalg.norm(np.diff(path.offsets(t), axis=0), axis=1) / np.diff(t)
    assert speed.max() <= v * (1 + 1e-6)
    T, P = path.times, path.points
    k = int(np.argmax(np.linalg.norm(np.diff(P, axis=0), axis=1)))        # the longest move
    peak = 15 / 8 * np.linalg.norm(P[k + 1] - P[k]) / (T[k + 1] - T[k])  # quintic, closed form
    assert peak == pytest.approx(v, rel=1e-9)


def test_rests_and_motions_tile_the_run(ur5):
    path = pick_and_place(ur5, 30.0)
    rests, moves = path.rests(30.0), path.motions(30.0)
    cuts = sorted(rests + moves)
    assert cuts[0][0] == 0.0 and cuts[-1][1] == 30.0
    assert all(a1 == b0 for (_, b0), (a1, _) in zip(cuts, cuts[1:]))
    assert rests[-1] == (path.times[-2], 30.0)      # the last dwell and the hold after it


def test_a_bad_task_shape_is_refused():
    with pytest.raises(InvalidParameter, match="span"):
        PickAndPlace(span=0.0)
    with pytest.raises(InvalidParameter, match="shrink"):
        PickAndPlace(shrink=1.0)


def test_the_closed_form_arm_is_refused(two_link_closed_form):
    with pytest.raises(InvalidReference, match="Pinocchio arm"):
        pick_and_place(two_link_closed_form, 10.0)


def test_settling_of_an_exponential_decay_in_closed_form():
    t = np.arange(0.0, 2.0 + 1e-12, 1e-3)
    A, tau, band = 5e-3, 0.1, 1e-3
    dist = A * np.exp(-t / tau)
    expected = tau * math.log(A / band)                     # 0.1609 s
    assert _settling(t, dist, 0.0, 2.0, band) == pytest.approx(expected, abs=1e-3)
    assert _settling(t, np.full_like(t, 1e-4), 0.0, 2.0, band) == 0.0    # never left the band
    late = dist.copy()
    late[-1] = 2 * band                                     # out of the band at the rest's end
    assert _settling(t, late, 0.0, 2.0, band) is None


def test_task_metrics_of_a_run_on_the_path_are_zero(ur5):
    path = pick_and_place(ur5, 30.0)
    solution = path.solve(ur5)
    run = SimpleNamespace(t=solution.times, q=_joint_samples(ur5, solution))
    window = (0.0, path.final_time)                        # the samples end with the path
    m = task_metrics(run, ur5, path, window)
    assert m.max_mm < 1e-3 and m.rms_mm < 1e-3            # the CLIK's residual, < 1 µm
    assert m.unsettled == 0 and all(s == 0.0 for s in m.settling_s)
    assert len(m.waypoint_mm) == len(path.times) - 1 and max(m.waypoint_mm) < 1e-3
    away = SimpleNamespace(t=run.t, q=run.q.copy())
    away.q[:, 1] += 0.01                                   # the shoulder 10 mrad off
    m = task_metrics(away, ur5, path, window)
    assert m.unsettled == len(m.rests) and m.worst_settling_s == math.inf
    assert 1.0 < m.rms_mm < 20.0                           # about 0.01 rad × the reach


def test_onsets_fall_half_at_rest_half_in_motion(ur5):
    scenario = default_scenario(ur5, duration=30.0, task="pick-and-place")
    bounds = (6.0, 18.0)
    draws = (np.arange(4000) + 0.5) / 4000
    onsets = np.array([onset_draw(u, bounds, scenario) for u in draws])
    assert np.all((onsets >= bounds[0]) & (onsets <= bounds[1]))
    phases = [fault_phase(t, scenario) for t in onsets]
    assert phases == ["rest" if u < 0.5 else "motion" for u in draws]
    rest_time = sum(min(b, 18.0) - max(a, 6.0) for a, b in scenario.reference.rests(30.0)
                    if b > 6.0 and a < 18.0)
    gaps = np.diff(onsets[:2000])                          # uniform within the rests:
    step = rest_time / 2000                                # equal steps, but between rests
    jumps = np.abs(gaps - step) > 1e-9
    assert jumps.sum() == sum(1 for a, b in scenario.reference.rests(30.0)
                              if b > 6.0 and a < 18.0) - 1
    sinusoid = default_scenario(ur5, duration=30.0)
    assert [onset_draw(u, bounds, sinusoid) for u in draws[:50]] == \
        [uniform_draw(u, bounds) for u in draws[:50]]      # the paper's task: unchanged


@pytest.mark.slow
def test_a_task_campaign_has_the_end_effector_columns_and_league(ur5, tmp_path):
    from ftc_pin.campaign.campaign import Campaign
    from ftc_pin.campaign.league import league
    from ftc_pin.campaign.source import RobotSource
    from ftc_pin.campaign.spec import CampaignSpec

    scenario = default_scenario(ur5, duration=4.0, task="pick-and-place")
    campaign = Campaign.create(RobotSource("example", "ur5"), scenario=scenario,
                               spec=CampaignSpec(fault_kinds=("loss_of_effectiveness", "none")),
                               controllers=("bc", "ftbceso"), runs=2)
    assert set(TASK_COLUMNS) <= set(campaign.columns())
    rows = campaign.run_samples([0, 1])
    for row in rows:
        assert row["status"] == "ok" and row["ee_rms_mm"] > 0 and row["ee_max_mm"] >= \
            row["ee_rms_mm"]
        assert row["fault_phase"] == ("" if row["fault_kind"] == "none"
                                      else fault_phase(row["fault_onset"], scenario))
    from ftc_pin.campaign.table import read_table, write_rows

    write_rows(tmp_path / "runs.csv", campaign.columns(), rows, header=True)
    back = read_table(tmp_path / "runs.csv", campaign.columns())     # every row, typed
    assert len(back) == len(rows)
    assert [r["fault_phase"] for r in back] == [r["fault_phase"] for r in rows]
    assert [r["ee_rms_mm"] for r in back] == pytest.approx([r["ee_rms_mm"] for r in rows])
    table = league(rows, ["ftbceso", "bc"])
    assert table["ftbceso"]["EE RMS"] == pytest.approx(
        float(np.median([r["ee_rms_mm"] for r in rows if r["controller"] == "ftbceso"])))


@pytest.mark.slow
def test_simulate_with_the_task_writes_the_end_effector_metrics_and_page(tmp_path, capsys):
    import json

    from ftc_pin.cli.app import main

    out = tmp_path / "pp"
    assert main(["simulate", "--robot", "ur5", "--task", "pick-and-place", "--duration", "4",
                 "--controller", "bc,ftbceso", "--out", str(out), "-q"]) == 0
    printed = capsys.readouterr().out
    assert "task: pick-and-place, 1 cycle(s)" in printed
    assert "end-effector on its path" in printed and "settled rests" in printed
    ee = json.loads((out / "metrics.json").read_text())["ee_error"]
    assert set(ee) == {"bc", "ftbceso"}
    for entry in ee.values():
        assert entry["rms_mm"] == pytest.approx(entry["rms_m"] * 1e3)
        assert len(entry["settling_s"]) == len(entry["rests"]) >= 1
    assert ee["ftbceso"]["rms_mm"] < ee["bc"]["rms_mm"]
    html = (out / "report.html").read_text()
    assert "EE RMS [mm]" in html and f"{ee['ftbceso']['rms_mm']:.4g}" in html


def test_joint_waypoints_get_the_end_effector_metrics_too(tmp_path):
    """Joint waypoints with a pause: the error is ‖p(q) − p(q_d)‖ of the run's own reference,
    the rests are the pause and the hold after the last waypoint (metrics.json included)."""
    from ftc_pin.experiments.arm_runs import run_arm, write_outputs
    from ftc_pin.presets.paper import PAPER_GAINS
    from ftc_pin.sim.scenario import Scenario

    arm = ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())
    ref = ftc_pin.WaypointReference(points=[[0.0, 0.3], [0.3, 0.6], [0.3, 0.6], [0.1, 0.4]],
                                    times=[0.0, 1.0, 1.5, 2.5])
    assert ref.rests(3.0) == [(1.0, 1.5), (2.5, 3.0)] and ref.motions(3.0) == [(0.0, 1.0),
                                                                              (1.5, 2.5)]
    sc = Scenario(duration=3.0, reference=ref, metrics_window=(0.5, 3.0))
    run = run_arm(arm, controllers=("ftbceso",), scenario=sc, gains=PAPER_GAINS)
    result = run["results"]["ftbceso"]
    m = task_metrics(result, arm, ref, sc.metrics_window)
    data = arm.model.createData()
    dist = []
    for q, q_ref in zip(result.q, result.arrays["q_ref"]):
        pin.framesForwardKinematics(arm.model, data, q)
        p = data.oMf[arm.ee_frame_id].translation.copy()
        pin.framesForwardKinematics(arm.model, data, q_ref)
        dist.append(np.linalg.norm(p - data.oMf[arm.ee_frame_id].translation))
    dist = np.array(dist)
    inside = (result.t >= 0.5) & (result.t <= 3.0)
    assert m.max_mm == pytest.approx(1e3 * dist[inside].max(), rel=1e-12)
    assert m.rests == ((1.0, 1.5), (2.5, 3.0)) and len(m.waypoint_mm) == 3
    summary = write_outputs(run, arm, tmp_path, figures=False)
    assert summary["ee_error"]["ftbceso"]["rests"] == [[1.0, 1.5], [2.5, 3.0]]


@pytest.mark.slow
def test_the_survey_runs_the_task_and_says_which_arm_cannot(tmp_path, capsys):
    """``survey --task pick-and-place``: the arms that can do it run it, one that cannot is an
    'error' row naming why, the exit code says so in one line; the record names the task."""
    import csv

    from ftc_pin.cli.app import main
    from ftc_pin.provenance import record_for

    out = tmp_path / "sv"
    rc = main(["survey", "ur5", "double_pendulum", "--task", "pick-and-place", "--duration", "2",
               "--out", str(out), "-q"])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("ftc-pin")]
    rows = {r["arm"]: r for r in csv.DictReader(open(out / "survey.csv"))}
    assert rows["ur5"]["status"] == "ok"
    assert rows["double_pendulum"]["status"].startswith("error: the pick-and-place task needs")
    assert rc == 1 and len(err) == 1 and "could not run the scenario or task" in err[0]
    assert record_for(out / "survey.csv")["settings"]["task"] == "pick-and-place"
    assert (out / "report.html").is_file()
