"""The layers: core imports neither app nor ros; app imports no ROS; both run with ROS blocked."""

import ast
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "mpa_planner"
ROS_PACKAGES = ("rclpy", "rcl_interfaces", "geometry_msgs", "nav_msgs", "std_msgs", "nav2_msgs",
                "tf2_ros", "map_msgs", "mpa_planner_msgs", "visualization_msgs", "action_msgs")


def _imports(path: pathlib.Path, package: str) -> set:
    """Return the absolute names a module imports (relative imports resolved)."""
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                names.add(".".join(base + ([node.module] if node.module else [])))
            else:
                names.add(node.module)
    return names


def _layer_imports(layer: str) -> dict:
    out = {}
    for path in sorted((PACKAGE / layer).rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        package = ".".join(rel.parts[:-1])
        out[".".join(rel.parts)] = _imports(path, package)
    return out


def test_each_layer_imports_only_the_ones_below_it():
    for module, names in _layer_imports("core").items():
        bad = {n for n in names if n.startswith(("mpa_planner.app", "mpa_planner.ros"))
               or n.split(".")[0] in ROS_PACKAGES}
        assert not bad, f"{module} imports {sorted(bad)}"
    for module, names in _layer_imports("app").items():
        bad = {n for n in names if n.startswith("mpa_planner.ros")
               or n.split(".")[0] in ROS_PACKAGES}
        assert not bad, f"{module} imports {sorted(bad)}"
    ros = _layer_imports("ros")
    assert any("rclpy" in n for names in ros.values() for n in names)  # (the check sees imports)


def test_the_application_layer_runs_with_ros_blocked():
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        f"        if name.split('.')[0] in {ROS_PACKAGES!r}:\n"
        "            raise ImportError('ROS blocked for this test: ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "import importlib, pkgutil, mpa_planner.app\n"
        "for m in pkgutil.iter_modules(mpa_planner.app.__path__):\n"
        "    importlib.import_module('mpa_planner.app.' + m.name)\n"
        "from mpa_planner.app.parameters import PARAMETERS, Settings\n"
        "from mpa_planner.app.session import PlannerSession\n"
        "s = Settings.from_values({n: p.default for n, p in PARAMETERS.items()})\n"
        "ses = PlannerSession()\n"
        "ses.apply_scene('1a')\n"
        "req = ses.request((4.0, 6.0, None), s)\n"
        "print('app-ok', type(req).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr
    assert "app-ok PlanRequest" in out.stdout
