"""The repository keeps its promises: layers, packaging, README's commands and the tools."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import zipfile

from daisy_runtime.apps.cli import main

from .conftest import REPO

VENDOR_SDKS = {"hebi", "pyrealsense2", "mujoco"}


def imported_roots(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module.split(".")[0]


def test_vendor_sdks_only_in_drivers_and_sim():
    offenders = [
        f"{path.relative_to(REPO)} imports {name}"
        for folder in ("daisy_runtime", "tools")
        for path in (REPO / folder).rglob("*.py")
        for name in imported_roots(path)
        if name in VENDOR_SDKS
    ]
    assert not offenders, offenders


ALGORITHMS = {"kinematics", "gaits", "cpg", "locomotion", "statics", "config", "dry_run"}


def project_imports(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            yield node.module
        elif isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)


def test_layers_point_down_only():
    """Algorithms import no driver or simulator; the runtime sees only the driver interface;
    only the entry points (cli, bench, experiment) wire the simulator or the robot's drivers in."""
    offenders = []
    for path in (REPO / "daisy_runtime").glob("*.py"):
        for module in project_imports(path):
            if path.stem in ALGORITHMS and module.startswith(
                ("daisy_runtime.drivers", "daisy_runtime.sim")
            ):
                offenders.append(f"{path.name} (an algorithm) imports {module}")
            elif (
                module.startswith("daisy_runtime.drivers")
                and module != "daisy_runtime.drivers.interface"
                and not (path.stem == "cli" and module in ("daisy_runtime.drivers.robot",
                                                           "daisy_runtime.drivers.mobile_io"))
            ):
                offenders.append(f"{path.name} imports the driver {module}")
            elif module.startswith("daisy_runtime.sim") and path.stem not in ("cli", "bench", "benchmarks", "experiment", "fuzz"):
                offenders.append(f"{path.name} imports the simulator {module}")
    assert not offenders, offenders


def test_wheel_installs_only_the_project_namespace(tmp_path):
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            str(REPO),
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
        ],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("*.whl")
    tops = {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist()}
    tops = {t for t in tops if not t.endswith(".dist-info")}
    assert tops == {"daisy_runtime"}, tops
    names = zipfile.ZipFile(wheel).namelist()
    assert "daisy_runtime/drivers/__init__.py" in names and "daisy_runtime/sim/__init__.py" in names


def readme_commands():
    lines = (REPO / "README.md").read_text().splitlines()
    first = lines[lines.index("# 1. install, then run the main job") + 1]
    second = lines[lines.index("# 2. run the tests") + 1]
    return first, second


def test_readme_opens_with_the_two_commands_and_ci_runs_the_second():
    first, second = readme_commands()
    assert "pip install" in first and "daisy-run" in first
    assert "pytest" in second
    ci = (REPO / ".ci" / "run").read_text()
    assert "# 2. run the tests" in ci, ".ci/run must run README's test command"


def test_readme_main_command_runs(tmp_path, monkeypatch):
    first, _ = readme_commands()
    argv = first.split("daisy-run", 1)[1].split()
    monkeypatch.chdir(tmp_path)  # the summary lands here
    assert main(argv) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["scenario"] == "flat" and not summary["fell"] and summary["distance_m"] > 1.0


def test_fig3_tool_writes_a_png(tmp_path, capsys):
    sys.path.insert(0, str(REPO / "tools"))
    try:
        import plot_fig3
    finally:
        sys.path.pop(0)
    out = tmp_path / "fig3.png"
    assert plot_fig3.main(["--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    settle = float(
        capsys.readouterr().out.split("new cycle (|H - 1| < 0.05 from then on) ")[1].split()[0]
    )
    assert settle < 2 * 3.1416, "Fig. 3: the new cycle is reached within one period"


def test_export_mjcf_tool_writes_loadable_files(tmp_path):
    import mujoco

    sys.path.insert(0, str(REPO / "tools"))
    try:
        import export_mjcf
    finally:
        sys.path.pop(0)
    assert (
        export_mjcf.main(
            ["--config", str(REPO / "configs" / "stairs.yaml"), "--out", str(tmp_path)]
        )
        == 0
    )
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "scene.xml"))
    assert model.nu == 18 and model.ngeom > 20
