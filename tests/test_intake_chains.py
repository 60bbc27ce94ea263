"""Which chain is controlled, and which frame is the end-effector (issue 37, items 3 and 4).

Fixtures (tests/fixtures/urdf/): ``tiny_humanoid.urdf`` (a 2-joint torso, two 3-joint arms whose
forearm also carries a 2-joint finger branch, a head; each wrist, finger and the head carry under
10 % of the moving mass, so the terminal-branch rule locks them by default) and
``finger_visuals.urdf`` (two joints; the last body frame in file order is fixed to the upper link).
Expectations come from the fixtures' own construction, not from the code under test.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ftc_pin.cli.app import main
from ftc_pin.exceptions import EndEffectorOnBase, FrameNotFound, FtcPinError, NotSerialArm
from ftc_pin.model.intake import load_arm

FIXTURES = Path(__file__).parent / "fixtures" / "urdf"
HUMANOID = str(FIXTURES / "tiny_humanoid.urdf")
FINGER = str(FIXTURES / "finger_visuals.urdf")

TORSO = ["torso_yaw", "torso_pitch"]
LEFT_ARM = ["l_shoulder", "l_elbow", "l_wrist"]
ALL = [*TORSO, *[f"{s}_{j}" for s in "lr" for j in ("shoulder", "elbow", "wrist", "finger1",
                                                      "finger2")], "neck"]


def test_ee_on_a_hand_controls_the_torso_and_that_arm_and_locks_the_rest():
    """--ee left_hand: the wrist the terminal-branch rule would lock is controlled; the rest is
    locked, each joint with the reason "not on the chain to --ee left_hand"."""
    arm = load_arm(HUMANOID, ee="left_hand")
    assert arm.joint_names == TORSO + LEFT_ARM
    assert arm.end_effector == "left_hand"
    reasons = dict(arm.intake.locked)
    assert set(reasons) == set(ALL) - set(TORSO + LEFT_ARM)
    assert set(reasons.values()) == {"not on the chain to --ee left_hand"}
    lines = arm.intake.lines()
    assert "controlled: torso_yaw..l_elbow, l_wrist (5 joints: the chain from the base to --ee " \
           "left_hand)" in lines
    assert "end-effector: left_hand (--ee; moved by l_wrist)" in lines
    # the frame is where the fixture puts it: 8 cm below the wrist joint, on the palm
    full = pin.buildModelFromUrdf(HUMANOID)
    q_full = pin.neutral(full)
    data = full.createData()
    pin.framesForwardKinematics(full, data, q_full)
    np.testing.assert_allclose(arm.ee_position(arm.neutral()),
                               data.oMf[full.getFrameId("left_hand")].translation, atol=1e-12)


def test_ee_on_a_fingertip_controls_the_finger_branch():
    """--ee l_fingertip: the finger off the forearm (locked by default) is controlled, the wrist not."""
    arm = load_arm(HUMANOID, ee="l_fingertip")
    assert arm.joint_names == [*TORSO, "l_shoulder", "l_elbow", "l_finger1", "l_finger2"]
    assert dict(arm.intake.locked)["l_wrist"] == "not on the chain to --ee l_fingertip"


def test_ee_keeps_the_stated_locks_on_the_chain(tmp_path):
    """A mimic joint on the chain to --ee stays locked, with its own reason (the physical rules run)."""
    text = Path(HUMANOID).read_text().replace(
        '<joint name="l_elbow" type="revolute">',
        '<joint name="l_elbow" type="revolute">\n    <mimic joint="l_shoulder"/>')
    path = tmp_path / "mimic_elbow.urdf"
    path.write_text(text)
    arm = load_arm(str(path), ee="left_hand")
    reasons = dict(arm.intake.locked)
    assert reasons["l_elbow"].startswith("mimic joint")
    assert reasons["l_shoulder"] == "drives mimic joints (l_elbow)"   # not "(a gripper)": its followers
    assert arm.joint_names == [*TORSO, "l_wrist"]


def test_the_refusal_lists_every_chain_with_its_joints_and_a_frame():
    """No --ee: each chain (those the terminal-branch rule locked too) with its joints and --ee."""
    with pytest.raises(NotSerialArm) as info:
        load_arm(HUMANOID)
    assert info.value.chains == [
        "torso_yaw..l_finger2 (6 joints, --ee l_fingertip)",
        "torso_yaw..l_elbow, l_wrist (5 joints, --ee left_hand)",
        "torso_yaw, torso_pitch, neck (3 joints, --ee head)",
        "torso_yaw, torso_pitch, r_shoulder..r_finger2 (6 joints, --ee r_fingertip)",
        "torso_yaw, torso_pitch, r_shoulder, r_elbow, r_wrist (5 joints, --ee right_hand)"]
    message = str(info.value)
    assert "\n" not in message and "Pass --ee FRAME" in message and "--lock none" in message
    for chain in info.value.chains:      # every frame it proposes works
        frame = chain.split("--ee ")[1].rstrip(")")
        assert load_arm(HUMANOID, ee=frame).end_effector == frame


def test_an_unknown_or_base_frame_is_refused_listing_the_chains():
    """--ee names no frame, or a frame on the fixed base: one line listing the chains to pick."""
    with pytest.raises(FrameNotFound, match="not found. Pass --ee with the frame of the chain") as info:
        load_arm(HUMANOID, ee="left_palm")
    assert "torso_yaw..l_elbow, l_wrist (5 joints, --ee left_hand)" in info.value.chains
    with pytest.raises(EndEffectorOnBase, match="--ee pelvis is fixed to the base") as base:
        load_arm(HUMANOID, ee="pelvis")
    assert isinstance(base.value, FtcPinError) and "--ee right_hand" in str(base.value)


def test_the_cli_refusal_is_one_line(capsys):
    """ftc-pin dynamics on the humanoid without --ee: exit 2, one stderr line naming the chains."""
    assert main(["dynamics", "--urdf", HUMANOID]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--ee left_hand" in err[0] and "5 chains:" in err[0]


def test_the_default_end_effector_is_the_distal_frame_not_a_visual_frame_upstream(caplog):
    """The finger's last body frame in file order is on the upper link: the default is finger_tip."""
    with caplog.at_level(logging.INFO, logger="ftc_pin.model.intake"):
        arm = load_arm(FINGER)
    assert arm.joint_names == ["finger_upper_joint", "finger_lower_joint"]
    full = pin.buildModelFromUrdf(FINGER)
    bodies = [f for f in full.frames if f.type == pin.FrameType.BODY]
    assert bodies[-1].name == "finger_upper_visuals"              # the trap the fixture sets
    assert full.names[bodies[-1].parentJoint] == "finger_upper_joint"
    assert arm.end_effector == "finger_tip"                       # the tip, 14 cm past the joint
    assert arm.model.names[arm.model.frames[arm.ee_frame_id].parentJoint] == "finger_lower_joint"
    line = "end-effector: finger_tip (distal frame of the chain; moved by finger_lower_joint)"
    assert line in arm.intake.lines()
    assert any(line in r.getMessage() for r in caplog.records)


