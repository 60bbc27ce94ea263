"""A controller from a file, a module or an installed plugin package, without editing ftc_pin."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from ftc_pin import PAPER_GAINS, paper_scenario, simulate
from ftc_pin.campaign import Campaign, read_table
from ftc_pin.campaign.run import run_campaign
from ftc_pin.campaign.source import RobotSource
from ftc_pin.control.registry import controller_entry, parse_controller, parse_controllers
from ftc_pin.control.sources import ControllerSourceError

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "plugin_package"

#: a plain-Python PD + gravity law in a file of the user's (no numba), registered as NAME
LAW = textwrap.dedent('''
    from typing import NamedTuple
    import numpy as np
    from ftc_pin import Controller, ObserverGains, register_controller, register_kernel

    class {cls}(NamedTuple):
        kp: np.ndarray

    def law(x, p, memory, out):
        out[0] = x.G - p.kp * x.e - 40.0 * (x.v - x.v_ref)
        out[1] = x.e

    def build(model, gains, recovery):
        return Controller(model, name="{name}", params={cls}(np.full(model.nv, 400.0)),
                          funnel=gains.funnel, observer_gains=ObserverGains(gains.eso_bandwidth),
                          recovery=recovery)

    register_kernel({cls}, law)
    register_controller("{name}", build, summary="PD + gravity from a file", reference="test")
''')


@pytest.fixture(scope="module")
def plugin_site(tmp_path_factory) -> Path:
    """The example plugin package, installed by pip into a folder of its own (once per module)."""
    target = tmp_path_factory.mktemp("site")
    install = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                              "--no-build-isolation", "--target", str(target), str(PLUGIN)],
                             capture_output=True, text=True)
    assert install.returncode == 0, install.stderr
    return target


def _law_file(folder: Path, name: str) -> Path:
    path = folder / f"{name}_law.py"
    path.write_text(LAW.format(name=name, cls=name.title().replace("_", "") + "Params"))
    return path


def test_a_file_law_is_named_by_path_and_runs_as_plain_python(tmp_path, two_link_urdf_model):
    path = _law_file(tmp_path, "file_pd")
    assert parse_controller(f"{path}:file_pd") == "file_pd"
    assert parse_controller(f"{path}:FILE_PD") == "file_pd"           # loaded once, same entry
    entry = controller_entry("file_pd")
    assert entry.module == f"file:{path.resolve()}" and entry.origin == f"file {path.resolve()}"
    controller = PAPER_GAINS.controller("file_pd", two_link_urdf_model)
    scenario = paper_scenario(duration=0.2)
    auto = simulate(controller, scenario)              # "auto": a plain-Python law, Python engine
    python = simulate(controller, scenario, engine="python")
    assert np.array_equal(auto.q, python.q)
    k = 50                                             # the law's own command, independently
    expected = (two_link_urdf_model.gravity(auto.q[k]) - 400.0 * auto.e[k]
                - 40.0 * (auto.v[k] - auto.v_ref[k]))
    np.testing.assert_allclose(auto.u[k], np.clip(expected, -100, 100), rtol=0, atol=1e-9)


def test_a_module_law_is_named_by_its_dotted_name(tmp_path, monkeypatch):
    package = tmp_path / "my_laws"
    package.mkdir()
    (package / "__init__.py").write_text("")
    _law_file(package, "module_pd").rename(package / "pd.py")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert parse_controllers("my_laws.pd:module_pd, ftbceso") == ("module_pd", "ftbceso")
    assert controller_entry("module_pd").module == "my_laws.pd"


@pytest.mark.parametrize("spec, match", [
    ("{tmp}/missing.py:x", r"missing.py does not exist"),
    ("{tmp}/notes.txt:x", r"is not a .py file"),
    ("{tmp}/raises.py:x", r"importing controller file .*raises.py failed: ZeroDivisionError"),
    ("{tmp}/other_law.py:wrong", r"registers no controller 'wrong' \(it registers: other\)"),
    ("{tmp}/clash.py:ctc", r"controller 'ctc' is registered already"),
    ("no_such_pkg_xyz.laws:x", r"no module named 'no_such_pkg_xyz'"),
    (":x", r"FILE.py:NAME"),
])
def test_a_bad_source_is_refused_in_one_line(tmp_path, spec, match):
    (tmp_path / "notes.txt").write_text("x")
    (tmp_path / "raises.py").write_text("1 / 0\n")
    _law_file(tmp_path, "other").rename(tmp_path / "other_law.py")
    (tmp_path / "clash.py").write_text(LAW.format(name="ctc", cls="ClashParams"))
    with pytest.raises(ControllerSourceError if "ctc" not in spec else ValueError,
                       match=match) as info:
        parse_controller(spec.format(tmp=tmp_path))
    assert "\n" not in str(info.value)
    assert controller_entry("ctc").origin == "built-in"          # the built-in stays whole


def test_the_cli_runs_a_file_law_and_refuses_a_bad_one_with_exit_2(tmp_path):
    path = _law_file(tmp_path, "cli_pd")
    out = tmp_path / "run"
    ok = subprocess.run([sys.executable, "-m", "ftc_pin", "simulate", "--paper", "--controller",
                         f"{path}:cli_pd", "--duration", "0.2", "--out", str(out)],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert "cli_pd" in json.dumps(metrics)
    bad = subprocess.run([sys.executable, "-m", "ftc_pin", "simulate", "--paper", "--controller",
                          f"{tmp_path}/nope.py:cli_pd", "--duration", "0.2"],
                         capture_output=True, text=True)
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1 and "nope.py does not exist" in bad.stderr


def test_a_file_law_runs_in_a_campaign_on_a_process_pool(tmp_path):
    path = _law_file(tmp_path, "pool_pd")
    name = parse_controller(f"{path}:pool_pd")
    camp = Campaign.create(RobotSource("paper"), controllers=(name,), runs=2, seed=3,
                           batch_size=1,
                           scenario=paper_scenario(duration=0.5, metrics_window=(0.1, 0.5)))
    assert f"file:{path.resolve()}" in camp.law_modules
    result = run_campaign(camp, tmp_path / "camp", workers=2, plots=False)
    rows = read_table(result.table)
    assert len(rows) == 2 and all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]


@pytest.mark.slow
def test_a_pip_installed_plugin_is_listed_and_runs(tmp_path, plugin_site):
    """The example plugin package, installed by pip into a folder of its own, is found through
    its entry point by a fresh interpreter: listed, and run in a campaign on a process pool."""
    target = plugin_site
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), str(ROOT)])}
    listed = subprocess.run([sys.executable, "-m", "ftc_pin", "controllers", "--json"],
                            capture_output=True, text=True, env=env)
    assert listed.returncode == 0, listed.stderr
    rows = {r["name"]: r for r in json.loads(listed.stdout)}
    assert rows["plugin_pd"]["origin"] == "plugin ftc-pin-pd-plugin 0.1.0"
    assert rows["plugin_pd"]["compiled"] is False and rows["ftbceso"]["compiled"] is True
    out = tmp_path / "camp"
    run = subprocess.run([sys.executable, "-m", "ftc_pin", "campaign", "--paper",
                          "--controllers", "plugin_pd,bc", "--runs", "4", "--workers", "2",
                          "--duration", "0.5", "--no-plots", "--out", str(out)],
                         capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    table = next(out.glob("*.csv"))
    plugin_rows = [r for r in read_table(table) if r["controller"] == "plugin_pd"]
    assert len(plugin_rows) == 4 and all(r["status"] == "ok" for r in plugin_rows)


#: the built-in computed torque re-written as a user would, plain Python on numpy (issue 33's
#: parity check): its gains are read from the built-in's, per joint
CTC_TWIN = textwrap.dedent('''
    from typing import NamedTuple
    import numpy as np
    import ftc_pin

    class TwinCTC(NamedTuple):
        kp: np.ndarray
        kd: np.ndarray

    def twin_ctc(x, p, memory, out):
        a = x.a_ref - p.kd * (x.v - x.v_ref) - p.kp * x.e
        for i in range(a.shape[0]):          # M a + C v + G in the built-in's summation order
            s = x.G[i]
            for j in range(a.shape[0]):
                s += x.M[i, j] * a[j] + x.C[i, j] * x.v[j]
            out[0, i] = s

    def gains_of(model, gains):
        built_in = gains.controller("ctc", model).law_params
        return TwinCTC(np.array(built_in.kp), np.array(built_in.kd))

    ftc_pin.register_law("twin_ctc", twin_ctc, gains_of, summary="CTC, plain Python")
''')


@pytest.mark.slow
def test_the_built_in_ctc_as_a_plain_python_file_law_gives_its_trajectory(tmp_path, arm_models):
    """UR5, the default 30 s scenario: the plain-Python twin of CTC, loaded from a file and run
    by the Python engine, tracks the compiled built-in's trajectory to 1e-12 rad."""
    from ftc_pin.presets.arms import default_gains, default_scenario

    path = tmp_path / "twin_ctc.py"
    path.write_text(CTC_TWIN)
    name = parse_controller(f"{path}:twin_ctc")
    arm = arm_models["ur5"]
    scenario = default_scenario(arm)
    gains = default_gains(arm, scenario)
    from ftc_pin.control.port import is_compiled

    twin_controller = gains.controller(name, arm)
    assert not is_compiled(type(twin_controller.law_params))       # the Python engine runs it
    built_in = simulate(gains.controller("ctc", arm), scenario, engine="compiled")
    twin = simulate(twin_controller, scenario)
    assert built_in.divergence is None and twin.divergence is None
    gap = np.max(np.abs(twin.arrays["q"] - built_in.arrays["q"]))
    assert gap <= 1e-12, gap


