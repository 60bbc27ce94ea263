"""The README's quick-start commands are what CI runs and what the main job needs."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent


def quick_start() -> list[str]:
    """The bash blocks at the top of README.md, before its first section."""
    head = (ROOT / "README.md").read_text(encoding="utf-8").split("\n## ", 1)[0]
    return [block.strip() for block in re.findall(r"```bash\n(.*?)```", head, re.DOTALL)]


def test_ci_runs_the_readme_test_command_verbatim():
    """The README's second command (install + tests) is a line of .ci/run, character for
    character."""
    commands = quick_start()
    assert len(commands) == 2
    assert commands[1] in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()


def test_first_command_installs_the_browser_and_driver_the_snapshots_need():
    """The README's first command installs chromium and chromium-driver (the pose snapshots of
    the reproduction need both) before reproducing the paper."""
    first = quick_start()[0]
    apt = first[first.index("apt-get install -y"):].split("&&")[0].split()
    assert {"chromium", "chromium-driver", "g++", "python3-venv"} <= set(apt)
    assert first.index("chromium-driver") < first.index("ftc-pin reproduce")


@pytest.mark.parametrize("which", [0, 1])
def test_each_command_installs_into_a_virtual_environment_it_made(which):
    """PEP 668: a distribution's own Python refuses ``pip install`` outside a virtual environment,
    so each command makes one and enters it before pip runs, brings its pip up to date (pip 23.0
    backtracks for minutes on Python 3.10) and installs the pinned set."""
    command = quick_start()[which]
    steps = [part.strip() for part in command.split("&&")]
    made = steps.index("python3 -m venv .venv")
    entered = steps.index(". .venv/bin/activate")
    upgrade = steps.index("pip install -U pip")
    pip = next(i for i, part in enumerate(steps) if part.startswith("pip install -c"))
    assert made < entered < upgrade < pip
    assert steps[pip].startswith("pip install -c constraints.txt -e ")


def test_the_constraints_pin_every_core_dependency_inside_its_declared_range():
    """constraints.txt pins (==) each core dependency of pyproject.toml, at a version its range
    admits: the set the published tables were made with."""
    from packaging.requirements import Requirement
    from packaging.version import Version

    declared = {}
    for line in tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]:
        req = Requirement(line)
        declared[req.name.lower()] = req
    pinned: dict[str, list[Version]] = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            req = Requirement(line)
            (spec,) = req.specifier
            assert spec.operator == "==", line
            pinned.setdefault(req.name.lower(), []).append(Version(spec.version))
    core = [name for name, req in declared.items() if req.marker is None]
    assert set(core) <= set(pinned), sorted(set(core) - set(pinned))
    for name in core:
        for version in pinned[name]:
            assert declared[name].specifier.contains(version), (name, version)


def test_the_python_example_runs(tmp_path, monkeypatch):
    """The README's first Python block runs as written (in a scratch folder) and prints an ISE."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.findall(r"```python\n(.*?)```", text, re.DOTALL)[0]
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - the README's own code
    assert namespace["result"].divergence is None
    assert (tmp_path / "ftbceso.npz").is_file()


#: A Markdown link or image, ``[text](target)`` / ``![alt](target)``; the target up to a space or ")".
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def test_every_relative_link_in_the_readme_and_docs_resolves():
    """Each relative link or image of README.md and docs/**/*.md names a file or folder that
    exists (its #anchor aside), so a moved page or figure cannot leave a dead link behind."""
    dead = []
    for page in _pages():
        text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.DOTALL)
        for target in LINK.findall(text):
            if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                continue        # a URL (https:, mailto:) or an anchor on the same page
            path = (page.parent / target.split("#", 1)[0]).resolve()
            if not path.exists():
                dead.append(f"{page.relative_to(ROOT)}: {target}")
    assert not dead, "links to nothing:\n" + "\n".join(dead)


def test_the_readme_starts_a_newcomer_briefly():
    """README.md stays a start, not a results report: at most 120 lines, a working Python
    example (the block test_the_python_example_runs runs) opening by line 40, and the results
    one link away (docs/results/)."""
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 120, len(lines)
    assert lines.index("```python") + 1 <= 40
    assert any("](docs/results/README.md)" in line for line in lines)
