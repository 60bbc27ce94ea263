"""docs/your_controller.md is a test: its code blocks run here, in order (issue 33 item 5).

``python file=NAME`` blocks are written to NAME in a scratch folder, ``python`` blocks are
executed there in one namespace, and each ``$ ftc-pin ...`` line of a ``console`` block runs as
``python -m ftc_pin ...`` in that folder. ``$ pip install ./examples/plugin_package`` installs
the plugin package into a folder of the scratch folder (``--target``, no build isolation, no
network), which the commands and the Dask workers then find on their path.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "your_controller.md"
PLUGIN = ROOT / "examples" / "plugin_package"
FENCE = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```", re.S | re.M)


def blocks() -> list[tuple[str, str, str]]:
    """(language, info, code) of every fenced block of the tutorial, in order."""
    return [(m.group(1), m.group(2).strip(), m.group(3)) for m in FENCE.finditer(DOC.read_text())]


def test_the_law_is_at_most_20_lines_and_three_concepts():
    law = next(code for lang, info, code in blocks() if info == "file=my_pdg.py")
    assert len(law.strip().splitlines()) <= 20
    used = set(re.findall(r"ftc_pin\.(\w+)", law))
    assert used == {"register_law"}        # with x (ControlInput) and the NamedTuple: three


def _install_plugin(site: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                           "--no-build-isolation", "--target", str(site), str(PLUGIN)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def _run_console(code: str, cwd: Path, env: dict, site: Path, outputs: dict) -> None:
    for line in code.splitlines():
        if not line.startswith("$ "):
            continue
        words = shlex.split(line[2:])
        if words[:2] == ["pip", "install"]:
            assert words[2:] == ["./examples/plugin_package"]
            _install_plugin(site)
            continue
        assert words[0] == "ftc-pin", line
        done = subprocess.run([sys.executable, "-m", "ftc_pin", *words[1:]], cwd=cwd, env=env,
                              capture_output=True, text=True)
        assert done.returncode == 0, f"{line}\n{done.stdout}\n{done.stderr}"
        outputs[line] = done.stdout


@pytest.mark.slow
def test_the_tutorial_runs(tmp_path, monkeypatch):
    site = tmp_path / "site"
    path = os.pathsep.join([str(tmp_path), str(site), str(ROOT)])
    env = {**os.environ, "PYTHONPATH": path}
    monkeypatch.setenv("PYTHONPATH", path)           # the Dask workers' path too
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    namespace: dict = {"__name__": "tutorial"}
    outputs: dict[str, str] = {}
    for lang, info, code in blocks():
        if info.startswith("file="):
            (tmp_path / info[len("file="):]).write_text(code)
        elif lang == "python":
            if site.is_dir() and str(site) not in sys.path:
                # this process looked for plugins before the package was installed: as a
                # fresh session would, it finds it now
                monkeypatch.syspath_prepend(str(site))
                from ftc_pin.control import sources
                sources.load_plugins()
            exec(compile(code, str(DOC), "exec"), namespace)
        elif lang == "console":
            _run_console(code, tmp_path, env, site, outputs)
    # the file law ran on both arms, the campaign has its 20 runs of each controller
    for arm in ("paper", "ur5"):
        metrics = json.loads((tmp_path / "out" / f"pdg_{arm}" / "metrics.json").read_text())
        assert metrics["controllers"]["my_pdg"]["status"] == "ok", metrics["controllers"]
    rows = _table(tmp_path / "out" / "pdg_campaign")
    assert sum(r["controller"] == "my_pdg" for r in rows) == 20
    assert sum(r["controller"] == "ftbceso" for r in rows) == 20
    # the plugin: listed, as plain Python from its package, and run on the pool and on Dask
    listing = outputs["$ ftc-pin controllers"]
    assert re.search(r"plugin_pd\s.*plugin ftc-pin-pd-plugin 0\.1\.0", listing), listing
    for folder in ("plugin_pool", "plugin_dask"):
        rows = [r for r in _table(tmp_path / "out" / folder) if r["controller"] == "plugin_pd"]
        assert len(rows) == 4 and all(r["status"] == "ok" for r in rows), rows


def _table(folder: Path) -> list[dict]:
    from ftc_pin.campaign.table import read_table

    return read_table(next(folder.glob("*.csv")))
