"""Implausible inertias are said at intake, and a degenerate run never says "ok" (issue 37, item 5).

A forearm of 7.4 kg with 128 kg·m² (a radius of gyration of 4.2 m) saturated every controller
the whole run and exited 0 with status "ok". Here: the intake line naming the link; a run
saturated most of its fault-free part, out of its range, or diagnosing faults never injected
is "degenerate" with its cause in metrics.json, the table, the campaign rows, the league, and
the CLI exits 1 with one line; the paper's fault-injected runs stay "ok".
"""

from __future__ import annotations

import json
import logging
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from ftc_pin import PAPER_GAINS, paper_scenario
from ftc_pin.campaign import Campaign, read_table
from ftc_pin.campaign.league import league, league_markdown
from ftc_pin.campaign.run import run_campaign
from ftc_pin.campaign.source import RobotSource
from ftc_pin.campaign.spec import CampaignSpec
from ftc_pin.campaign.table import summarize, summary_text
from ftc_pin.model.urdf_checks import GYRATION_ABSOLUTE, read_urdf
from ftc_pin.plant.actuators import LossOfEffectiveness, Saturation
from ftc_pin.sim.degenerate import (
    MIN_JUDGED_TIME,
    SATURATED_FRACTION,
    SPURIOUS_DIAGNOSES,
    JointRanges,
    degenerate_cause,
)
from ftc_pin.sim.outcome import run_outcome

TWO_LINK = Path(__file__).resolve().parents[1] / "urdf" / "two_link_point_mass.urdf"


def _with_link2(inertial: str, geometry: str = "") -> str:
    """The paper's URDF with link2's <inertial> (and optional geometry) replaced."""
    text = TWO_LINK.read_text()
    start = text.index('<link name="link2">')
    end = text.index("</link>", start)
    return text[:start] + f'<link name="link2">\n{inertial}\n{geometry}\n  ' + text[end:]


FOREARM = """    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="7.4"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="128" iyz="0" izz="128"/>
    </inertial>"""


