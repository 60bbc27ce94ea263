"""A run as a ROS 2 bag (issue 36, item 3): ftc_pin.sim.bag and `ftc-pin simulate --bag`.

Every bag is read back by an independent reader (mcap + mcap_ros2, not rosbags) and by
rosbags' AnyReader, and compared to the result's arrays bit for bit (docs/design.md §13)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import ftc_pin
from ftc_pin._outputs import MANIFEST, OutputFolder, atomic_write_tree
from ftc_pin.cli import main
from ftc_pin.control.recovery import Recovery
from ftc_pin.exceptions import OutputPathError
from ftc_pin.plant.actuators import BiasFault, Saturation
from ftc_pin.presets.paper import PAPER_GAINS
from ftc_pin.provenance import record_for
from ftc_pin.sim.bag import (
    DESIRED_JOINT_STATES,
    DIAGNOSTICS,
    EFFORT_COMMANDS,
    ERROR,
    JOINT_STATES,
    run_events,
    stamps_ns,
    write_bag,
)
from ftc_pin.sim.diagnosis import DiagnosisSettings
from ftc_pin.sim.scenario import paper_scenario
from ftc_pin.sim.simulator import simulate

TYPES = {JOINT_STATES: "sensor_msgs/msg/JointState",
         DESIRED_JOINT_STATES: "sensor_msgs/msg/JointState",
         EFFORT_COMMANDS: "std_msgs/msg/Float64MultiArray",
         DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray"}


@pytest.fixture(scope="module")
def plain_run(two_link_urdf_model):
    """0.3 s of FTBCESO on the 2-link URDF arm: no event."""
    return simulate(PAPER_GAINS.controller("ftbceso", two_link_urdf_model),
                    paper_scenario(duration=0.3))


@pytest.fixture(scope="module")
def fault_run(two_link_urdf_model):
    """A bias fault on joint2 from 0.3 s to 0.45 s, the diagnoser settled from 0.1 s."""
    sc = dataclasses.replace(paper_scenario(duration=0.6),
                             faults=(BiasFault(onset=0.3, end=0.45, joints=("joint2",), bias=-20.0),))
    return simulate(PAPER_GAINS.controller("ftbceso", two_link_urdf_model, recovery=Recovery()), sc,
                    on_divergence="record", diagnosis=DiagnosisSettings(settle=0.1))


def _mcap_messages(bag: Path) -> list[tuple[str, str, int, object]]:
    """(topic, schema name, log time [ns], decoded message) by mcap + mcap_ros2 (not rosbags)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (mcap_file,) = bag.glob("*.mcap")
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(channel.topic, schema.name, message.log_time, decoded)
                for schema, channel, message, decoded in reader.iter_decoded_messages()]


def _rosbags_messages(bag: Path) -> list[tuple[str, str, int, object]]:
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        return [(c.topic, c.msgtype, ns, reader.deserialize(raw, c.msgtype))
                for c, ns, raw in reader.messages()]


def _by_topic(messages) -> dict[str, list]:
    out: dict[str, list] = {}
    for topic, kind, ns, msg in messages:
        assert kind == TYPES[topic], (topic, kind)
        out.setdefault(topic, []).append((ns, msg))
    for rows in out.values():
        rows.sort(key=lambda r: r[0])
    return out


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _same(values, expected) -> None:
    """Bit for bit: the float64 numbers read back are the result's."""
    got = np.asarray(list(values), dtype=np.float64)
    assert got.shape == expected.shape
    assert got.tobytes() == np.ascontiguousarray(expected, dtype=np.float64).tobytes()


