"""Fault campaigns (ftc_pin.campaign): sampling, batching, executors, kills and resume."""

from __future__ import annotations

import csv
import json
import logging
import multiprocessing
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from ftc_pin.campaign import Campaign, CampaignError, read_table
from ftc_pin.campaign.run import plan_chunks, run_campaign
from ftc_pin.campaign.source import RobotSource
from ftc_pin.campaign.spec import CampaignSpec
from ftc_pin.campaign.table import METRIC_COLUMNS
from ftc_pin.cli.app import main
from ftc_pin.exceptions import SimulationDiverged
from ftc_pin.plant.actuators import BiasFault, FloatFault, HardOver, LossOfEffectiveness
from ftc_pin.sim.metrics import run_metrics
from ftc_pin.sim.scenario import paper_scenario
from ftc_pin.sim.simulator import simulate

RUNS = 6


def _campaign(**kw) -> Campaign:
    options = dict(scenario=paper_scenario(duration=1.0, metrics_window=(0.2, 1.0)), runs=RUNS,
                   seed=7, batch_size=2)
    options.update(kw)
    return Campaign.create(RobotSource("paper"), **options)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The campaign run in this process: (campaign, CSV text, rows)."""
    camp = _campaign()
    out = tmp_path_factory.mktemp("reference")
    result = run_campaign(camp, out)
    assert result.complete
    return camp, (out / "runs.csv").read_text(), result.rows


@pytest.fixture(scope="module")
def dask_client():
    import distributed

    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.ERROR)
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def test_a_sample_is_a_pure_function_of_seed_and_id():
    """Sample i's parameters do not depend on the campaign's size or on other samples."""
    small, large = _campaign(runs=3), _campaign(runs=50)
    assert [small.sample(i) for i in range(3)] == [large.sample(i) for i in range(3)]
    assert small.sample(1) != _campaign(seed=8).sample(1)
    spec = large.spec
    for s in (large.sample(i) for i in range(50)):
        assert s.fault_kind in spec.fault_kinds and s.payload_kg in spec.payloads
        assert spec.fault_onset[0] <= s.fault_onset <= spec.fault_onset[1]
        assert spec.fault_magnitude[0] <= s.fault_magnitude <= spec.fault_magnitude[1]
        assert max(abs(e) for e in s.initial_error) <= spec.initial_error


def test_sampled_scenario_applies_the_magnitude_scale():
    """m maps to α = 1 − m (LOE), ±m·scale (bias), m·transient seconds (float, hard-over);
    a share of the float faults is permanent (end = inf)."""
    kinds = ("loss_of_effectiveness", "bias", "float", "hard_over")
    camp = _campaign(runs=40, spec=CampaignSpec(fault_kinds=kinds, bias_scale=10.0))
    robot = camp.robot.load()
    seen = set()
    permanent = 0
    for s in (camp.sample(i) for i in range(40)):
        (fault,) = camp.scenario_for(s, robot).faults
        seen.add(s.fault_kind)
        if isinstance(fault, LossOfEffectiveness):
            assert fault.effectiveness == pytest.approx(1 - s.fault_magnitude)
        elif isinstance(fault, BiasFault):
            assert abs(fault.bias[0]) == pytest.approx(10.0 * s.fault_magnitude)
        elif s.permanent:
            assert isinstance(fault, FloatFault) and fault.end == np.inf
            permanent += 1
        else:
            assert isinstance(fault, (FloatFault, HardOver))
            assert fault.end - fault.onset == pytest.approx(max(s.fault_magnitude * 1.0,
                                                                camp.scenario.dt))
    assert seen == set(kinds)
    assert 0 < permanent < 10     # about a quarter of the ~10 float faults never end


@pytest.mark.slow
def test_batched_rows_are_byte_identical_to_each_sample_run_alone(reference, tmp_path):
    """The table of 8-sample tasks equals, byte for byte, the one of one-sample tasks."""
    _, text, _ = reference
    result = run_campaign(_campaign(batch_size=1), tmp_path)
    assert result.complete and (tmp_path / "runs.csv").read_text() == text


@pytest.mark.parametrize("n, batch, workers", [(40, 8, 2), (40, 5, 2), (7, 8, 4), (1, 3, 2),
                                                (100, 8, 1), (13, 1, 3), (0, 8, 2)])
def test_chunks_cover_every_sample_once_and_shrink_to_one(n, batch, workers):
    """plan_chunks: the chunks, joined, are the ids in order (each once); none is larger than
    batch_size; sizes never grow; the last chunk is a single sample (no worker waits long for
    another's task at the end)."""
    ids = list(range(100, 100 + n))
    chunks = plan_chunks(ids, batch, workers)
    assert [i for c in chunks for i in c] == ids
    sizes = [len(c) for c in chunks]
    assert all(1 <= k <= batch for k in sizes)
    assert sizes == sorted(sizes, reverse=True)
    assert not ids or sizes[-1] == 1


def test_local_pool_gives_the_in_process_table(reference, tmp_path):
    """A campaign on the local pool (2 workers) writes, byte for byte, the in-process table."""
    camp, text, _ = reference
    result = run_campaign(camp, tmp_path, workers=2, plots=False)
    assert result.complete and (tmp_path / "runs.csv").read_text() == text


def test_campaign_rows_are_simulate_run_alone(tmp_path):
    """Each row's indices equal run_metrics(simulate(...)) (diverged: same time)."""
    camp = _campaign(runs=3)
    rows = run_campaign(camp, tmp_path, plots=False).rows
    robot = camp.robot.load()
    for row in rows:
        s = camp.sample(row["sample"])
        scenario = camp.scenario_for(s, robot)
        controller = camp.gains.controller(row["controller"], robot)
        plant = None if s.payload_kg == 0 else camp.robot.plant(s.payload_kg)
        if row["status"] == "diverged":
            with pytest.raises(SimulationDiverged) as info:
                simulate(controller, scenario, plant=plant)
            assert row["diverged_at"] == info.value.time and row["ise"] == np.inf
            continue
        assert row["status"] == "ok"
        m = run_metrics(simulate(controller, scenario, plant=plant), scenario.metrics_window)
        d = m.as_dict()
        # per-joint ESO fidelity (lists) is not a campaign column; every scalar index is
        assert set(d) - set(METRIC_COLUMNS) == {"window", "eso_fidelity", "eso_position_fidelity",
                                                "fidelity_settle"}
        for key in METRIC_COLUMNS:
            assert row[key] == d[key], key


def test_failed_runs_carry_honest_markers(reference):
    """Diverged rows have inf error indices and a time; no row holds NaN; ok rows are finite."""
    camp, _, rows = reference
    assert len(rows) == RUNS * len(camp.controllers)
    assert {r["status"] for r in rows} <= {"ok", "diverged", "error"}
    for r in rows:
        numbers = [v for k, v in r.items() if isinstance(v, float)]
        assert not any(np.isnan(numbers))
        if r["status"] == "ok":
            assert np.isfinite(r["ise"]) and r["diverged_at"] is None and not r["diverged"]
        else:
            assert r["ise"] == np.inf and r["error"]
            assert r["diverged"] == (r["status"] == "diverged")


@pytest.mark.slow
def test_dask_local_cluster_gives_the_local_table(reference, dask_client, tmp_path):
    """A campaign on a distributed.LocalCluster (2 worker processes) writes the local table."""
    camp, text, _ = reference
    result = run_campaign(camp, tmp_path, client=dask_client)
    assert result.complete and (tmp_path / "runs.csv").read_text() == text


@pytest.mark.slow
def test_killing_a_dask_worker_mid_campaign_loses_no_rows(reference, dask_client, tmp_path):
    """SIGKILL of a Dask worker after the first task: the campaign completes with the same table."""
    camp, text, _ = reference
    killed, after = [], []

    def kill_one(rows):
        if killed:
            after.append(rows[0]["sample"])
        else:
            address, pid = sorted(dask_client.run(os.getpid).items())[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    result = run_campaign(_campaign(batch_size=1), tmp_path, client=dask_client,
                          on_chunk=kill_one)
    assert killed and len(after) == RUNS - 1      # the kill came before the other tasks ended
    assert result.complete
    assert (tmp_path / "runs.csv").read_text() == text


@pytest.mark.slow
def test_killed_pool_worker_reports_unfinished_ids_then_resume_completes(reference, tmp_path):
    """Local pool, worker killed, no retry: rows kept, unfinished ids listed; a rerun resumes."""
    _, text, ref_rows = reference
    camp1 = _campaign(batch_size=1)
    # The kill lands after the first finished chunk; on a loaded machine the pool can finish every
    # chunk before this process gets to it (nothing left to lose): then try again in a new folder.
    for attempt in range(5):
        folder = tmp_path / f"attempt{attempt}"
        before = {p.pid for p in multiprocessing.active_children()}
        killed: list = []

        def kill_one(rows, before=before, killed=killed):
            if not killed:
                worker = next(p for p in multiprocessing.active_children() if p.pid not in before)
                os.kill(worker.pid, signal.SIGKILL)
                killed.append(worker.pid)

        first = run_campaign(camp1, folder, workers=2, retries=0, on_chunk=kill_one, plots=False)
        assert killed
        if not first.complete:
            break
    assert not first.complete and first.unfinished
    tmp_path = folder
    saved = read_table(tmp_path / "runs.csv", camp1.columns())
    assert saved == [r for r in ref_rows if r["sample"] not in first.unfinished]
    second = run_campaign(camp1, tmp_path)
    assert second.complete and second.new_runs == len(first.unfinished) * 3
    assert (tmp_path / "runs.csv").read_text() == text


def test_extending_a_campaign_with_more_samples_gives_the_larger_table(reference, tmp_path):
    """3 samples, then the same campaign with 6 into the same DIR: the 6-sample table."""
    _, text, _ = reference
    assert run_campaign(_campaign(runs=3), tmp_path, plots=False).complete
    assert run_campaign(_campaign(), tmp_path, plots=False).new_runs == 9
    assert (tmp_path / "runs.csv").read_text() == text


def test_a_folder_of_another_campaign_is_refused(reference, tmp_path):
    """Resuming into DIR with a different campaign (here: another seed) raises CampaignError."""
    run_campaign(_campaign(runs=1), tmp_path, plots=False)
    with pytest.raises(CampaignError, match="another campaign"):
        run_campaign(_campaign(runs=1, seed=99), tmp_path)


@pytest.mark.slow
def test_cli_campaign_writes_the_table_and_resumes(tmp_path, capsys):
    """`ftc-pin campaign --paper --runs 2`: 6 rows, plots, summary; a rerun adds no run."""
    argv = ["campaign", "--paper", "--runs", "2", "--duration", "0.5", "--seed", "3",
            "--out", str(tmp_path), "--quiet", "--controllers", "bc", "ftbceso", "bceso"]
    assert main(argv) == 0
    with (tmp_path / "runs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6 and [r["controller"] for r in rows[:3]] == ["bc", "ftbceso", "bceso"]
    for name in ("summary.json", "campaign.json", "ise_by_controller.png",
                 "violation_rate_vs_magnitude.png"):
        assert (tmp_path / name).is_file()
    assert main(argv) == 0
    assert "0 runs in" in capsys.readouterr().out


PLANT_PROBE = """
import json, sys

import numpy as np

mass, mode = float(sys.argv[1]), sys.argv[2]
if mode == "no-yourdfpy":
    sys.modules["yourdfpy"] = None          # import yourdfpy -> ImportError
from ftc_pin.campaign.source import RobotSource

plant = RobotSource("paper").plant(mass)
q, v = np.array([0.3, -0.7]), np.array([0.5, 1.1])
print(json.dumps({"M": plant.mass_matrix(q).tolist(), "C": plant.coriolis_matrix(q, v).tolist(),
                  "g": plant.gravity(q).tolist(), "mass": plant.total_mass,
                  "yourdfpy": sys.modules.get("yourdfpy") is not None}))
"""


def test_a_payload_plant_needs_no_urdf_editor_and_writes_no_file(tmp_path):
    """A campaign worker where yourdfpy cannot even be imported, with an empty cache folder,
    builds the same payload plant as this process (M, C, g bit for bit, as JSON's shortest repr
    of each float) and leaves the cache folder empty: the payload is added in memory."""
    import json
    import os
    import subprocess
    import sys

    script = tmp_path / "plant_probe.py"
    script.write_text(PLANT_PROBE)
    cache = tmp_path / "cache"
    cache.mkdir()
    env = {**os.environ, "FTC_PIN_CACHE_DIR": str(cache),
           "PYTHONPATH": str(Path(__file__).resolve().parents[1])}

    def plant(mode):
        proc = subprocess.run([sys.executable, str(script), "1.25", mode], capture_output=True,
                              text=True, timeout=120, env=env)
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout.strip().splitlines()[-1])

    first, second = plant("normal"), plant("no-yourdfpy")
    assert not second.pop("yourdfpy")
    first.pop("yourdfpy")
    assert first == second
    assert first["mass"] == pytest.approx(RobotSource("paper").load().total_mass + 1.25)
    assert [p.name for p in cache.rglob("*") if p.suffix == ".urdf"] == []


def test_a_fault_free_campaign_writes_its_figures(tmp_path):
    """--fault-kinds none (the false-alarm campaigns of issue 26): every figure is written —
    the envelope says there is nothing to draw — and the summary counts the false alarms."""
    camp = _campaign(runs=2, spec=CampaignSpec(fault_kinds=("none",)), controllers=("bc",))
    result = run_campaign(camp, tmp_path)
    assert result.complete
    assert (tmp_path / "envelope.png").stat().st_size > 0
    assert all(r["fault_kind"] == "none" and r["diag_false_alarms"] == 0 for r in result.rows)


def test_a_campaign_without_the_diagnoser(tmp_path):
    """diagnose=False (--no-diagnosis): the same runs bit for bit (the diagnoser only observes),
    empty diag_* columns, and a campaign of its own (another fingerprint)."""
    with_it = _campaign(runs=2, controllers=("ftbceso",))
    without = _campaign(runs=2, controllers=("ftbceso",), diagnose=False)
    assert with_it.fingerprint() != without.fingerprint()
    a, b = with_it.run_samples([0, 1]), without.run_samples([0, 1])
    for ra, rb in zip(a, b):
        assert ra["ise"] == rb["ise"] and ra["max_abs_error"] == rb["max_abs_error"]
        assert rb["diag_detected"] is False and rb["diag_kind"] == ""
    with pytest.raises(Exception, match="not both"):
        _campaign(runs=2, accommodate=True, diagnose=False)


def test_a_sampled_transient_fault_lasts_at_least_one_control_period():
    """Magnitude 0 gives a lock, float or hard-over of m·transient = 0 s: the sampler makes it
    one dt long, so that it acts at one control sample (before, no fault was added at all)."""
    spec = CampaignSpec(fault_kinds=("lock_in_place", "float", "hard_over"),
                        fault_magnitude=(0.0, 0.0), permanent_share=0.0)
    camp = _campaign(runs=4, spec=spec)
    robot = camp.robot.load()
    dt = camp.scenario.dt
    for s in (camp.sample(i) for i in range(4)):
        assert s.fault_end == pytest.approx(s.fault_onset + dt, abs=1e-15)
        (fault,) = camp.scenario_for(s, robot).faults
        assert fault.active(camp.scenario.times()).sum() == 1


FILE_FAULT = '[[faults]]\nkind = "bias"\nonset = 0.05\nbias = 30.0\n'


def _file_fault_campaign(tmp_path, name, toml_text):
    toml = tmp_path / f"{name}.toml"
    toml.write_text(toml_text)
    out = tmp_path / name
    argv = ["campaign", "--paper", "--runs", "2", "--duration", "0.3", "--seed", "3",
            "--scenario", str(toml), "--fault-kinds", "none", "--controllers", "bc",
            "--no-plots", "--no-diagnosis", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    rows = read_table(out / "runs.csv")
    return rows, json.loads((out / "campaign.json").read_text())["campaign"]


def test_a_scenario_files_faults_act_in_every_campaign_run(tmp_path, capsys):
    """`campaign --scenario FILE` with [[faults]]: the file's 30 N·m bias acts in every run
    besides the sampled fault (here none), and campaign.json lists it as a fixed fault; a file
    without [[faults]] leaves each run its sampled fault only, and campaign.json no fault."""
    with_fault, described = _file_fault_campaign(tmp_path, "with", FILE_FAULT)
    printed = capsys.readouterr().out
    without, described_none = _file_fault_campaign(tmp_path, "without", "duration = 0.3\n")
    assert [r["status"] for r in with_fault + without] == ["ok"] * 4
    for a, b in zip(with_fault, without):
        assert a["sample"] == b["sample"] and a["fault_kind"] == b["fault_kind"] == "none"
        assert a["ise"] > 1.5 * b["ise"], (a["ise"], b["ise"])      # the bias acted
    assert "every run also carries the 1 fault(s)" in printed and "bias on every joint" in printed
    assert described["spec"]["keep_base_faults"] is True
    assert len(described["fixed_faults"]) == 1 and "BiasFault" in described["fixed_faults"][0]
    assert "BiasFault" in described["scenario"]["repr"]
    # the paper's own faults (52)-(53) are dropped and so not described as acting
    assert described_none["fixed_faults"] == []
    assert "Fault(" not in described_none["scenario"]["repr"]


def test_tune_controllers_keeps_a_scenario_files_faults(tmp_path, monkeypatch):
    """`tune --controllers … --scenario FILE` with [[faults]] samples on top of the file's faults."""
    import ftc_pin.studies.tuned_league as tuned_league

    seen = {}

    def stop(source, scenario, gains, settings, **kw):
        seen.update(kw, faults=scenario.faults)
        raise SystemExit(0)

    monkeypatch.setattr(tuned_league, "tune_against_tuned", stop)
    toml = tmp_path / "f.toml"
    toml.write_text(FILE_FAULT)
    with pytest.raises(SystemExit):
        main(["tune", "--paper", "--duration", "0.3", "--controllers", "bc", "ftbceso",
              "--scenario", str(toml), "--out", str(tmp_path / "t"), "--quiet"])
    spec = seen["campaign_spec"]
    assert spec is not None and spec.keep_base_faults and len(seen["faults"]) == 1
    camp = Campaign.create(RobotSource("paper"), scenario=paper_scenario(
        duration=0.3, metrics_window=(0.1, 0.3), faults=seen["faults"]), spec=spec, runs=2)
    robot = camp.robot.load()
    assert seen["faults"][0] in camp.scenario_for(camp.sample(0), robot).faults
