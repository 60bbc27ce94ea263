"""A PEP 517 build backend with no dependencies: ``pip install`` builds this package offline.

It writes the pure-Python wheel of the ``[project]`` table in ``pyproject.toml`` (name,
version, summary, dependencies, entry points) holding the package folder named in
``[tool.plugin-backend] package``. A real plugin may use any backend (hatchling, setuptools):
only the entry point matters to ftc_pin. This one lets CI install the example without a
network (``requires = []``: nothing to download for the build).
"""

from __future__ import annotations

import base64
import hashlib
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _project() -> tuple[dict, str]:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    return data["project"], data["tool"]["plugin-backend"]["package"]


def get_requires_for_build_wheel(config_settings=None):
    return []


def _dist_info(project: dict) -> dict[str, str]:
    name, version = project["name"], project["version"]
    meta = [f"Metadata-Version: 2.1", f"Name: {name}", f"Version: {version}",
            f"Summary: {project.get('description', '')}",
            f"Requires-Python: {project.get('requires-python', '')}"]
    meta += [f"Requires-Dist: {d}" for d in project.get("dependencies", [])]
    points = []
    for group, items in project.get("entry-points", {}).items():
        points.append(f"[{group}]")
        points += [f"{key} = {value}" for key, value in items.items()]
    return {"METADATA": "\n".join(meta) + "\n",
            "WHEEL": "Wheel-Version: 1.0\nGenerator: plugin_backend\nRoot-Is-Purelib: true\n"
                     "Tag: py3-none-any\n",
            "entry_points.txt": "\n".join(points) + "\n"}


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    project, package = _project()
    stem = f"{project['name'].replace('-', '_')}-{project['version']}"
    files = {str(p.relative_to(ROOT)).replace("\\", "/"): p.read_bytes()
             for p in sorted((ROOT / package).rglob("*.py"))}
    files.update({f"{stem}.dist-info/{k}": v.encode() for k, v in
                  _dist_info(project).items()})
    record = []
    for path, data in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
        record.append(f"{path},sha256={digest},{len(data)}")
    record.append(f"{stem}.dist-info/RECORD,,")
    files[f"{stem}.dist-info/RECORD"] = ("\n".join(record) + "\n").encode()
    wheel = f"{stem}-py3-none-any.whl"
    with zipfile.ZipFile(Path(wheel_directory) / wheel, "w", zipfile.ZIP_DEFLATED) as zf:
        for path, data in files.items():
            zf.writestr(path, data)
    return wheel
