"""
The docs' ROS commands, run as written (#20; the others are test/core/test_docs.py's).

README's "With a ROS 2 Jazzy install" sequence in a workspace of its own (clone, colcon build,
source, ros2 run, ros2 topic pub, ros2 topic echo), `make demo` against the output README shows,
docs/nav2.md's launches with its parameters file and its lifecycle commands. Every ROS command
of the docs matches a rule below; rosdep (no ROS apt repository here) and Nav2's own bringup
(not installed here) are skipped with that reason.
"""

import os
import re
import shutil
import subprocess
import sys

import pytest
from ros_harness import Background, require_ros, ros_env, run_until

require_ros()

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from docs_commands import ROOT, commands_and_blocks, rule_of, unique  # noqa: E402

from mpa_planner.core import scenes  # noqa: E402
from mpa_planner.core.shortest_path import shortest_path  # noqa: E402

ROS2 = shutil.which("ros2")
pytestmark = pytest.mark.skipif(
    ROS2 is None, reason="the ros2 command is not installed (make setup builds it from "
    "../shared/ros-extras)")
CMDS = [c for c in unique(commands_and_blocks()[0])
        if re.match(r"(ros2|colcon|rosdep|mkdir|source|cd|git|make) ", c.text + " ")]
#: (pattern, the test that runs it, or why it is not run here)
RULES = [
    (r"make demo$", "test_make_demo_prints_what_readme_shows"),
    (r"make (setup|test|test-core|bench)$", "skip: the CI's own steps (make test runs this test)"),
    (r"(mkdir -p ~/ws/src|colcon build --base-paths|source install/setup\.bash|"
     r"ros2 run mpa_planner planner_node --ros-args -p scene:=1a$|ros2 topic pub --once|"
     r"ros2 topic echo /plan_status |ros2 param set /planner_node penalty 50$)",
     "test_readme_ros_sequence_in_a_workspace_of_its_own"),
    (r"cd ~/ws && rosdep install", "skip: rosdep needs a ROS apt repository (none here)"),
    (r"ros2 run mpa_planner mpa-planner$", "test_ros2_run_mpa_planner_is_the_cli"),
    (r"ros2 launch nav2_bringup", "skip: Nav2's own bringup is not installed here"),
    (r"(ros2 launch mpa_planner nav2_planner\.launch\.py|ros2 lifecycle set /mpa/planner_server)",
     "test_nav2_launches_as_docs_nav2_says"),
    (r"ros2 (run|launch|lifecycle|action|topic pub|param set)$", "prose"),
]
EXIT_WITHIN = 1.0


def _doc_command(pattern: str) -> str:
    """Return the text of the one documented command matching ``pattern``."""
    found = [c.text for c in CMDS if re.match(pattern, c.text)]
    assert found, f"the docs no longer have a command matching {pattern!r}"
    return found[0]


def _bash(script: str, env, timeout=300, cwd=None):
    return subprocess.run(["bash", "-c", script], env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=timeout)


def _background(script: str, env, cwd=None) -> Background:
    """Start a documented long-running command in bash (its own process group)."""
    return Background(["bash", "-c", script], env=env, cwd=cwd)


def _until(script: str, words, env, tries=20):
    """Run ``script`` in bash until its output holds ``words`` (a regular expression)."""
    return run_until(["bash", "-c", script], words, env=env, tries=tries)


def test_every_documented_ros_command_has_a_rule():
    assert CMDS
    missing = [f"{c.where}: {c.text}" for c in CMDS if rule_of(c, RULES) is None]
    assert not missing, "ROS commands in the docs that no test handles:\n" + "\n".join(missing)