def test_a_visual_frame_on_the_last_link_is_not_the_default(tmp_path):
    """Frames named for geometry on the distal link lose to any other frame there."""
    text = Path(FINGER).read_text().replace(
        '<joint name="finger_tip_fixed" type="fixed">', '<joint name="tip_fixed" type="fixed">')
    text = text.replace("</robot>", '  <joint name="late" type="fixed">\n    <parent link="finger_'
                        'lower"/><child link="finger_lower_collision"/>\n  </joint>\n  <link '
                        'name="finger_lower_collision"/>\n</robot>')
    path = tmp_path / "finger_collision_last.urdf"
    path.write_text(text)
    assert load_arm(str(path)).end_effector == "finger_tip"


@pytest.mark.parametrize("robot, frame", [("ur5", "tool0"), ("panda", "panda_hand_tcp"),
                                          ("talos_arm", "gripper_left_motor_single_link")])
def test_the_default_end_effector_of_known_arms_is_unchanged(robot, frame):
    """The rule keeps the frames the intake chose before it (tool frames, last body of the wrist)."""
    arm = load_arm(robot=robot)
    assert arm.end_effector == frame
    assert f"end-effector: {frame} (distal frame of the chain" in " ".join(arm.intake.lines())


def test_the_paper_arm_keeps_its_end_effector():
    """The paper's 2-link arm: end_effector (Table 3's point), said once in the intake lines."""
    from ftc_pin.resources import two_link_urdf

    arm = load_arm(str(two_link_urdf()))
    assert arm.end_effector == "end_effector" and arm.joint_names == ["joint1", "joint2"]
    assert arm.intake.locked == ()
    ee = load_arm(str(two_link_urdf()), ee="end_effector")
    assert ee.joint_names == arm.joint_names and ee.intake.locked == ()
