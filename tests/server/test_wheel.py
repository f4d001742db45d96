"""The wheel as a user installs it: one top-level package, the library without any web framework, and a server that
starts from the installed files alone (the viewer and three.js inside the package).

Builds a wheel from this checkout, installs it into a fresh virtual environment (no extras) outside the repository,
then adds the `server` extra to the same environment and serves from it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import urllib.request
import zipfile
from pathlib import Path

import orjson
import pytest
from fastapi.testclient import TestClient

from graspforce.app.main import app
from graspforce.schemas.examples import fig2_dexterous
from tests.helpers import without_timings
from tests.server.conftest import free_port

ROOT = Path(__file__).resolve().parents[2]
VIEWER_FILES = ("static/viewer.html", "static/viewer.js", "static/viewer.css",
                "static/node_modules/three/build/three.module.js", "static/node_modules/three/build/three.core.js",
                "static/node_modules/three/examples/jsm/controls/OrbitControls.js")


def run(*args, cwd, timeout=600, env=None):
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    result = subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True, timeout=timeout,
                            env={**clean, **(env or {})})
    assert result.returncode == 0, f"{args}: {result.stdout[-2000:]}\n{result.stderr[-4000:]}"
    return result.stdout


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from a copy of the package's sources (a checkout's own build/ folder may hold stale files)."""
    import shutil

    source = tmp_path_factory.mktemp("source")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    for folder in ("graspforce", "app", "solver", "schemas"):
        shutil.copytree(ROOT / folder, source / folder, ignore=shutil.ignore_patterns("__pycache__"))
    out = tmp_path_factory.mktemp("wheel")
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", out, source, cwd=out)
    (path,) = out.glob("graspforce-*.whl")
    return path


@pytest.fixture(scope="module")
def venv(tmp_path_factory, wheel) -> Path:
    home = tmp_path_factory.mktemp("venv")
    run(sys.executable, "-m", "venv", home / "env", cwd=home)
    run(home / "env/bin/python", "-m", "pip", "install", "--quiet", wheel, cwd=home)
    return home


def test_the_wheel_holds_one_top_level_package_and_the_viewer(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top = {name.split("/", 1)[0] for name in names}
    assert top == {"graspforce", f"{wheel.name.split('-')[0]}-{wheel.name.split('-')[1]}.dist-info"}
    for file in VIEWER_FILES:
        assert f"graspforce/app/{file}" in names, file
    assert "graspforce/solver/optimize/solve.py" in names and "graspforce/schemas/requests.py" in names
    # every package of the source tree is in the wheel (a subpackage left out of pyproject's list would be missing)
    for folder in ("app", "solver", "schemas"):
        for init in (ROOT / folder).rglob("__init__.py"):
            if "node_modules" not in init.parts:
                assert f"graspforce/{init.relative_to(ROOT)}" in names, init


def test_base_install_imports_without_web_framework_and_answers_as_http(venv):
    code = ("import importlib.util, json, sys, graspforce\n"
            "from graspforce.schemas.examples import fig2_dexterous\n"
            "absent = [m for m in ('fastapi', 'uvicorn', 'pydantic_settings', 'app', 'solver', 'schemas') "
            "if importlib.util.find_spec(m) is not None]\n"
            "print(json.dumps({'absent': absent, 'answer': graspforce.optimize(fig2_dexterous())}))\n")
    out = json.loads(run(venv / "env/bin/python", "-c", code, cwd=venv))
    assert out["absent"] == []
    with TestClient(app) as http:
        response = http.post("/v1/optimize", content=orjson.dumps(fig2_dexterous()),
                             headers={"content-type": "application/json"})
    assert orjson.dumps(without_timings(out["answer"])) == orjson.dumps(without_timings(response.json()))
    site = Path(run(venv / "env/bin/python", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])",
                    cwd=venv).strip())
    ours = {p.name for p in site.iterdir() if p.name.lower().startswith(("graspforce", "app", "solver", "schemas"))}
    assert ours == {"graspforce", "graspforce-0.2.0.dist-info"}


def test_served_from_the_wheel_the_viewer_and_its_scripts_load(venv, wheel):
    run(venv / "env/bin/python", "-m", "pip", "install", "--quiet", f"{wheel}[server]", cwd=venv)
    port = free_port()
    server = subprocess.Popen([venv / "env/bin/graspforce", "serve", "--host", "127.0.0.1", "--port", str(port),
                               "--workers", "1"], cwd=venv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 60
        while True:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=1)
                break
            except OSError:
                assert server.poll() is None, server.stderr.read().decode()[-3000:]
                assert time.time() < deadline, "the server did not start"
                time.sleep(0.2)
        for path in ["/viewer"] + [f"/{f}" for f in VIEWER_FILES if f != "static/viewer.html"]:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=10) as response:
                assert response.status == 200, path
                assert len(response.read()) > 100, path
    finally:
        server.terminate()
        server.wait(timeout=30)