def test_a_pip_installed_plugin_runs_on_a_dask_local_cluster(tmp_path, plugin_site):
    """The plugin package, installed into a folder of its own, runs in a 4-run campaign on a
    real Dask LocalCluster of two worker processes, which find it by its entry point."""
    target = plugin_site
    script = textwrap.dedent(f'''
        import logging, distributed
        from ftc_pin import paper_scenario
        from ftc_pin.campaign import Campaign, read_table
        from ftc_pin.campaign.run import run_campaign
        from ftc_pin.campaign.source import RobotSource
        if __name__ == "__main__":
            cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                               dashboard_address=None, silence_logs=logging.ERROR)
            client = distributed.Client(cluster)
            camp = Campaign.create(RobotSource("paper"), controllers=("plugin_pd",), runs=4,
                                   seed=5, batch_size=1,
                                   scenario=paper_scenario(duration=0.5, metrics_window=(0.1, 0.5)))
            result = run_campaign(camp, {str(tmp_path / "camp")!r}, client=client, plots=False)
            workers = {{w["id"] for w in client.scheduler_info()["workers"].values()}}
            rows = read_table(result.table)
            print(len(workers), [r["status"] for r in rows])
            client.close(); cluster.close()
    ''')
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(target), str(ROOT)])}
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                         cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    workers, statuses = run.stdout.strip().splitlines()[-1].split(" ", 1)
    assert int(workers) == 2 and statuses == str(["ok"] * 4), run.stdout
