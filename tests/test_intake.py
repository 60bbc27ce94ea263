"""Model intake for real URDFs: one small URDF fixture per rule (tests/fixtures/urdf/).

Expectations are derived independently: closed forms for the pendulum's
effort estimate, Pinocchio's Python calls for the compiled engine's dynamics,
the fixture's own construction for which joints are grippers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ftc_pin.model.native_kernel as native_kernel
from ftc_pin.cli.app import main
from ftc_pin.model.intake import _condition, load_arm
from ftc_pin.model.loading import load_robot
from ftc_pin.model.native_kernel import NativeModel
from ftc_pin.model.urdf_checks import NoInertia, NotSerialArm

FIXTURES = Path(__file__).parent / "fixtures" / "urdf"


def fixture(name: str) -> str:
    return str(FIXTURES / name)


def test_unaligned_continuous_joints_run_in_the_shim():
    """A continuous joint about -z, an unaligned revolute one: the shim's M, C, G, ABA are Pinocchio's."""
    robot = load_arm(fixture("unaligned_continuous.urdf"))
    kinds = {j.shortname() for j in robot.model.joints[1:]}
    assert {"JointModelRevoluteUnboundedUnaligned", "JointModelRevoluteUnaligned"} <= kinds
    native = NativeModel(robot)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = robot.integrate(np.asarray(robot.home), rng.uniform(-1, 1, robot.nv))
        v, tau = rng.normal(size=robot.nv), rng.normal(size=robot.nv)
        M, C, G = native.dynamics_terms(q, v)
        terms = robot.dynamics_terms(q, v)
        np.testing.assert_array_equal(M, terms.mass_matrix)
        np.testing.assert_array_equal(C, terms.coriolis_matrix)
        np.testing.assert_array_equal(G, terms.gravity)
        np.testing.assert_array_equal(native.forward_dynamics(q, v, tau),
                                      pin.aba(robot.model, robot.data, q, v, tau, pin.Convention.WORLD))


def test_effort_limit_estimate_of_a_point_mass_pendulum():
    """No effort limit: u_m = 2 m g L + 50 rad/s² · m L² = 44.62 → 45 N·m (two digits, rounded up)."""
    robot = load_arm(fixture("no_effort.urdf"))
    m, g, L = 2.0, 9.81, 0.5
    expected = 2 * m * g * L + 50.0 * m * L ** 2
    assert expected == pytest.approx(44.62)
    assert robot.effort_limit == pytest.approx([45.0])
    assert robot.intake.effort_source == "estimated"
    assert robot.intake.effort_estimated == ("hinge",)
    assert any("estimated" in line for line in robot.intake.lines())
    overridden = load_arm(fixture("no_effort.urdf"), effort_limit=7.0)
    assert overridden.effort_limit == pytest.approx([7.0])
    assert overridden.intake.effort_source == "--effort-limit"


def test_gripper_joints_are_found_by_structure():
    """Two prismatic fingers (one a mimic) after the last revolute joint: locked; --lock none keeps them."""
    robot = load_arm(fixture("arm_gripper.urdf"))
    reasons = dict(robot.intake.locked)
    assert set(reasons) == {"slide_l", "slide_r"}
    assert "mimic" in reasons["slide_r"]
    assert robot.joint_names == ["j1", "j2", "j3"]
    keep = load_arm(fixture("arm_gripper.urdf"), lock=["none"])   # both fingers: two chains, chosen
    assert keep.nv == 5 and keep.intake.locked == ()
    assert load_robot(fixture("arm_gripper.urdf"), lock=["j1"])[0].joint_names == [
        "j2", "j3", "slide_l", "slide_r"]


def test_a_single_jaw_is_locked():
    """A terminal revolute joint named like a tool (jaw_joint) is locked; the arm keeps its 3 joints."""
    robot = load_arm(fixture("tool_jaw.urdf"))
    assert [name for name, _ in robot.intake.locked] == ["jaw_joint"]
    assert robot.nv == 3


def test_a_joint_moving_no_mass_is_locked_or_refused():
    """The wrist whose link has no <inertial> is locked with its reason; with --lock none it is refused."""
    robot = load_arm(fixture("massless_wrist.urdf"))
    assert dict(robot.intake.locked) == {"wrist": "moves no mass (its links have no <inertial>)"}
    with pytest.raises(NoInertia, match="flange"):
        load_arm(fixture("massless_wrist.urdf"), lock=[])


def test_a_lock_that_keeps_a_massless_joint_names_it_and_the_lock_that_runs(capsys):
    """--lock j1 on the massless wrist: one line naming the joint, its link and the --lock to
    pass; it once said "no mass on its moving links (links without <inertial>: wrist, (links
    without <inertial>: flange)): it is a kinematics-only description"."""
    from ftc_pin.cli.app import main
    from ftc_pin.model.urdf_checks import MasslessJointsKept

    with pytest.raises(MasslessJointsKept) as info:
        load_arm(fixture("massless_wrist.urdf"), lock=["j1"])
    message = str(info.value)
    assert "joint wrist moves no mass (link without <inertial>: flange)" in message
    assert "(--lock j1,wrist)" in message and "kinematics-only" not in message
    assert isinstance(info.value, NoInertia)
    assert load_arm(fixture("massless_wrist.urdf"), lock=["j1", "wrist"]).joint_names == ["j2", "j3"]
    assert main(["dynamics", "--urdf", fixture("massless_wrist.urdf"), "--lock", "none"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "add it to --lock (--lock wrist)" in err[0], err


def test_several_chains_are_refused_unless_ee_picks_one():
    """Two equal arms on a torso: refused naming both hands; --ee left_hand locks the right arm."""
    with pytest.raises(NotSerialArm, match="(?s)left_hand.*right_hand.*--ee"):
        load_arm(fixture("two_arms.urdf"))
    left = load_arm(fixture("two_arms.urdf"), ee="left_hand")
    assert left.joint_names == ["left_shoulder", "left_elbow"]
    assert {name for name, _ in left.intake.locked} == {"right_shoulder", "right_elbow"}


def test_home_posture_without_srdf_is_not_singular():
    """Straight up at neutral (singular): the chosen home is well-conditioned and off its limits."""
    robot = load_arm(fixture("stretched.urdf"))
    assert _condition(robot, pin.neutral(robot.model)) < 0.05
    assert robot.intake.home_source == "chosen"
    assert _condition(robot, np.asarray(robot.home)) >= 0.05
    lo, hi = robot.lower_position_limit, robot.upper_position_limit
    assert np.all(robot.home >= lo + 0.15 * (hi - lo) - 1e-12)
    assert np.all(robot.home <= hi - 0.15 * (hi - lo) + 1e-12)


def test_the_ur3_loader_quirk_is_stated():
    """example-robot-data's 'ur3' reads ur5_robot.urdf: the intake says it is a UR5."""
    robot, _ = load_robot(robot="ur3")
    assert any("ur5" in line and "not a ur3" in line for line in robot.intake.notices)


@pytest.mark.parametrize("name, cause", [
    ("floating.urdf", "floating base"),
    ("malformed.urdf", "not well-formed XML"),
    ("no_inertia.urdf", "no mass on its moving links"),
    ("nan_mass.urdf", "link 'l2' has a mass of nan"),
    ("negative_mass.urdf", "link 'l2' has a negative mass"),
    ("zero_axis.urdf", "joint 'j2' has the axis"),
    ("indefinite_inertia.urdf", "link 'base' has an inertia tensor that is not positive"),
    ("two_arms.urdf", "not one serial arm"),
])
def test_broken_or_non_arm_files_give_one_line_and_exit_2(name, cause, capsys):
    """Each broken or non-arm fixture: exit code 2 and one stderr line naming the cause, no traceback."""
    code = main(["dynamics", "--urdf", fixture(name)])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("ftc-pin: error:")
    assert cause in err
    assert "Traceback" not in err


def test_compile_definitions_come_from_the_wheels_cmake_config():
    """The flags read from pinocchioTargets.cmake include every definition the shim was once built with."""
    prefix = native_kernel.pinocchio_prefix()
    defines, includes = native_kernel.usage_requirements(prefix)
    hand_copied = ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "BOOST_MPL_LIMIT_LIST_SIZE=30",
                   "BOOST_MPL_LIMIT_VECTOR_SIZE=30", "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
                   "BOOST_FUSION_INVOKE_MAX_ARITY=12")
    assert set(hand_copied) <= set(defines)
    assert not any("$<" in d or "\\" in d for d in defines)
    assert str(prefix / "include") in includes


def test_the_cache_key_follows_the_compiler(monkeypatch, tmp_path):
    """Two different compilers ($CXX) give two different cached shim names."""
    import shutil

    monkeypatch.setenv("FTC_PIN_CACHE_DIR", str(tmp_path))
    found = [c for c in ("g++", "clang++", "c++") if shutil.which(c)]
    names = set()
    for compiler in found:
        monkeypatch.setenv("CXX", compiler)
        names.add(native_kernel.library_path(build=False).name)
    real = {str(Path(shutil.which(c)).resolve()) for c in found}
    assert len(names) == len({shutil.which(c) for c in found}) or len(real) == 1
    assert len(found) >= 1


@pytest.mark.slow
def test_a_shim_that_cannot_be_built_falls_back_to_python_with_a_warning(tmp_path):
    """engine='auto' with a shim that fails to compile: one warning, the Python loop runs, no traceback."""
    import os
    import subprocess
    import sys

    script = (
        "import logging, numpy as np\n"
        "logging.basicConfig(level=logging.WARNING)\n"
        "import ftc_pin.model.native_kernel as nk\n"
        "nk._source = lambda: b'this is not C++;\\n'\n"
        "from ftc_pin.model.intake import load_arm\n"
        "from ftc_pin.presets.arms import default_gains, default_scenario\n"
        "from ftc_pin.sim.simulator import simulate\n"
        f"arm = load_arm({fixture('unaligned_continuous.urdf')!r})\n"
        "sc = default_scenario(arm, duration=0.2)\n"
        "r = simulate(default_gains(arm, sc).controller('ftbceso', arm), sc)\n"
        "print('finite', bool(np.isfinite(r.arrays['q']).all()))\n")
    env = dict(os.environ, FTC_PIN_CACHE_DIR=str(tmp_path),
               PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "finite True" in proc.stdout
    assert "running the Python loop" in proc.stderr and "Traceback" not in proc.stderr


# ------------------------------------------------ intake messages name the cause and the fix

_LINK = ('<link name="{n}"><inertial><mass value="1"/><origin xyz="0.5 0 0"/><inertia ixx="0.01" '
         'iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')
_LIMIT = '<limit effort="10" velocity="1" lower="-3" upper="3"/>'


def _chain_urdf(tmp_path, middle_type: str, middle_limit: str = _LIMIT, first_limit: str = _LIMIT):
    """base -j1 (revolute)- l1 -jm (``middle_type``)- l2 -j2 (revolute)- l3, written to a file."""
    text = ('<robot name="chain"><link name="base"/>' + "".join(_LINK.format(n=n) for n in ("l1", "l2", "l3"))
            + f'<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
              f'<axis xyz="0 0 1"/>{first_limit}</joint>'
            + f'<joint name="jm" type="{middle_type}"><parent link="l1"/><child link="l2"/>'
              f'<origin xyz="1 0 0"/><axis xyz="0 0 1"/>{middle_limit}</joint>'
            + '<joint name="j2" type="revolute"><parent link="l2"/><child link="l3"/>'
              f'<origin xyz="1 0 0"/><axis xyz="0 0 1"/>{_LIMIT}</joint></robot>')
    path = tmp_path / "chain.urdf"
    path.write_text(text)
    return str(path)


def _one_line(argv, capsys):
    code = main([str(a) for a in argv])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    return code, err


def test_a_planar_joint_mid_chain_is_named_planar_and_can_be_locked(tmp_path, capsys):
    """A planar joint between two revolute ones: "a planar joint", not "a floating base"; --lock it works."""
    urdf = _chain_urdf(tmp_path, "planar", middle_limit="")
    code, err = _one_line(["dynamics", "--urdf", urdf], capsys)
    assert code == 2 and len(err) == 1, err
    assert "joint 'jm' is a planar joint" in err[0] and "--lock jm" in err[0]
    assert "floating" not in err[0]
    robot = load_arm(urdf, lock=["jm"])
    assert list(robot.model.names[1:]) == ["j1", "j2"]


def test_a_revolute_joint_without_a_limit_is_told_to_add_one(tmp_path, capsys):
    """A revolute joint without <limit>: add <limit effort velocity lower upper>, or make it continuous."""
    urdf = _chain_urdf(tmp_path, "revolute", first_limit="")
    code, err = _one_line(["dynamics", "--urdf", urdf], capsys)
    assert code == 2 and len(err) == 1, err
    assert "joint 'j1' is revolute but has no <limit>" in err[0]
    assert '<limit effort="…" velocity="…" lower="…" upper="…"/>' in err[0]
    assert 'type="continuous"' in err[0] and "well-formed XML" not in err[0]


@pytest.mark.parametrize("name", ["../x", "sub/x", "/tmp/x", "..", ""])
def test_survey_name_must_be_a_plain_file_name(name, tmp_path, capsys):
    """`survey --name ../x` would write outside --out: refused before any work, nothing written."""
    out = tmp_path / "a" / "out"
    code, err = _one_line(["survey", _chain_urdf(tmp_path, "revolute"), "--duration", "0.05",
                           "--out", out, "--name", name], capsys)
    assert code == 2 and len(err) == 1, err
    assert "--name must be a plain file name" in err[0]
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["chain.urdf"]


def _no_range_urdf(tmp_path, position: str) -> Path:
    """The paper's 2-link arm with joint2's limits lower = upper = ``position``."""
    import ftc_pin

    text = ftc_pin.two_link_urdf().read_text()
    old = '<limit lower="-3.14159265" upper="3.14159265" effort="100" velocity="10"/>'
    assert text.count(old) == 2
    head, tail = text.rsplit(old, 1)
    path = tmp_path / "no_range.urdf"
    path.write_text(head + f'<limit lower="{position}" upper="{position}" effort="100" '
                           'velocity="10"/>' + tail)
    return path


def test_a_joint_without_range_at_zero_is_locked_and_said(tmp_path):
    """lower = upper = 0: a fixed joint; the default rules lock it, with an intake line."""
    robot = load_arm(_no_range_urdf(tmp_path, "0"))
    assert robot.joint_names == ["joint1"]
    assert dict(robot.intake.locked)["joint2"].startswith("no range")
    assert any("joint2" in line and "no range" in line for line in robot.intake.lines())


@pytest.mark.parametrize("position, lock, needle", [
    ("0.5", None, "fixed joint"), ("0.5", ["joint2"], "fixed joint"),
    ("0", ["none"], "--lock"), ("0", ["joint1"], "--lock"),
])
def test_a_joint_without_range_that_would_be_controlled_is_refused(tmp_path, position, lock, needle):
    """lower = upper elsewhere than 0 (a lock holds it at 0), or left out of --lock: one line with the fix."""
    from ftc_pin.exceptions import JointWithoutRange

    with pytest.raises(JointWithoutRange, match=f"joint 'joint2' has lower = upper = {position}.*{needle}"):
        load_arm(_no_range_urdf(tmp_path, position), lock=lock)


def test_a_joint_without_range_is_one_line_on_the_command_line(tmp_path, capsys):
    """`dynamics --urdf` of such an arm: exit 2, one line naming the joint and the fix."""
    rc = main(["dynamics", "--urdf", str(_no_range_urdf(tmp_path, "0.5"))])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 2 and len(err) == 1 and "joint2" in err[0] and "<origin>" in err[0]


def test_a_limit_of_zeros_is_an_exporters_placeholder_not_a_fixed_joint(tmp_path):
    """lower = upper = effort = velocity = 0 (CAD exporters' "not set"): kept, with a warning."""
    path = _no_range_urdf(tmp_path, "0")
    path.write_text(path.read_text().replace('<limit lower="0" upper="0" effort="100" velocity="10"/>',
                                             '<limit lower="0" upper="0" effort="0" velocity="0"/>'))
    robot = load_arm(path, effort_limit=20.0)
    assert robot.joint_names == ["joint1", "joint2"]
    assert any("joint2" in w and "not set" in w for w in robot.intake.warnings)


# ------------------------------------------------ issue 37: XML the strict parse refused or misnamed

def test_undeclared_namespace_prefixes_are_ignored_with_one_line():
    """drake:/gz: attributes and elements never declared: the arm of the declared file, one line said.

    The reference is the same file with xmlns:drake and xmlns:gz declared (what Pinocchio and
    yourdfpy read as it is): the same joints, masses, limits and dynamics.
    """
    robot = load_arm(fixture("foreign_namespace.urdf"))
    declared = load_arm(fixture("foreign_namespace_declared.urdf"))
    assert (robot.model.nq, robot.model.nv) == (declared.model.nq, declared.model.nv) == (2, 2)
    assert robot.joint_names == declared.joint_names == ["shoulder", "elbow"]
    masses = [inertia.mass for inertia in robot.model.inertias]
    assert masses == [inertia.mass for inertia in declared.model.inertias]
    assert masses[1:] == [2.0, 1.25]          # the fixture's <mass> values, base fixed
    assert robot.effort_limit == pytest.approx([60.0, 30.0])
    assert robot.end_effector == declared.end_effector == "tool0"
    q = np.array([0.3, -0.7])
    np.testing.assert_array_equal(robot.mass_matrix(q), declared.mass_matrix(q))
    said = [line for line in robot.intake.lines() if "never declared" in line]
    assert len(said) == 1, robot.intake.lines()
    assert "drake, gz" in said[0] and "2 elements, 3 attributes" in said[0]   # counted by hand
    assert not [line for line in declared.intake.lines() if "declared" in line]


def test_the_text_handed_on_for_undeclared_prefixes_loads_in_every_reader(tmp_path):
    """The declared text goes to Pinocchio, yourdfpy reads it, and MuJoCo's plant is Pinocchio's arm."""
    from ftc_pin.model.urdf_checks import FOREIGN_NAMESPACE, read_urdf
    from ftc_pin.plant.mujoco_plant import MujocoPlant

    text = read_urdf(fixture("foreign_namespace.urdf")).text
    assert f'xmlns:drake="{FOREIGN_NAMESPACE}1"' in text and f'xmlns:gz="{FOREIGN_NAMESPACE}2"' in text
    assert pin.buildModelFromXML(text).nq == 2
    yourdfpy = pytest.importorskip("yourdfpy")
    copy = tmp_path / "declared.urdf"
    copy.write_text(text)
    assert sorted(yourdfpy.URDF.load(str(copy), load_meshes=False).actuated_joint_names) == [
        "elbow", "shoulder"]
    robot = load_arm(fixture("foreign_namespace.urdf"))
    plant = MujocoPlant.from_robot(robot)
    for q in (np.array([0.3, -0.7]), np.array([-1.2, 2.0])):
        np.testing.assert_allclose(plant.mass_matrix(q), robot.mass_matrix(q), atol=1e-12)


def test_the_arm_with_undeclared_prefixes_runs(tmp_path, capsys):
    """`simulate --urdf` of it: exit 0, the prefixes said once on stdout, nothing on stderr."""
    code = main(["simulate", "--urdf", fixture("foreign_namespace.urdf"), "--duration", "0.05",
                 "--controller", "bc", "--out", str(tmp_path / "run")])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert sum("never declared" in line for line in out.splitlines()) == 1
    assert "never declared" not in err and "Traceback" not in err


@pytest.mark.parametrize("name", ["malformed_xacro_comment.urdf", "arm_xacro_export.urdf"])
def test_a_broken_file_that_mentions_xacro_is_not_called_xacro(name, tmp_path, capsys):
    """Broken XML from xacro's output (its comment, its xmlns:xacro, a file name with 'xacro'):
    the message names the XML error, not "an unexpanded xacro file"."""
    path = tmp_path / name
    path.write_text((FIXTURES / "malformed_xacro_comment.urdf").read_text())
    code, err = _one_line(["dynamics", "--urdf", path], capsys)
    assert code == 2 and len(err) == 1, err
    assert "not well-formed XML (mismatched tag: line 19" in err[0]
    assert "unexpanded xacro" not in err[0] and "Expand it" not in err[0]


def test_a_real_unexpanded_xacro_file_is_called_so(tmp_path, capsys):
    """Macros and ${} without xmlns:xacro (an unbound prefix), and with it: "an unexpanded xacro file"."""
    plain = fixture("unexpanded.urdf.xacro")
    code, err = _one_line(["dynamics", "--urdf", plain], capsys)
    assert code == 2 and len(err) == 1, err
    assert "it is an unexpanded xacro file (element <xacro:property>" in err[0]
    assert "`xacro robot.urdf.xacro > robot.urdf`" in err[0]
    declared = tmp_path / "declared.urdf.xacro"
    declared.write_text(Path(plain).read_text().replace(
        '<robot name="arm">', '<robot name="arm" xmlns:xacro="http://www.ros.org/wiki/xacro">'))
    code, err = _one_line(["dynamics", "--urdf", declared], capsys)
    assert code == 2 and len(err) == 1, err
    assert "it is an unexpanded xacro file (element <xacro:property>)" in err[0]


def test_a_generic_file_name_shows_the_robot_name(tmp_path, capsys):
    """model.urdf is the arm "pick_arm" (its <robot name>); a telling file name keeps its stem."""
    import ftc_pin
    from ftc_pin.experiments.survey import parse_entries

    path = fixture("model.urdf")
    assert load_arm(path).name == "pick_arm"
    assert load_arm(path).intake.robot_name == "pick_arm"
    assert ftc_pin.RobotModel.from_urdf(path, load_visuals=False).name == "pick_arm"
    assert ftc_pin.RobotModel.from_urdf(path, name="mine", load_visuals=False).name == "mine"
    assert [e.label for e in parse_entries([path])] == ["pick_arm"]
    assert main(["dynamics", "--urdf", path]) == 0
    assert capsys.readouterr().out.startswith("robot: pick_arm ")
    text = Path(path).read_text()
    for stem, robot_name, shown in (("left_picker", "pick_arm", "left_picker"),
                                    ("robot", "robot", "robot"),       # both generic: the stem
                                    ("urdf", "", "urdf")):             # no <robot name>
        copy = tmp_path / f"{stem}.urdf"
        copy.write_text(text.replace('<robot name="pick_arm">', f'<robot name="{robot_name}">'))
        assert load_arm(copy).name == shown
        assert [e.label for e in parse_entries([str(copy)])] == [shown]


def test_a_prismatic_joint_is_in_m_and_n_in_every_label(tmp_path, monkeypatch, capsys):
    """The lift (prismatic, a JointModelPZ) is in m and N: figures, metrics.json, the table's
    error columns and the intake's effort line; the revolute joints stay in rad and N·m."""
    import json

    import ftc_pin.sim.plots as plots

    robot = load_arm(fixture("prismatic_lift.urdf"))
    assert [j.shortname() for j in robot.model.joints[1:]] == ["JointModelPZ", "JointModelRY",
                                                               "JointModelRY"]
    assert [(u.position, u.effort) for u in robot.joint_units] == [("m", "N"), ("rad", "N·m"),
                                                                   ("rad", "N·m")]
    (estimated,) = [line for line in robot.intake.notices if "estimated for" in line]
    assert "lift 370 N, shoulder 47 N·m:" in estimated and "50 (m/s² or rad/s²)" in estimated
    labels = {}
    save = plots.save_figure

    def keep_labels(fig, path, **kw):
        labels[Path(path).name] = [ax.get_ylabel() for ax in fig.axes if ax.get_ylabel()]
        return save(fig, path, **kw)

    monkeypatch.setattr(plots, "save_figure", keep_labels)
    out = tmp_path / "run"
    code = main(["simulate", "--urdf", fixture("prismatic_lift.urdf"), "--duration", "0.05",
                 "--controller", "bc", "--out", str(out)])
    stdout, err = capsys.readouterr()
    assert code == 0, err
    expected = {"fig4.png": ["lift\n[m]", "shoulder\n[rad]", "elbow\n[rad]"],
                "fig5.png": ["$e_{1}$ lift\n[m]", "$e_{1}$ shoulder\n[rad]", "$e_{1}$ elbow\n[rad]"],
                "fig6.png": ["$u$ lift\n[N]", "$u$ shoulder\n[N·m]", "$u$ elbow\n[N·m]"],
                "fig7.png": ["lift\n[m]", "shoulder\n[rad]", "elbow\n[rad]"],
                "fig8.png": ["$\\Delta d$ lift\n[N]", "$\\Delta d$ shoulder\n[N·m]",
                             "$\\Delta d$ elbow\n[N·m]"]}
    assert labels == expected
    summary = json.loads((out / "metrics.json").read_text())
    assert summary["joint_units"] == [
        {"kind": "prismatic", "position": "m", "velocity": "m/s", "effort": "N"},
        {"kind": "revolute", "position": "rad", "velocity": "rad/s", "effort": "N·m"},
        {"kind": "revolute", "position": "rad", "velocity": "rad/s", "effort": "N·m"}]
    assert "ISE [m², rad²]" in stdout and "IAE [m, rad]" in stdout and "[rad²]" not in stdout
    assert main(["dynamics", "--urdf", fixture("prismatic_lift.urdf")]) == 0
    assert "prismatic joints (q in m, v in m/s, G in N; " in capsys.readouterr().out


def test_a_revolute_arm_keeps_its_labels():
    """The paper's arm (revolute): rad and N·m everywhere, the table's header as it always was."""
    import ftc_pin
    from ftc_pin.experiments.arm_runs import summary_table
    from ftc_pin.model.units import REVOLUTE

    robot = ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf(), load_visuals=False)
    assert robot.joint_units == (REVOLUTE, REVOLUTE)
    entry = {"status": "ok", "ise": 1.0, "iae": 2.0, "max_abs_error": 3.0, "funnel_violations": 0,
             "funnel_resets": 0, "saturation_time": 0.0}
    for units in (None, [REVOLUTE.as_dict()] * 2):
        table = summary_table({"robot": "paper", "joint_names": ["joint1", "joint2"],
                               "joint_units": units, "end_effector": "ee", "window": [2.0, 30.0],
                               "controllers": {"bc": entry}}).splitlines()
        assert table[1] == ("controller   ISE [rad²]  IAE [rad]  max|e| [rad]  funnel exits  resets"
                            "  sat. time [s]  status")
        assert table[2] == ("bc              1.00000      2.000      3.00e+00             0       0"
                            "          0.000  ok")


def test_a_diagnosed_bias_is_said_in_the_joints_unit():
    """ũ̂ of a diagnosed bias: N on the prismatic lift, N·m on a revolute joint (metrics.json's units)."""
    from ftc_pin.experiments.arm_runs import diagnosis_lines
    from ftc_pin.model.units import PRISMATIC, REVOLUTE

    def event(joint):
        return {"t": 1.0, "joint": joint, "kind": "bias", "bias": 2.5, "cleared": None}

    summary = {"joint_names": ["lift", "shoulder"],
               "joint_units": [PRISMATIC.as_dict(), REVOLUTE.as_dict()],
               "controllers": {"ftbceso": {"diagnosis": [event("lift"), event("shoulder")]}}}
    lift, shoulder = diagnosis_lines(summary)
    assert lift.endswith("on lift: bias, ũ̂ = 2.5 N")
    assert shoulder.endswith("on shoulder: bias, ũ̂ = 2.5 N·m")


def _gripper_urdf(tmp_path, massless_pad: bool = False) -> str:
    """A gripper on its own: a drive finger, a mimic finger and (optionally) a pad joint whose
    link has no <inertial>; airo-models' robotiq_2f_85 is all mimic fingers like this."""
    finger = ('<joint name="{j}" type="revolute"><parent link="palm"/><child link="{c}"/>'
              '<origin xyz="0 {y} 0.05"/><axis xyz="1 0 0"/>{limit}{mimic}</joint>')
    text = ('<robot name="gripper"><link name="palm"/>' + _LINK.format(n="left") + _LINK.format(n="right")
            + finger.format(j="drive_joint", c="left", y="0.02", limit=_LIMIT, mimic="")
            + finger.format(j="follow_joint", c="right", y="-0.02", limit=_LIMIT,
                            mimic='<mimic joint="drive_joint" multiplier="-1"/>'))
    if massless_pad:
        text += ('<link name="pad"/><joint name="pad_joint" type="revolute"><parent link="palm"/>'
                 f'<child link="pad"/><axis xyz="0 0 1"/>{_LIMIT}</joint>')
    path = tmp_path / ("gripper_pad.urdf" if massless_pad else "gripper.urdf")
    path.write_text(text + "</robot>")
    return str(path)


def test_a_gripper_whose_every_joint_the_rules_lock_names_them_and_the_lock(tmp_path, capsys):
    """All movable joints locked by the default rules (mimic fingers): it said "has no movable
    joint (all joints are fixed or locked)" of a file with six revolute joints; the line now
    names each joint's rule and the --lock that runs it (joints moving no mass stay locked)."""
    from ftc_pin.exceptions import EveryJointLocked, NoMovableJoint

    urdf = _gripper_urdf(tmp_path)
    with pytest.raises(EveryJointLocked) as info:
        load_arm(urdf)
    assert isinstance(info.value, NoMovableJoint) and info.value.fix == []
    code, err = _one_line(["dynamics", "--urdf", urdf], capsys)
    assert code == 2 and len(err) == 1, err
    assert ("'gripper' has nothing left to control: the default rules lock all 2 of its movable "
            "joints (follow_joint: mimic joint; drive_joint: drives mimic joints). Pass --lock "
            "none to control them.") in err[0], err
    assert "no movable joint" not in err[0]
    assert load_arm(urdf, lock=["none"]).joint_names == ["drive_joint", "follow_joint"]

    pad = _gripper_urdf(tmp_path, massless_pad=True)
    with pytest.raises(EveryJointLocked, match=r"pad_joint: terminal branch\). Pass --lock pad_joint "
                       r"\(no mass or no range: kept locked\) to control the others\.") as info:
        load_arm(pad)        # the pad is a terminal branch first, but --lock none would refuse it
    assert load_arm(pad, lock=info.value.fix).joint_names == ["drive_joint", "follow_joint"]
    with pytest.raises(EveryJointLocked, match="pad_joint: moves no mass"):
        load_arm(pad, ee="left")      # the chain to the drive finger: mimic, so locked too


def test_an_inertial_without_inertia_is_a_point_mass_said_in_one_line(tmp_path, capsys):
    """<inertial> with a <mass> and no <inertia> (airo-models' schunk_egk40_magneto): urdfdom
    printed "Error: Inertial element must have inertia element ... Could not parse inertial
    element" while Pinocchio kept the mass, and MuJoCo refused the file ("missing element:
    'inertia'"). The intake now says it reads a point mass, and both plants read the same."""
    pytest.importorskip("mujoco")
    from ftc_pin.plant.mujoco_plant import MujocoPlant

    point = '<inertial><origin xyz="{x} 0 0"/><mass value="{m}"/></inertial>'
    text = ('<robot name="points"><link name="base"/>'
            f'<link name="plate">{point.format(x=0, m=1.0)}</link>'     # on the base, as there
            + _LINK.format(n="l1") + f'<link name="l2">{point.format(x=0.5, m=0.5)}</link>'
            '<joint name="weld" type="fixed"><parent link="base"/><child link="plate"/></joint>'
            f'<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
            f'<axis xyz="0 1 0"/>{_LIMIT}</joint>'
            f'<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>'
            f'<origin xyz="1 0 0"/><axis xyz="0 1 0"/>{_LIMIT}</joint></robot>')
    urdf = tmp_path / "points.urdf"
    urdf.write_text(text)
    robot = load_arm(urdf)
    said = [n for n in robot.intake.notices if "<inertial> without <inertia>" in n]
    assert said == ["links plate, l2: <inertial> without <inertia>, read as point masses (no "
                    "rotational inertia, as Pinocchio reads it); give each an <inertia ixx=… "
                    "iyy=… izz=…/>"], robot.intake.notices
    l2 = robot.model.inertias[robot.model.getJointId("j2")]
    assert l2.mass == pytest.approx(0.5) and np.allclose(l2.inertia, 0.0)
    q = np.array([0.3, -0.4])
    gravity = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)
    assert np.allclose(MujocoPlant.from_robot(robot).bias(q, np.zeros(2)), gravity, atol=1e-6)
    code, err = _one_line(["dynamics", "--urdf", urdf], capsys)
    assert code == 0 and not [ln for ln in err if "Error" in ln or "inertia element" in ln], err
