"""
The docs' commands and Python blocks, run as a reader copies them (#20): a doc that drifts fails.

Every shell command and Python block of README.md and docs/*.md (``test/docs_commands.py``)
matches one rule below: run here as written (in a scratch folder beside ``../shared``, as the
repository is), run with a smaller budget where the written one takes minutes (said in the rule),
checked against the program's own options (the benchmarks, which take minutes), checked to be a
target of the Makefile, or left to ``test/node/test_docs_ros.py`` (the ROS ones). A command that
matches no rule fails: a new one in the docs needs a rule.
"""

import os
import re
import shutil
import subprocess
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from docs_commands import ROOT, SHARED, commands_and_blocks, rule_of, unique  # noqa: E402

CMDS, BLOCKS = (unique(items) for items in commands_and_blocks())
#: (pattern on the command, what the test does with it)
RULES = [
    # names in prose, not commands: `ros2 run`, `mpa-planner plan --plot`
    (r"(ros2 (run|launch|lifecycle|action|topic pub|param set)|mpa-planner plan --\w+)$",
     "prose"),
    # the paper's own path grazes an obstacle: not feasible, exit 1 (README's exit codes)
    (r"(mpa-planner|python -m mpa_planner\.core) evaluate 1a --paper --objective paper$",
     "run, exit 1"),
    (r"mpa-planner (scenes|plan|evaluate)\b", "run"),
    (r"python -m mpa_planner\.core (scenes|plan|evaluate)\b", "run"),
    (r"python -c ", "run"),
    # the written runs take minutes (30 seeds of every table): one seed, the same code and files
    (r"(mpa-planner|python -m mpa_planner\.core) bench --seeds 30\b", "run with --seeds 1"),
    (r"python benchmarks/\w+\.py", "options"),  # minutes each: their options checked
    (r"(python3 -m pytest test/core( test/app)?|make test-core)$", "make target test-core"),
    # the node starts it (its stdin and stdout are a protocol, not a terminal)
    (r"python -m mpa_planner\.app\.plan_process$", "prose"),
    (r"make (setup|demo|test|bench)$", "make target"),
    (r"(ros2|colcon|rosdep|mkdir|source|cd|git) ", "ros"),  # test/node/test_docs_ros.py
]
TIMEOUT = 300


def _ids(item):
    return f"{item.where} {getattr(item, 'text', '')[:50]}"


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """Make a folder beside ``../shared`` (as the repository is) with README's scene file."""
    if not os.path.isdir(SHARED):
        pytest.skip(f"{SHARED} is absent: the docs' map paths point into it")
    top = tmp_path_factory.mktemp("docs")
    os.symlink(os.path.abspath(SHARED), top / "shared")
    work = top / "repo"
    work.mkdir()
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as f:
        readme = f.read()
    scene = re.search(r"`my_scene\.yaml`, for example:\n\n```yaml\n(.*?)```", readme, re.S)
    assert scene, "README shows no my_scene.yaml"
    (work / "my_scene.yaml").write_text(scene.group(1))
    return work


def _run(words, cwd, timeout=TIMEOUT):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [ROOT] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    exe = shutil.which(words[0]) if words[0] not in ("python", "python3") else sys.executable
    if exe is None and words[0] == "mpa-planner":  # not installed: the module is the same CLI
        words = [sys.executable, "-m", "mpa_planner.core"] + words[1:]
    else:
        words = [exe] + words[1:]
    return subprocess.run(words, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_every_documented_command_has_a_rule():
    assert CMDS and BLOCKS
    missing = [f"{c.where}: {c.text}" for c in CMDS if rule_of(c, RULES) is None]
    assert not missing, "commands in the docs that no test handles:\n" + "\n".join(missing)


@pytest.mark.parametrize("cmd", [
    pytest.param(c, marks=pytest.mark.slow) if " bench" in c.text else c
    for c in CMDS if (rule_of(c, RULES) or ("", ""))[1].startswith("run")], ids=_ids)
def test_documented_command_runs(cmd, scratch):
    words = cmd.words
    if "--plot" in words or "--convergence-plot" in words:
        pytest.importorskip("matplotlib", reason="figures need matplotlib (optional)")
    handling = rule_of(cmd, RULES)[1]
    if handling == "run with --seeds 1":
        words[words.index("--seeds") + 1] = "1"
    run = _run(words, scratch)
    code = int(handling.split("exit ")[1]) if "exit " in handling else 0
    assert run.returncode == code, f"{cmd.where}: {cmd.text}\n{run.stdout[-2000:]}{run.stderr}"
    if "--plot" in words:
        assert (scratch / words[words.index("--plot") + 1]).stat().st_size > 0
    if "--json" in words:
        import json
        json.loads(run.stdout)  # one object
    if "bench" in words:  # the tables the docs cite, under the names they have in docs/
        out = scratch / words[words.index("--out") + 1] if "--out" in words else scratch / "tables"
        written = sorted(p.name for p in out.glob("table*.md"))
        assert written and all(os.path.exists(os.path.join(ROOT, "docs", n)) for n in written)


@pytest.mark.parametrize("block", BLOCKS, ids=_ids)
def test_documented_python_block_runs(block, scratch):
    run = _run(["python", "-c", block.source], scratch)
    assert run.returncode == 0, f"{block.where}\n{block.source}\n{run.stderr[-3000:]}"


@pytest.mark.parametrize("cmd", [c for c in CMDS if (rule_of(c, RULES) or ("", ""))[1]
                                 == "options"], ids=_ids)
def test_documented_benchmark_takes_its_options(cmd):
    words = cmd.words
    script = os.path.join(ROOT, words[1])
    assert os.path.exists(script), f"{cmd.where}: no {words[1]}"
    run = _run(["python", script, "--help"], ROOT, timeout=60)
    if "No module named 'rclpy'" in run.stderr:
        pytest.skip(f"{words[1]} needs ROS 2 (rclpy)")
    assert run.returncode == 0, run.stderr
    for opt in (w.split("=")[0] for w in words[2:] if w.startswith("--")):
        assert re.search(rf"(^|\s|\[){re.escape(opt)}\b", run.stdout), \
            f"{cmd.where}: {words[1]} has no option {opt}:\n{run.stdout}"


@pytest.mark.parametrize("cmd", [c for c in CMDS if (rule_of(c, RULES) or ("", ""))[1]
                                 .startswith("make target")], ids=_ids)
def test_documented_make_target_exists(cmd):
    handling = rule_of(cmd, RULES)[1]
    target = handling.split()[-1] if handling != "make target" else cmd.words[1]
    with open(os.path.join(ROOT, "Makefile"), encoding="utf-8") as f:
        assert re.search(rf"^{re.escape(target)}:", f.read(), re.M), f"no make target {target}"
