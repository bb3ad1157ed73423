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


# What each layer may import of the project (its own folder always): the folder rules of
# docs/architecture.md. "drivers.interface", "drivers.hebi_conventions" and
# "drivers.realsense_conventions" (the SDKs' documented values and how the drivers report them,
# which the simulated HEBI network and T265 speak too) are the drivers' shared surface.
LAYER_RULES = {
    "messages": set(),
    "config": set(),
    "core": {"config", "messages"},
    "ports": {"messages", "core"},
    "perception": {"config", "messages", "ports", "core", "planning.potential_field"},
    "planning": {"config", "messages", "ports", "core", "perception"},
    "drivers": {"drivers", "messages", "config", "core"},
    "sim": {
        "drivers.interface",
        "drivers.hebi_conventions",
        "drivers.realsense_conventions",
        "messages",
        "config",
        "core",
    },
    "runtime": {
        "config",
        "messages",
        "ports",
        "core",
        "perception",
        "planning",
        "telemetry",
        "drivers.interface",
    },
    "telemetry": {
        "config",
        "messages",
        "ports",
        "core",
        "perception",
        "planning",
        "drivers.interface",
    },
    "testing": {
        "config",
        "messages",
        "ports",
        "core",
        "perception",
        "planning",
        "runtime",
        "drivers.interface",
    },
    "apps": None,  # the entry points wire everything together
}


def layer_of(path):
    rel = path.relative_to(REPO)
    if rel.parts[0] in ("drivers", "sim"):
        return rel.parts[0]
    inner = rel.parts[1:]
    return inner[0] if len(inner) > 1 else inner[0].removesuffix(".py")


def project_modules(path):
    """The project modules a file imports, as 'layer' or 'layer.module' under daisy_runtime."""
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            if name.startswith("daisy_runtime."):
                yield name.removeprefix("daisy_runtime.")


def test_layers_import_only_what_their_folder_rules_allow():
    files = [
        *(REPO / "daisy_runtime").rglob("*.py"),
        *(REPO / "drivers").glob("*.py"),
        *(REPO / "sim").glob("*.py"),
    ]
    offenders = []
    for path in files:
        if path.name == "__init__.py" and path.parent.name == "daisy_runtime":
            continue
        layer = layer_of(path)
        allowed = LAYER_RULES[layer]
        if allowed is None:
            continue
        for module in project_modules(path):
            top = module.split(".")[0]
            if (
                top == layer
                or module in allowed
                or top in allowed
                or any(module.startswith(a + ".") for a in allowed)
            ):
                continue
            offenders.append(f"{path.relative_to(REPO)} ({layer}) imports {module}")
    assert not offenders, "\n".join(sorted(set(offenders)))


def test_every_module_is_in_a_layer_and_none_is_long():
    """Folders show the layers (no loose module but the leaves), no module over 500 lines."""
    loose = {p.stem for p in (REPO / "daisy_runtime").glob("*.py")} - {
        "__init__",
        "messages",
        "ports",
    }
    assert not loose, loose
    long = [
        f"{p.relative_to(REPO)}: {n}"
        for p in [
            *(REPO / "daisy_runtime").rglob("*.py"),
            *(REPO / "drivers").glob("*.py"),
            *(REPO / "sim").glob("*.py"),
            *(REPO / "tools").glob("*.py"),
        ]
        if (n := len(p.read_text().splitlines())) > 500
    ]
    assert not long, long


def test_readme_stays_short():
    assert len((REPO / "README.md").read_text().splitlines()) <= 300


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
    # the shipped configs are package data: `daisy-run --sim` runs from a wheel, anywhere
    for shipped in (
        "flat.yaml",
        "obstacles.yaml",
        "stairs.yaml",
        "daisy.yaml",
        "gains/daisy_gains.xml",
    ):
        assert f"daisy_runtime/configs/{shipped}" in names, shipped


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
    where = argv[argv.index("--summary") + 1]
    summary = json.loads((tmp_path / where).read_text())
    # in the checkout, where the command is run, that path is ignored: the tree stays clean
    ignored = subprocess.run(["git", "check-ignore", "-q", where], cwd=REPO)
    assert ignored.returncode == 0, f"{where} is not ignored by .gitignore"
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
