"""Fault diagnosis and accommodation (issue 26): the diagnoser on known injected faults of the
paper's 2-link arm, no alarm on a fault-free run with friction, the end-effector force and a
payload mismatch, both engines bit for bit, the reduced model against Pinocchio's
buildReducedModel, and each accommodation mechanism needed (docs/recovery.md §7)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import ftc_pin
from ftc_pin.campaign import RobotSource
from ftc_pin.control.recovery import Recovery
from ftc_pin.exceptions import InvalidParameter
from ftc_pin.plant.actuators import (
    BiasFault,
    FloatFault,
    HardOver,
    LockInPlace,
    LossOfEffectiveness,
)
from ftc_pin.presets.paper import PAPER_GAINS
from ftc_pin.sim.accommodation import decouple
from ftc_pin.sim.diagnosis import DiagnosisSettings
from ftc_pin.sim.diagnosis_events import accepted_kinds, diagnosis_score
from ftc_pin.sim.scenario import paper_scenario
from ftc_pin.sim.simulator import simulate


@pytest.fixture(scope="module")
def arm():
    return ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())


@pytest.fixture(scope="module")
def heavy():
    """The paper's arm carrying 1 kg its controller's model lacks (the campaign's payload)."""
    return RobotSource("paper").plant(1.0)


def _run(arm, fault, plant=None, kind="ftbceso", recovery=None, **scenario):
    sc = replace(paper_scenario(**scenario), faults=(fault,) if fault is not None else ())
    recovery = Recovery() if recovery is None else recovery
    return simulate(PAPER_GAINS.controller(kind, arm, recovery=recovery), sc, plant,
                    on_divergence="record")


def test_no_alarm_without_a_fault(arm, heavy):
    """Friction (51), the end-effector force (50) from 10 s and a 1 kg payload mismatch, no
    actuator fault: BC and FTBCESO run 30 s without an alarm."""
    for kind in ("bc", "ftbceso"):
        result = _run(arm, None, heavy, kind)
        assert result.diagnoses == [], kind
        assert np.abs(result.residual[result.t >= 1.0]).max() < 1.0


@pytest.mark.parametrize("fault, kind, delay", [
    (LossOfEffectiveness(onset=12.0, joints=("joint2",), effectiveness=0.5),
     "loss_of_effectiveness", 0.05),
    (LossOfEffectiveness(onset=12.0, joints=("joint1",), effectiveness=0.3),
     "loss_of_effectiveness", 0.05),
    (BiasFault(onset=12.0, joints=("joint2",), bias=-4.0), "bias", 0.05),
    (FloatFault(onset=12.2, end=12.5, joints=("joint2",)), "float", 0.05),
    (HardOver(onset=7.4, end=7.6, direction=1.0, joints=("joint1",)), "hard_over", 0.05),
    (LockInPlace(onset=9.05, joints=("joint2",)), "lock_in_place", 0.3),
], ids=["loe j2 0.5", "loe j1 0.3", "bias j2", "float j2", "hard-over j1", "lock j2"])
def test_known_faults_are_detected_isolated_classified(arm, heavy, fault, kind, delay):
    """One injected fault (1 kg payload, the force on): the first alarm is on the faulted joint,
    within ``delay`` of the onset, names the kind, and α̂ is within 0.05 (no alarm elsewhere).

    The permanent lock runs without the payload: with it, the elbow swinging under its held
    torque raised a false alarm on the shoulder (onset 11.3 s) (the payload's unmodelled J̇ q̇ term
    beyond the threshold's bound; docs/recovery.md §7, "Limits")."""
    result = _run(arm, fault, None if isinstance(fault, LockInPlace) else heavy)
    joint = fault.joints[0]
    value = getattr(fault, "effectiveness", 1.0)
    score = diagnosis_score(result.diagnoses, kind, [joint], fault.onset, fault.end, value)
    assert score["diag_isolated"] and score["diag_false_alarms"] == 0, result.diagnoses
    assert score["diag_delay"] <= delay, score
    assert score["diag_kind_ok"], result.diagnoses
    if kind == "loss_of_effectiveness":
        assert score["diag_alpha_error"] <= 0.05, result.diagnoses


def test_a_transient_fault_is_noticed_to_clear(arm):
    """A 0.3 s float: the diagnosis ends once the actuator delivers its command again (the
    restart ends it; what follows is at most a check withdrawn undecided), and the arm is back
    on the full model within 1 s of the fault's end."""
    result = _run(arm, FloatFault(onset=12.2, end=12.5, joints=("joint2",)))
    first, *rest = result.diagnoses
    assert first["kind"] == "float" and first["cleared"] is not None
    assert 12.5 < first["cleared"] < 13.5
    assert all(e["kind"] == "pending" and e["cleared"] is not None and e["cleared"] < 13.5
               for e in rest), rest
    assert not result.diagnosis_kind[result.t >= 13.5].any()


def test_the_diagnoser_only_observes_by_default(arm):
    """Diagnosis on or off, the default law's run is the same bit for bit (Table 3 of the strict
    law and the default law's extension table cannot move)."""
    sc = paper_scenario(duration=18.0)
    controller = PAPER_GAINS.controller("ftbceso", arm)
    on = simulate(controller, sc)
    off = simulate(controller, sc, diagnosis=DiagnosisSettings(enabled=False))
    assert on.diagnoses and not off.diagnoses
    for key in ("q", "v", "u", "tau", "x_hat"):
        assert np.array_equal(on.arrays[key], off.arrays[key]), key


@pytest.mark.parity
def test_engines_agree_bit_for_bit_with_accommodation(arm, heavy):
    """A loss of effectiveness and a lock, accommodated: compiled == Python exactly."""
    sc = replace(paper_scenario(duration=14.0),
                 faults=(LossOfEffectiveness(onset=9.0, joints=("joint1",), effectiveness=0.4),
                         LockInPlace(onset=11.3, joints=("joint2",))))
    controller = PAPER_GAINS.controller("ftbceso", arm, recovery=Recovery.accommodating())
    fast = simulate(controller, sc, heavy, engine="compiled")
    slow = simulate(controller, sc, heavy, engine="python")
    assert {e["kind"] for e in fast.diagnoses} >= {"loss_of_effectiveness"}
    assert fast.metadata == slow.metadata
    for key in ("q", "v", "u", "tau", "x_hat", "residual", "diagnosis_kind", "alpha_hat",
                "bias_hat"):
        assert np.array_equal(fast.arrays[key], slow.arrays[key]), key


@pytest.mark.parametrize("joint, onset, end, payload", [
    ("joint2", 12.2, 12.25, False), ("joint1", 7.4, 7.7, True), ("joint1", 9.05, 9.1, True)],
    ids=["50 ms elbow", "0.3 s shoulder, payload", "50 ms shoulder, payload"])
def test_a_float_under_accommodation_is_no_loss_of_effectiveness(arm, heavy, joint, onset, end,
                                                                 payload):
    """Floats, accommodation on: the 50 ms float of the elbow was named a loss of effectiveness
    (the fit, unsure of α with the command barely moved, went through α̂ = 1.63), the others
    reported α̂ of -0.43 and 1.91. Each is a float, and every α̂ recorded or reported is within
    [0, 1]."""
    result = _run(arm, FloatFault(onset=onset, end=end, joints=(joint,)),
                  heavy if payload else None, recovery=Recovery.accommodating(),
                  duration=onset + 1.5)
    first, *rest = result.diagnoses
    assert first["joint"] == joint and first["kind"] == "float", result.diagnoses
    assert all(e["kind"] in ("float", "pending") for e in rest), rest
    assert 0.0 <= result.alpha_hat.min() and result.alpha_hat.max() <= 1.0
    assert all(0.0 <= e["effectiveness"] <= 1.0 for e in result.diagnoses), result.diagnoses


def test_the_accommodation_never_uses_an_effectiveness_above_one():
    """A fit at α̂ = 2.07 (as a fault ends): the command is not divided by it, and a float's
    delivered torque is not taken as 2.07 times its command."""
    from ftc_pin.sim.accommodation import accommodate
    from ftc_pin.sim.diagnosis import FLOAT, LOE, ROW_ALPHA, ROW_KIND, ROWS

    params = DiagnosisSettings().params(0.001, True, True)
    state = np.zeros((ROWS, 2))
    state[ROW_KIND] = LOE, FLOAT
    state[ROW_ALPHA] = 1.07                      # α̂ − 1
    u, u_obs = np.array([50.0, 50.0]), np.empty(2)
    accommodate(params, state, u, np.full(2, 100.0), u_obs)
    assert u.tolist() == [50.0, 50.0] and u_obs.tolist() == [50.0, 50.0]
    state[ROW_ALPHA] = -1.5                      # α̂ = -0.5: the float delivers nothing, not -25
    accommodate(params, state, u, np.full(2, 100.0), u_obs)
    assert u_obs[1] == 0.0


def test_accommodation_without_the_diagnoser_is_refused(arm):
    """Accommodation acts on the diagnoser's findings: simulate() with it on and the diagnoser
    off is refused in one line naming both switches, as the command line refuses it."""
    controller = PAPER_GAINS.controller("ftbceso", arm, recovery=Recovery.accommodating())
    with pytest.raises(InvalidParameter, match="not both") as info:
        simulate(controller, paper_scenario(duration=0.05),
                 diagnosis=DiagnosisSettings(enabled=False))
    message = str(info.value)
    assert "DiagnosisSettings(enabled=False)" in message and "Recovery" in message
    assert "\n" not in message


def test_decoupled_model_is_pinocchios_reduced_model(arm):
    """The law's model with a dead joint (:func:`decouple`) is buildReducedModel's at the lock
    angle: M_hh, C_hh (locked v = 0), G_h of the full model equal the reduced model's M, C, G."""
    rng = np.random.default_rng(3)
    for model in (arm, ftc_pin.RobotModel.from_example("ur5")):
        full = model.model
        data = full.createData()
        for _ in range(5):
            q = pin.randomConfiguration(full)
            dead_index = int(rng.integers(full.nv))
            lock_id = full.getJointId(model.joint_names[dead_index])
            reduced = pin.buildReducedModel(full, [lock_id], q)
            rdata = reduced.createData()
            healthy = [i for i in range(full.nv) if i != dead_index]
            v = rng.normal(size=full.nv)
            v[dead_index] = 0.0
            M = pin.crba(full, data, q).copy()
            M = np.triu(M) + np.triu(M, 1).T
            C = pin.computeCoriolisMatrix(full, data, q, v).copy()
            G = pin.computeGeneralizedGravity(full, data, q).copy()
            dead = np.zeros(full.nv, dtype=bool)
            dead[dead_index] = True
            Ml, Cl = np.empty_like(M), np.empty_like(C)
            decouple(dead, M, C, Ml, Cl)
            qh, vh = q[healthy], v[healthy]
            Mr = pin.crba(reduced, rdata, qh).copy()
            Mr = np.triu(Mr) + np.triu(Mr, 1).T
            Cr = pin.computeCoriolisMatrix(reduced, rdata, qh, vh)
            Gr = pin.computeGeneralizedGravity(reduced, rdata, qh)
            np.testing.assert_allclose(Ml[np.ix_(healthy, healthy)], Mr, atol=1e-12)
            np.testing.assert_allclose(Cl[np.ix_(healthy, healthy)], Cr, atol=1e-12)
            np.testing.assert_allclose(G[healthy], Gr, atol=1e-12)
            assert not Ml[dead_index, healthy].any() and not Cl[healthy, dead_index].any()


def test_bad_diagnosis_settings_raise():
    with pytest.raises(InvalidParameter):
        DiagnosisSettings(observer_gain=0.0)
    with pytest.raises(InvalidParameter):
        DiagnosisSettings(confirm=0)


def _last10(result):
    """max |e| per joint over the last 10 s (inf: diverged)."""
    if result.divergence is not None:
        return np.full(result.nv, np.inf)
    return np.abs(result.e[result.t >= result.t[-1] - 10.0]).max(axis=0)


def test_accommodating_a_lost_elbow_keeps_the_shoulder(arm, heavy):
    """The elbow's actuator locked for good from 11.34 s (sample 67 of the seed-0 paper
    campaign, 1 kg payload): FTBCESO's shoulder error over the last 10 s is 2.2 rad without the
    lost-joint accommodation (the ESO books the dead elbow's command as a disturbance on the
    shoulder), below BC's with it."""
    from ftc_pin.campaign import Campaign

    campaign = Campaign.create(RobotSource("paper"), runs=200, seed=0)
    sc = campaign.scenario_for(campaign.sample(67), arm)

    def shoulder(kind, recovery):
        result = simulate(PAPER_GAINS.controller(kind, arm, recovery=recovery), sc, heavy,
                          on_divergence="record")
        return _last10(result)[0]

    bc = shoulder("bc", Recovery())
    assert shoulder("ftbceso", Recovery()) > 1.0 > bc
    assert shoulder("ftbceso", Recovery(accommodate_lost_joint=True)) <= bc


def test_an_exit_resets_only_the_exiting_joints_observer():
    """reset_observer_joints: in torque space (Δd̂ = −M x̂3) the exiting joint's entry is zeroed
    and the others' are kept; x̂2 of the exiting joint is v; q, x̂1, v, the other x̂2 unchanged."""
    from ftc_pin.sim.layout import reset_observer_joints

    nq = nv = 4
    rng = np.random.default_rng(5)
    A = rng.normal(size=(nv, nv))
    M = A @ A.T + nv * np.eye(nv)
    y = rng.normal(size=2 * nq + 3 * nv)
    before = y.copy()
    inside = np.array([True, False, False, True])
    dead = np.array([False, False, True, False])
    reset_observer_joints(y, nq, nv, inside, dead, M)
    iv, ix3 = 2 * nq, 2 * nq + 2 * nv
    torque_before, torque_after = -M @ before[ix3:], -M @ y[ix3:]
    np.testing.assert_allclose(torque_after[[0, 2, 3]], torque_before[[0, 2, 3]], rtol=1e-12)
    assert abs(torque_after[1]) < 1e-12 * np.abs(torque_before).max()
    expected = before[:ix3].copy()
    expected[iv + nv + 1] = before[iv + 1]            # x̂2 of joint 1 = v1
    np.testing.assert_array_equal(y[:ix3], expected)


def test_a_float_on_the_panda_does_not_throw_away_the_wrist_payload_estimate():
    """Panda, seed-0 sample 15 (joint 3 floats for 0.18 s at 15.3 s, 3 kg payload): with the
    lost-joint accommodation resetting the whole ESO at each exit while joint 3 is out,
    FTBCESO's wrist lost its payload compensation, sagged, left its funnel and reset it again
    (ISE 15.6 against BC's 8.5); taking only the exiting joints out keeps it below BC's."""
    from ftc_pin.campaign import Campaign

    campaign = Campaign.create(RobotSource("example", "panda"), runs=200, seed=0)
    sample = campaign.sample(15)
    robot = campaign.robot.load()
    sc, plant = campaign.scenario_for(sample, robot), campaign.robot.plant(sample.payload_kg, None)

    def ise(kind):
        result = simulate(campaign.gains.controller(kind, robot,
                                                    recovery=Recovery.accommodating()),
                          sc, plant, on_divergence="record")
        return float(np.sum(result.e[result.t >= sc.metrics_window[0]] ** 2))

    assert ise("ftbceso") < 0.5 * ise("bc")


def test_accommodating_a_compounded_loss_of_effectiveness(arm, heavy):
    """The paper scenario's own faults (α = 0.6 from 15 s, ũ = 5 N·m from 20 s, both joints) on
    top of α = 0.21 on the elbow from 12 s (0.13 in all), 1 kg payload: FTBCESO oscillates at
    0.4 rad without the effectiveness accommodation, holds max |e| ≤ 0.05 rad with it."""
    from ftc_pin.plant.actuators import paper_faults

    sc = replace(paper_scenario(), faults=paper_faults() + (
        LossOfEffectiveness(onset=12.0, joints=("joint2",), effectiveness=0.21),))

    def final(recovery):
        result = simulate(PAPER_GAINS.controller("ftbceso", arm, recovery=recovery), sc, heavy,
                          on_divergence="record")
        return _last10(result).max()

    assert final(Recovery()) > 0.2
    assert final(Recovery(accommodate_effectiveness=True)) <= 0.05


def test_strict_law_has_no_accommodation():
    assert not Recovery.strict().accommodate_effectiveness
    assert not Recovery.strict().accommodate_lost_joint
    assert Recovery.accommodating().accommodate_lost_joint


def _event(t, joint, kind, alpha=1.0):
    return {"t": t, "joint": joint, "kind": kind, "classified_at": None, "effectiveness": alpha,
            "bias": 0.0, "cleared": None}


def test_a_lock_scored_by_what_it_delivers():
    """A lock holding 1 % of u_m delivers what a float does (either name is right, flagged as
    the equivalence); one holding 30 % must be named a lock; one at 99 % may be a hard-over."""
    assert accepted_kinds("lock_in_place", 1.0, 100.0) == {"lock_in_place", "float"}
    assert accepted_kinds("lock_in_place", 30.0, 100.0) == {"lock_in_place"}
    assert accepted_kinds("lock_in_place", -99.0, 100.0) == {"lock_in_place", "hard_over"}
    assert accepted_kinds("float", 0.0, 100.0) == {"float"}
    near = diagnosis_score([_event(9.1, "j2", "float")], "lock_in_place", ["j2"], 9.0, 9.5, 0.0,
                           held={"j2": 1.0}, limits={"j2": 100.0})
    assert near["diag_kind_ok"] and near["diag_kind_equivalent"]
    far = diagnosis_score([_event(9.1, "j2", "float")], "lock_in_place", ["j2"], 9.0, 9.5, 0.0,
                          held={"j2": 30.0}, limits={"j2": 100.0})
    assert not far["diag_kind_ok"] and not far["diag_kind_equivalent"]


def test_isolation_coverage_and_withdrawn_alarms_scored():
    """A healthy joint alarmed during the fault breaks isolation (and is no false alarm); a
    fault on every joint that shows on some is isolated with its coverage below 1; an alarm
    withdrawn undecided is passed over for the kind, not for the delay."""
    blamed = diagnosis_score([_event(9.01, "j1", "bias"), _event(9.02, "j2", "bias")], "bias",
                             ["j1"], 9.0, np.inf, 0.0)
    assert blamed["diag_detected"] and not blamed["diag_isolated"]
    assert blamed["diag_false_alarms"] == 0
    part = diagnosis_score([_event(9.01, "j1", "loss_of_effectiveness", 0.4)],
                           "loss_of_effectiveness", ["j1", "j2"], 9.0, np.inf, 0.4)
    assert part["diag_isolated"] and part["diag_coverage"] == 0.5 and part["diag_kind_ok"]
    assert part["diag_alpha_error"] == pytest.approx(0.0)
    withdrawn = diagnosis_score([_event(9.01, "j1", "pending"), _event(9.3, "j1", "bias")],
                                "bias", ["j1"], 9.0, np.inf, 0.0)
    assert withdrawn["diag_kind_ok"] and withdrawn["diag_delay"] == pytest.approx(0.01)
    undecided = diagnosis_score([_event(9.01, "j1", "pending")], "bias", ["j1"], 9.0, np.inf,
                                0.0)
    assert undecided["diag_detected"] and not undecided["diag_kind_ok"]
    assert undecided["diag_kind"] == "pending"
    loe = diagnosis_score([_event(9.01, "j1", "pending", 0.4)], "loss_of_effectiveness", ["j1"],
                          9.0, np.inf, 0.3)
    assert loe["diag_detected"] and loe["diag_alpha_error"] is None   # no estimate was named
    late = diagnosis_score([_event(10.6, "j1", "float")], "float", ["j1"], 9.0, 10.0, 0.0)
    assert not late["diag_detected"] and late["diag_false_alarms"] == 1


def test_decide_kind_names_what_the_joint_delivers():
    """α̂ ≈ 0: the delivered torque α̂ x + ũ̂ near 0 is a float, near ±u_m a hard-over, near the
    torque delivered before the alarm a lock; α̂ ≈ 1 with an offset a bias; else a loss of
    effectiveness; nothing left to explain: healthy."""
    from ftc_pin.sim.diagnosis import BIAS, FLOAT, HARD_OVER, HEALTHY, LOCK, LOE, decide_kind

    def kind(alpha, b, x=40.0, pre=35.0, tol=2.0):
        return decide_kind(alpha, b, x, pre, 1.0, 100.0, 0.05, 0.08, tol)
    assert kind(0.01, 0.5) == FLOAT
    assert kind(0.01, -99.0) == HARD_OVER            # delivers -98.6: within tol of -u_m
    assert kind(-0.02, 36.0) == LOCK                 # delivers 35.2: the torque held
    assert kind(0.01, 5.0, pre=20.0) == FLOAT        # 5.4 nearer 0 than 20 or 100
    assert kind(0.01, 70.0, pre=40.0) == HARD_OVER   # 70.4 nearer 100 than 40
    assert kind(1.01, -4.0) == BIAS
    assert kind(0.5, 0.0) == LOE
    assert kind(1.0, 0.5) == HEALTHY
    # α̂ > 1 is no loss of effectiveness: the deviation at the command (2.07·40 − 40), a bias
    assert kind(2.07, 0.0) == BIAS
    assert kind(2.07, -42.8) == HEALTHY


def test_a_fit_unsure_of_alpha_is_read_at_the_command():
    """The command has not moved enough to tell α from ũ: nothing delivered for 5 N·m asked is
    a float (α 0), anything else a bias of the deviation at the command (α 1)."""
    from ftc_pin.sim.diagnosis import at_the_command

    assert at_the_command(1.6, -7.7, 5.0, 1.0) == pytest.approx((0.0, 0.3))
    assert at_the_command(0.5, 0.0, 5.0, 1.0) == pytest.approx((1.0, -2.5))
    assert at_the_command(1.6, -0.5, 0.5, 1.0) == pytest.approx((1.0, -0.2))  # command ~ 0


def test_a_lock_read_first_as_a_loss_of_effectiveness_is_renamed():
    """UR5, sample 20 of the calibration seed: the shoulder-lift actuator locks at -73 N·m while
    the command ramps; the first decision (50 ms in, α̂ ≈ 0.2) read a loss of effectiveness,
    and the kind now follows the fit once it is confident (α̂ ≈ 0.002): a lock."""
    from ftc_pin.campaign import Campaign

    campaign = Campaign.create(RobotSource("example", "ur5"), runs=21, seed=1,
                               controllers=("ftbceso",))
    (row,) = campaign.run_samples([20])
    assert row["fault_kind"] == "lock_in_place" and row["fault_joint"] == "shoulder_lift_joint"
    assert row["diag_isolated"] and row["diag_kind"] == "lock_in_place", row


def test_events_from_records_split_at_a_restart():
    """Codes pending → LOE → pending (restart) → bias → healthy, and a lone pending alarm: three
    events on joint a (the restart ends the first), one withdrawn on joint b."""
    from ftc_pin.sim.diagnosis import BIAS, LOE, PENDING
    from ftc_pin.sim.diagnosis_events import diagnosis_events

    t = np.arange(12) * 0.1
    kind = np.zeros((12, 2), dtype=np.int8)
    kind[1:3, 0], kind[3:5, 0], kind[5, 0], kind[6:8, 0] = PENDING, LOE, PENDING, BIAS
    kind[9:11, 1] = PENDING
    alpha, bias = np.ones((12, 2)), np.zeros((12, 2))
    alpha[4, 0], bias[7, 0] = 0.4, -3.0
    events = [e.as_dict() for e in diagnosis_events(t, ["a", "b"], kind, alpha, bias)]
    assert [(e["joint"], e["kind"]) for e in events] == [
        ("a", "loss_of_effectiveness"), ("a", "bias"), ("b", "pending")]
    first, second, withdrawn = events
    assert first["t"] == pytest.approx(0.1) and first["classified_at"] == pytest.approx(0.3)
    assert first["cleared"] == pytest.approx(0.5) and first["effectiveness"] == 0.4
    assert second["t"] == pytest.approx(0.5) and second["cleared"] == pytest.approx(0.8)
    assert second["bias"] == -3.0
    assert withdrawn["classified_at"] is None and withdrawn["cleared"] == pytest.approx(1.1)