def _check_samples(topics: dict, result) -> None:
    stamps = [round(float(t) * 1e9) for t in result.t]
    assert stamps_ns(result.t).tolist() == stamps
    a = result.arrays
    for topic in (JOINT_STATES, DESIRED_JOINT_STATES, EFFORT_COMMANDS):
        assert [ns for ns, _ in topics[topic]] == stamps, topic
    for k, (ns, msg) in enumerate(topics[JOINT_STATES]):
        assert _stamp(msg) == ns and list(msg.name) == list(result.joint_names)
        _same(msg.position, a["position"][k])
        _same(msg.velocity, a["v"][k])
        _same(msg.effort, a["tau"][k])
    for k, (ns, msg) in enumerate(topics[DESIRED_JOINT_STATES]):
        assert _stamp(msg) == ns and list(msg.name) == list(result.joint_names)
        _same(msg.position, a["position_ref"][k])
        _same(msg.velocity, a["v_ref"][k])
        assert len(msg.effort) == 0
    for k, (_, msg) in enumerate(topics[EFFORT_COMMANDS]):
        _same(msg.data, a["u"][k])
        assert [(d.label, d.size) for d in msg.layout.dim] == [("joints", result.nv)]


@pytest.mark.compat
@pytest.mark.parametrize("reader", [_mcap_messages, _rosbags_messages], ids=["mcap", "rosbags"])
def test_every_sample_reads_back_bit_for_bit(plain_run, two_link_urdf_model, tmp_path, reader):
    """Three topics, one message per sample at round(t·1e9) ns, the result's float64 numbers;
    no /diagnostics for a run without events; metadata.yaml names the run."""
    bag = write_bag(plain_run, tmp_path / "run_bag", model=two_link_urdf_model)
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_bag.mcap"]
    topics = _by_topic(reader(bag))
    assert sorted(topics) == sorted([JOINT_STATES, DESIRED_JOINT_STATES, EFFORT_COMMANDS])
    _check_samples(topics, plain_run)
    meta = (bag / "metadata.yaml").read_text()
    assert "ftc_pin_controller: ftbceso" in meta and "storage_identifier: mcap" in meta
    assert "ftc_pin_joint_units" in meta


@pytest.mark.compat
@pytest.mark.parametrize("reader", [_mcap_messages, _rosbags_messages], ids=["mcap", "rosbags"])
def test_diagnoses_are_diagnostic_arrays_at_their_times(fault_run, tmp_path, reader):
    """The diagnoser's events (detected WARN, diagnosed ERROR, cleared OK, α̂ among the values)
    are DiagnosticStatus entries at the events' sample times, one array per time."""
    assert fault_run.diagnoses, "the fixture's fault must be diagnosed"
    events = run_events(fault_run)
    bag = write_bag(fault_run, tmp_path / "fault_bag")
    topics = _by_topic(reader(bag))
    _check_samples(topics, fault_run)
    got = [(ns, _stamp(msg), s.level, s.name, s.message, s.hardware_id,
            tuple((kv.key, kv.value) for kv in s.values))
           for ns, msg in topics[DIAGNOSTICS] for s in msg.status]
    want = [(round(e.t * 1e9), round(e.t * 1e9), e.level, e.name, e.message, e.source, e.values)
            for e in events]
    assert got == want
    sample_stamps = set(stamps_ns(fault_run.t).tolist())
    assert all(ns in sample_stamps for ns, *_ in got)
    first = fault_run.diagnoses[0]
    detected = [g for g in got if ("event", "fault_detected") in g[6]]
    assert detected[0][0] == round(first["t"] * 1e9) and detected[0][3] == first["joint"] == "joint2"
    diagnosed = [g for g in got if ("event", "fault_diagnosed") in g[6]]
    assert diagnosed and diagnosed[0][2] == ERROR
    values = dict(diagnosed[0][6])
    assert float(values["alpha_hat_final"]) == first["effectiveness"]
    assert values["kind"] == first["kind"]


FIXTURES = Path(__file__).parent / "fixtures" / "urdf"


def _default_run(urdf: str, duration: float = 0.1, effort_limit: float | None = None):
    from ftc_pin.presets.arms import default_gains, default_scenario

    robot = ftc_pin.RobotModel.from_urdf(FIXTURES / urdf, load_visuals=False)
    sc = default_scenario(robot, duration=duration, effort_limit=effort_limit)
    return robot, simulate(default_gains(robot, sc).controller("ftbceso", robot), sc)