def test_make_demo_prints_what_readme_shows():
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as f:
        readme = f.read()
    shown = re.search(r"`make demo` prints something like:\n\n((?:    .*\n)+)", readme)
    assert shown, "README no longer shows make demo's output"
    run = _bash("make demo", ros_env(), cwd=ROOT, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    for line in shown.group(1).splitlines():
        pattern = ".*".join(re.escape(part) for part in line.strip().split("..."))
        assert re.search(pattern, run.stdout), f"make demo did not print {line.strip()!r}:\n" \
                                               f"{run.stdout[-3000:]}"


@pytest.mark.slow
def test_readme_ros_sequence_in_a_workspace_of_its_own(tmp_path):
    if shutil.which("colcon", path=ros_env().get("PATH")) is None:
        pytest.skip("colcon is not installed")
    env = dict(ros_env(), HOME=str(tmp_path))
    clone = _doc_command(r"mkdir -p ~/ws/src").replace("<this repo>", ROOT)
    run = _bash(clone, env)
    assert run.returncode == 0, run.stderr
    build = _doc_command(r"colcon build --base-paths")
    run = _bash(f"cd ~/ws && {build}", env, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    source = f"cd ~/ws && {_doc_command(r'source install/setup.bash')} && "
    where = _bash(source + "ros2 pkg prefix mpa_planner", env).stdout.strip()
    assert where == str(tmp_path / "ws" / "install" / "mpa_planner"), where
    node = _background(source + "exec " + _doc_command(r"ros2 run mpa_planner planner_node"), env)
    try:
        echo = _background(source + "exec " + _doc_command(r"ros2 topic echo /plan_status "), env)
        try:
            _until(source + "ros2 topic info /plan_status --no-daemon",
                   r"Subscription count: [1-9]", env)  # the echo listens
            # the goal again, as a user would, while no status came: the graph may show the
            # echo before the node's status publisher has matched it (a status then is lost)
            for _ in range(3):
                run = _bash(source + _doc_command(r"ros2 topic pub --once"), env, timeout=60)
                assert run.returncode == 0, run.stdout + run.stderr
                if echo.wait_for(r"success: \w+", 20):
                    break
        finally:
            _, _, printed = echo.stop()
        assert re.search(r"success: true", printed), printed
        # scene 1a's path: at least the exact shortest path (tangent graph), within 1 % of it
        # (the node draws a fresh seed each plan, so the digits vary: 7.4985 to 7.51 seen)
        length = float(re.search(r"length: (\S+)", printed).group(1))
        best = shortest_path(scenes.get("1a"), margin=0.0).length
        assert best - 1e-6 <= length <= 1.01 * best, (length, best, printed)
        out = _until(source + _doc_command(r"ros2 param set /planner_node penalty 50"),
                     r"Set parameter successful", env)
        assert "Set parameter successful" in out
    finally:
        took, code, log = node.stop()
    assert took < EXIT_WITHIN + 2.0 and code == 0 and "Traceback" not in log, (took, code, log)


def test_ros2_run_mpa_planner_is_the_cli():
    run = _bash(_doc_command(r"ros2 run mpa_planner mpa-planner$"), ros_env(), timeout=60)
    assert run.returncode == 2 and "usage: mpa-planner" in run.stderr, run.stdout + run.stderr
    run = _bash(_doc_command(r"ros2 run mpa_planner mpa-planner$") + " scenes", ros_env(),
                timeout=60)
    assert run.returncode == 0 and "1a" in run.stdout, run.stdout + run.stderr


def _nav2_params_block() -> str:
    with open(os.path.join(ROOT, "docs", "nav2.md"), encoding="utf-8") as f:
        text = f.read()
    m = re.search(r"`config/nav2_params\.yaml` \(the parts that matter\):\n\n((?:    .*\n)+)",
                  text)
    assert m, "docs/nav2.md no longer shows config/nav2_params.yaml"
    return "\n".join(line[4:] for line in m.group(1).splitlines()) + "\n"


def test_docs_nav2_params_are_the_shipped_ones():
    import yaml

    shown = yaml.safe_load(_nav2_params_block())
    with open(os.path.join(ROOT, "config", "nav2_params.yaml"), encoding="utf-8") as f:
        shipped = yaml.safe_load(f)
    for node, conf in shown.items():
        for name, value in conf["ros__parameters"].items():
            assert shipped[node]["ros__parameters"].get(name) == value, (node, name, value)


def test_nav2_launches_as_docs_nav2_says(tmp_path):
    env = ros_env()
    (tmp_path / "my_params.yaml").write_text(_nav2_params_block())
    have_manager = _bash("ros2 pkg prefix nav2_lifecycle_manager", env).returncode == 0
    for pattern in (r"ros2 launch mpa_planner nav2_planner\.launch\.py$",
                    r"ros2 launch mpa_planner nav2_planner\.launch\.py params_file:="):
        launch = _background("exec " + _doc_command(pattern), env, cwd=tmp_path)
        try:
            state = _until("ros2 lifecycle get /mpa/planner_server --no-daemon",
                           r"unconfigured|active|inactive", env)
            if not have_manager:  # docs/nav2.md: bring it up by hand
                configure = _doc_command(r"ros2 lifecycle set /mpa/planner_server configure")
                assert "successful" in _until(configure, r"successful|Unknown", env)
                activate = configure.replace("configure", "activate")
                assert "successful" in _until(activate, r"successful|Unknown", env)
            state = _until("ros2 lifecycle get /mpa/planner_server --no-daemon", r"active", env)
            assert "inactive" not in state, state
            got = _until("ros2 param get /mpa/planner_server costmap_topic --no-daemon",
                         r"value is", env)
            assert "/global_costmap/costmap" in got, got
        finally:
            took, code, log = launch.stop()
        assert code == 0 and "Traceback" not in log, (code, log)