@pytest.fixture(scope="module")
def forearm(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("forearm") / "forearm.urdf"
    path.write_text(_with_link2(FOREARM).replace('effort="100"', 'effort="7"'))
    return path


# ---------------------------------------------------------------- (a) the intake line

def test_the_issues_forearm_is_one_warning_naming_link_mass_inertia_gyration_and_fix(forearm):
    lines = read_urdf(forearm).inertia_warnings
    assert len(lines) == 1, lines
    line = lines[0]
    for said in ("link 'link2'", "7.4 kg", "128 kg·m²", "radius of gyration", "4.16 m",
                 "check the URDF's <inertial> of 'link2'"):
        assert said in line, (said, line)
    assert "\n" not in line


def test_the_paper_arm_and_a_plausible_solid_are_not_flagged(tmp_path):
    assert read_urdf(TWO_LINK).inertia_warnings == ()
    # a 0.8 m × 0.1 m × 0.1 m box of 2 kg: I_max = m (a² + b²) / 12 = 0.108 kg·m², k = 0.23 m
    box = """    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.00333" ixy="0" ixz="0" iyy="0.108" iyz="0" izz="0.108"/>
    </inertial>"""
    shape = ('<visual><origin xyz="0.4 0 0"/><geometry><box size="0.8 0.1 0.1"/></geometry>'
             '</visual>')
    path = tmp_path / "box.urdf"
    path.write_text(_with_link2(box, shape))
    assert read_urdf(path).inertia_warnings == ()


def test_no_example_robot_data_urdf_is_flagged():
    """Placeholder inertias on sensor frames, fingers and fixed bases are not said (76 files)."""
    from example_robot_data.robots_loader import getModelPath

    root = Path(getModelPath("ur_description/urdf/ur5_robot.urdf"))      # .../robots
    said, read = [], 0
    for path in sorted(root.rglob("*.urdf")):
        try:
            lines = read_urdf(path).inertia_warnings
        except Exception:       # a file ftc_pin refuses for another reason (e.g. romeo_laas_small)
            continue
        read += 1
        said += [f"{path.name}: {line}" for line in lines]
    assert read >= 50 and said == [], said


def test_a_known_small_shape_bounds_the_gyration_below_the_absolute_bound(tmp_path):
    """k = 1.2 m < GYRATION_ABSOLUTE, but the link is a 0.1 m sphere at its own frame."""
    k = 1.2
    assert k < GYRATION_ABSOLUTE
    inertial = f"""    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="{k ** 2}" ixy="0" ixz="0" iyy="{k ** 2}" iyz="0" izz="{k ** 2}"/>
    </inertial>"""
    sphere = '<collision><geometry><sphere radius="0.1"/></geometry></collision>'
    path = tmp_path / "sphere.urdf"
    text = _with_link2(inertial, sphere).replace(
        '<joint name="ee_joint" type="fixed">\n    <parent link="link2"/>\n    '
        '<child link="end_effector"/>\n    <origin xyz="0.4 0 0"',
        '<joint name="ee_joint" type="fixed">\n    <parent link="link2"/>\n    '
        '<child link="end_effector"/>\n    <origin xyz="0.05 0 0"')
    path.write_text(text)
    (line,) = read_urdf(path).inertia_warnings
    assert "link 'link2'" in line and "the link's size 0.1 m" in line


def test_intake_logs_the_line_once(forearm, caplog):
    from ftc_pin.model.intake import load_arm

    with caplog.at_level(logging.WARNING, logger="ftc_pin"):
        load_arm(urdf=forearm)
    said = [r.getMessage() for r in caplog.records if "implausible inertia" in r.getMessage()]
    assert len(said) == 1 and said[0].startswith("forearm: link 'link2'"), said


# ---------------------------------------------------------------- (b) degenerate runs

def _fake(t, saturated=None, position=None, diagnoses=(), names=("j1", "j2")):
    n = len(t)
    return SimpleNamespace(
        divergence=None, joint_names=list(names), diagnoses=list(diagnoses),
        arrays={"t": np.asarray(t, dtype=float),
                "saturated": np.zeros((n, 2), bool) if saturated is None else saturated,
                "position": np.zeros((n, 2)) if position is None else position})


def test_each_cause_is_named_and_a_clean_run_has_none():
    t = np.arange(0, 3.001, 0.01)
    assert degenerate_cause(_fake(t)) == ""
    sat = np.zeros((t.size, 2), bool)
    sat[: int(SATURATED_FRACTION * t.size) + 5, 1] = True
    assert "j2 saturated" in degenerate_cause(_fake(t, saturated=sat))
    pos = np.zeros((t.size, 2))
    pos[-1, 0] = -22.0
    ranges = JointRanges(np.full(2, -1.57), np.full(2, 1.57), ("rad", "rad"))
    cause = degenerate_cause(_fake(t, position=pos), ranges=ranges)
    assert "j1 reached -22 rad, past its range [-1.57, 1.57] rad" in cause
    pos[-1, 0] = -2.3         # past the limit, but by less than half the range: a tracking error
    assert degenerate_cause(_fake(t, position=pos), ranges=ranges) == ""
    alarms = [{"t": 0.5 + 0.1 * i, "joint": "j1", "kind": "bias"} for i in range(SPURIOUS_DIAGNOSES)]
    assert f"{SPURIOUS_DIAGNOSES} fault diagnoses with no fault injected" in degenerate_cause(
        _fake(t, diagnoses=alarms))
    pending = [dict(a, kind="pending") for a in alarms]
    assert degenerate_cause(_fake(t, diagnoses=pending)) == ""


def test_what_happens_after_a_fault_is_not_a_sign_of_a_wrong_set_up():
    t = np.arange(0, 3.001, 0.01)
    fault = LossOfEffectiveness(effectiveness=0.2, onset=1.5, joints=("j1",))
    # after the onset: saturated (70 % of the run) and mis-isolated alarms on the other joint
    alarms = [{"t": 1.6 + 0.1 * i, "joint": "j2", "kind": "bias"} for i in range(10)]
    sat = np.repeat((t >= 0.9)[:, None], 2, axis=1)
    assert sat.mean() > SATURATED_FRACTION
    assert degenerate_cause(_fake(t, saturated=sat, diagnoses=alarms), faults=(fault,)) == ""
    assert degenerate_cause(_fake(t, saturated=sat, diagnoses=alarms)) != ""    # no fault
    # a saturated start shorter than MIN_JUDGED_TIME is not judged either
    short = t < MIN_JUDGED_TIME - 0.1
    assert degenerate_cause(_fake(t[short], saturated=np.ones((short.sum(), 2), bool))) == ""


def test_a_saturated_run_without_faults_is_degenerate_not_ok():
    scenario = paper_scenario(duration=1.5, saturation=Saturation(2.0), faults=(),
                              external_force=None, metrics_window=(0.0, 1.5))
    from ftc_pin.model.two_link import TwoLinkPointMass

    o = run_outcome(PAPER_GAINS.controller("bc", TwoLinkPointMass()), scenario)
    assert o.status == "degenerate", (o.status, o.message)
    assert "saturated" in o.message and o.metrics is not None and np.isfinite(o.metrics.ise)


def test_simulate_says_degenerate_in_metrics_table_and_exits_1_with_one_line(forearm, tmp_path):
    """The issue's 7 N·m, kept by --effort-limit: the forearm cannot hold itself (29 N·m of gravity).

    Without it the intake replaces the 7 N·m (below 1.5 × the gravity load) by its estimate,
    6900 N·m, and the default gains track: the saturation this test once saw there was the
    e2 loop beyond the control period (rate·dt = 3.6; issue 37, item 9), no longer the rule.
    """
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "ftc_pin", "simulate", "--urdf", str(forearm),
                           "--controller", "bc", "--duration", "2", "--effort-limit", "7",
                           "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "implausible inertia" in proc.stderr                       # (a), said at intake
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("ftc-pin: bc (degenerate: joint1 saturated"), last
    assert last.endswith("the results are written, marked so in metrics.json"), last
    entry = json.loads((out / "metrics.json").read_text())["controllers"]["bc"]
    assert entry["status"] == "degenerate"
    assert "saturated" in entry["cause"] and entry["stopped_by"] is None
    assert "degenerate: joint1 saturated" in proc.stdout


def test_the_forearm_with_estimated_limits_is_no_longer_degenerate(forearm):
    """With the intake's 6900/6600 N·m the default gains once put the e2 loop at rate·dt = 3.6
    and saturated it 62-87 % of the fault-free run; capped at 1.2 it tracks (issue 37, item 9)."""
    from ftc_pin.control.gains import GainSet
    from ftc_pin.model.intake import load_arm
    from ftc_pin.presets.arms import default_gains, default_scenario
    from ftc_pin.sim.simulator import simulate

    robot = load_arm(urdf=forearm)
    scenario = default_scenario(robot, duration=3.0)
    gains: GainSet = default_gains(robot, scenario)
    result = simulate(gains.controller("bc", robot), scenario)
    assert result.degenerate == ""
    assert result.arrays["saturated"][result.arrays["t"] >= 0.5].mean() < 0.01


def test_the_paper_runs_with_their_injected_faults_stay_ok(tmp_path):
    """Diagnoses after the 15 s and 20 s faults are of injected faults: not spurious."""
    out = tmp_path / "paper"
    proc = subprocess.run([sys.executable, "-m", "ftc_pin", "simulate", "--paper", "-q",
                           "--duration", "22", "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())["controllers"]
    for kind in ("bc", "bceso", "ftbceso"):
        assert metrics[kind]["status"] == "ok", (kind, metrics[kind]["cause"])
        assert metrics[kind]["diagnosis"], kind       # the faults were diagnosed


def test_table_3s_runs_strict_law_full_length_are_ok_so_its_numbers_stand():
    from ftc_pin.studies.paper_eval import evaluate_gains, score

    ev = evaluate_gains(PAPER_GAINS, paper_scenario(), law="strict")
    assert {k: ev[k]["status"] for k in ev} == {"bc": "ok", "bceso": "ok", "ftbceso": "ok"}, ev
    assert score(ev)["feasible"]


# ---------------------------------------------------------------- campaigns and leagues

def test_a_campaign_row_carries_degenerate_and_the_tables_count_it_apart(tmp_path):
    scenario = paper_scenario(duration=2.0, saturation=Saturation(2.0), external_force=None,
                              metrics_window=(0.0, 2.0))
    spec = CampaignSpec(fault_kinds=("none",), initial_error=0.0)
    camp = Campaign.create(RobotSource("paper"), controllers=("bc",), runs=2, seed=3,
                           batch_size=1, scenario=scenario, spec=spec)
    rows = read_table(run_campaign(camp, tmp_path / "camp", workers=1, plots=False).table)
    assert [r["status"] for r in rows] == ["degenerate", "degenerate"], rows
    assert all("saturated" in r["error"] for r in rows)
    s = summarize(rows, ["bc"])["bc"]
    assert (s["ok"], s["degenerate"], s["diverged"]) == (0, 2, 0)
    assert s["ise_median"] is not None          # scored as it ran, not dropped
    assert "degenerate" in summary_text(rows, ["bc"]).splitlines()[0]


def test_the_league_has_a_degenerate_column_only_when_a_run_is():
    def row(controller, sample, status, ise):
        return {"controller": controller, "sample": sample, "status": status, "ise": ise,
                "iae": 1.0, "max_abs_error": 0.1, "funnel_violations": 0,
                "control_effort": 1.0, "torque_variation": 1.0, "saturation_time": 0.0}

    rows = [row("ftbceso", 0, "ok", 1.0), row("bc", 0, "degenerate", 2.0),
            row("ftbceso", 1, "ok", 1.0), row("bc", 1, "ok", 0.5)]
    table = league(rows, ["ftbceso", "bc"])
    assert table["bc"]["ok"] == 1 and table["bc"]["degenerate"] == 1
    assert table["bc"]["ISE"] == pytest.approx(1.25)      # the degenerate run scored as it ran
    md = league_markdown(table, ["ftbceso", "bc"], title="t", command="c")
    assert "| degenerate |" in md and "| bc | 1 / 2 | 0 | 1 |" in md
    clean = [dict(r, status="ok") for r in rows]
    assert "degenerate" not in league_markdown(league(clean, ["ftbceso", "bc"]),
                                               ["ftbceso", "bc"], title="t", command="c")