def test_a_continuous_joint_is_written_as_its_angle(tmp_path):
    """nq ≠ nv: the continuous joint's (cos θ, sin θ) pair of q is θ = atan2(sin θ, cos θ) in the
    bag (the result's ``position``), one entry per joint."""
    import math

    robot, result = _default_run("unaligned_continuous.urdf")
    assert (robot.nq, robot.nv) == (4, 3)
    topics = _by_topic(_mcap_messages(write_bag(result, tmp_path / "c_bag", model=robot)))
    _check_samples(topics, result)
    theta = np.array([msg.position[0] for _, msg in topics[JOINT_STATES]])
    atan2 = np.array([math.atan2(s, c) for c, s in result.q[:, :2]])
    np.testing.assert_allclose(theta, atan2, rtol=0, atol=1e-12)     # Pinocchio's difference
    assert np.abs(np.diff(theta)).max() > 0 and len(topics[JOINT_STATES][0][1].position) == 3


def test_a_prismatic_joint_is_labelled_in_metres(tmp_path):
    """JointState carries no units: a prismatic joint's entries are m, m/s and N, and the bag's
    custom_data says so per joint."""
    from ruamel.yaml import YAML  # rosbags' own dependency

    robot, result = _default_run("prismatic_lift.urdf", duration=0.05, effort_limit=50.0)
    bag = write_bag(result, tmp_path / "p_bag", model=robot)
    _check_samples(_by_topic(_mcap_messages(bag)), result)
    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    units = json.loads(meta["custom_data"]["ftc_pin_joint_units"])
    assert [u["position"] for u in units] == [u.position for u in robot.joint_units]
    assert "m" in [u["position"] for u in units]


def test_a_diverged_run_writes_its_samples_and_the_divergence(two_link_urdf_model, tmp_path):
    """A run that diverges (huge gains, a 50 ms step) is a result: its bag holds every sample
    it has and the divergence as an ERROR status at the divergence time."""
    gains = dataclasses.replace(PAPER_GAINS, k20=5e4, eso_bandwidth=500.0)
    sc = paper_scenario(duration=4.0, dt=0.05, saturation=Saturation(1e9))
    result = simulate(gains.controller("bceso", two_link_urdf_model), sc, on_divergence="record")
    assert result.divergence is not None and len(result.t) >= 1
    topics = _by_topic(_mcap_messages(write_bag(result, tmp_path / "d_bag")))
    _check_samples(topics, result)
    last = topics[DIAGNOSTICS][-1][1].status[-1]
    assert last.level == ERROR and last.name == result.divergence.joint
    assert topics[DIAGNOSTICS][-1][0] == round(result.divergence.t * 1e9)


def test_folder_rule_for_a_bag(plain_run, tmp_path):
    """A bag is a folder: ftc_pin replaces its own (every file in it unchanged), never a user's
    file in it, an empty folder, a plain file or a link at its name."""
    out = tmp_path / "o"
    write_bag(plain_run, out / "a_bag")
    manifest = json.loads((out / MANIFEST).read_text())["files"]
    assert sorted(manifest) == ["a_bag/a_bag.mcap", "a_bag/metadata.yaml"]
    write_bag(plain_run, out / "a_bag")                 # its own: replaced
    (out / "a_bag" / "notes.txt").write_text("mine")
    with pytest.raises(OutputPathError, match="notes.txt"):
        write_bag(plain_run, out / "a_bag")
    assert (out / "a_bag" / "notes.txt").read_text() == "mine"
    (out / "empty_bag").mkdir()
    (out / "file_bag").write_text("mine")
    (out / "link_bag").symlink_to(tmp_path)
    for name in ("empty_bag", "file_bag", "link_bag"):
        with pytest.raises(OutputPathError):
            write_bag(plain_run, out / name)
    assert (out / "file_bag").read_text() == "mine" and not any((out / "empty_bag").iterdir())
    assert (out / "link_bag").is_symlink()
    (out / "a_bag" / "notes.txt").unlink()                 # a_bag is ftc_pin's again
    with OutputFolder(out, command="simulate", folders=("x_bag", "a_bag"), force=True):
        with pytest.raises(ftc_pin.exceptions.WriteFailed, match="nothing was written") as info:
            atomic_write_tree(out / "x_bag", lambda tmp: tmp.mkdir())      # no file: refused
        assert str(info.value).count("cannot write") == 1

        def full_disk(tmp):
            tmp.mkdir()
            (tmp / "half.mcap").write_bytes(b"x")
            raise OSError(28, "No space left on device")

        before = (out / "a_bag" / "a_bag.mcap").read_bytes()
        with pytest.raises(ftc_pin.exceptions.WriteFailed, match="No space"):
            atomic_write_tree(out / "a_bag", full_disk)               # the earlier bag stays
        assert (out / "a_bag" / "a_bag.mcap").read_bytes() == before
    assert not (out / "x_bag").exists() and not [p for p in out.iterdir() if ".ftc_pin-tmp" in p.name]


def _simulate(out, *extra, capsys):
    rc = main(["simulate", "--urdf", str(ftc_pin.two_link_urdf()), "--duration", "0.2",
               "--controller", "bc,ftbceso", "--out", str(out), "-q", "--bag", *extra])
    captured = capsys.readouterr()
    return rc, captured.out, [ln for ln in captured.err.splitlines() if ln.strip()]


@pytest.mark.slow
def test_simulate_bag_writes_one_bag_per_controller(tmp_path, capsys):
    """`simulate --bag` exit 0: bc_bag/ and ftbceso_bag/ beside the .npz files, in the manifest
    and provenance.json, equal to the .npz results; a second run without --force is refused in
    one line (exit 2); --force replaces them."""
    out = tmp_path / "run"
    rc, text, err = _simulate(out, capsys=capsys)
    assert rc == 0, err
    files = ["bc_bag/bc_bag.mcap", "bc_bag/metadata.yaml",
             "ftbceso_bag/ftbceso_bag.mcap", "ftbceso_bag/metadata.yaml"]
    manifest = json.loads((out / MANIFEST).read_text())["files"]
    assert all(manifest[f]["command"] == "simulate" for f in files)
    assert all(record_for(out / f) is not None for f in files)      # one record for the run
    assert "ftbceso_bag/" in text
    for kind in ("bc", "ftbceso"):
        result = ftc_pin.SimResult.from_npz(out / f"{kind}.npz")
        _check_samples(_by_topic(_mcap_messages(out / f"{kind}_bag")), result)
    before = (out / "bc_bag" / "bc_bag.mcap").read_bytes()
    rc, _, err = _simulate(out, capsys=capsys)
    assert rc == 2 and len(err) == 1 and "--force" in err[0]
    assert (out / "bc_bag" / "bc_bag.mcap").read_bytes() == before
    rc, _, err = _simulate(out, "--force", capsys=capsys)
    assert rc == 0, err
    _check_samples(_by_topic(_mcap_messages(out / "bc_bag")),
                   ftc_pin.SimResult.from_npz(out / "bc.npz"))


@pytest.mark.parametrize("force", [False, True], ids=["plain", "force"])
def test_simulate_never_touches_a_foreign_bag_folder(tmp_path, capsys, force):
    """A user's folder at bc_bag (a bag of their own) is refused in one line before any run,
    --force or not, and left as it was."""
    out = tmp_path / "run"
    (out / "bc_bag").mkdir(parents=True)
    (out / "bc_bag" / "metadata.yaml").write_text("theirs")
    rc, text, err = _simulate(out, *(["--force"] if force else []), capsys=capsys)
    assert rc == 2 and len(err) == 1 and ("bc_bag" in err[0] or "--force" in err[0]), err
    assert sorted(p.name for p in out.iterdir()) == ["bc_bag"]
    assert (out / "bc_bag" / "metadata.yaml").read_text() == "theirs"
    assert sorted(p.name for p in (out / "bc_bag").iterdir()) == ["metadata.yaml"]


def test_campaign_bag_runs_writes_the_chosen_samples(tmp_path, capsys, monkeypatch):
    """`campaign --bag-runs 1`: sample 1's run of each controller as sample1_<controller>_bag/,
    the campaign's own (manifest, provenance), bit for bit the sample simulated again; an id
    outside --runs is refused in one line before any run."""
    import csv

    import ftc_pin.cli.campaign as cli_campaign

    seen = {}
    original = cli_campaign.write_sample_bags

    def spy(campaign, *rest):
        seen["campaign"] = campaign
        return original(campaign, *rest)

    monkeypatch.setattr(cli_campaign, "write_sample_bags", spy)
    out = tmp_path / "c"
    argv = ["campaign", "--paper", "--runs", "2", "--duration", "0.3", "--seed", "3", "--quiet",
            "--no-plots", "--controllers", "bc,ftbceso", "--out", str(out), "--bag-runs", "1"]
    assert main(argv) == 0
    capsys.readouterr()
    manifest = json.loads((out / MANIFEST).read_text())["files"]
    names = ["sample1_bc_bag", "sample1_ftbceso_bag"]
    assert sorted(p.name for p in out.glob("*_bag")) == names
    files = sorted(f"{n}/{f.name}" for n in names for f in (out / n).iterdir())
    assert all(manifest[f]["command"] == "campaign" for f in files)
    records = json.loads((out / "provenance.json").read_text())["records"]
    assert [sorted(r["files"]) for r in records if "bag_runs" in r["settings"]] == [files]
    results = seen["campaign"].sample_results(1)
    with (out / "runs.csv").open() as fh:
        rows = {r["controller"]: r for r in csv.DictReader(fh) if r["sample"] == "1"}
    for kind, result in results.items():
        _check_samples(_by_topic(_mcap_messages(out / f"sample1_{kind}_bag")), result)
        assert rows[kind]["status"] == ("ok" if result.divergence is None else "diverged")
    rc = main([*argv[:-1], "2"])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2 and len(err) == 1 and "--bag-runs 2" in err[0]


def test_import_ftc_pin_does_not_load_rosbags():
    """rosbags is imported only when a bag is written (ftc_pin.sim.bag and the CLI import it lazily)."""
    import subprocess
    import sys

    code = ("import sys, ftc_pin, ftc_pin.sim.bag, ftc_pin.cli.simulate, ftc_pin.cli.campaign; "
            "print(any(m.split('.')[0] in ('rosbags', 'mcap') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("run", ["plain_run", "fault_run"])
def test_batched_serialization_is_rosbags_own_for_every_message(run, request, monkeypatch):
    """The messages serialized at once (a template, its floats and stamps replaced) are, byte for
    byte, what rosbags' serializer gives for each message; a big-endian machine falls back to
    rosbags message by message."""
    import sys

    from rosbags.typesys import Stores, get_typestore

    from ftc_pin.sim.bag import _serialized_rows

    result = request.getfixturevalue(run)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    js_t = "sensor_msgs/msg/JointState"
    js, header, time_ = (ts.types[k] for k in (js_t, "std_msgs/msg/Header",
                                               "builtin_interfaces/msg/Time"))
    names = list(result.joint_names)

    def make(ns, rows):
        return js(header=header(stamp=time_(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                  name=names, position=rows[0], velocity=rows[1], effort=rows[2])

    def serialize(msg):
        return ts.serialize_cdr(msg, js_t)

    cols = [np.ascontiguousarray(result.arrays[k]) for k in ("position", "v", "tau")]
    ns = stamps_ns(result.t)
    fast = _serialized_rows(serialize, make, cols, ns, True)
    assert [bytes(b) for b in fast] == [bytes(serialize(make(int(ns[k]), [c[k] for c in cols])))
                                        for k in range(len(ns))]
    monkeypatch.setattr(sys, "byteorder", "big")             # the fallback: one by one
    assert [bytes(b) for b in _serialized_rows(serialize, make, cols, ns, True)] == \
        [bytes(b) for b in fast]
