"""The mpa-planner command line and the tables' generator (tiny budgets)."""

import io
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from mpa_planner.core import load_scene
from mpa_planner.core.cli import main
from mpa_planner.core.experiments import markdown, table_pso, write_all

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def run(*argv):
    out = io.StringIO()
    code = main(list(argv), out=out)
    return code, out.getvalue()


def test_scenes_lists_builtins():
    code, out = run("scenes")
    assert (
        code == 0
        and out.count("\n") == 6
        and "1a: goal (4.0, 6.0), 4 obstacles, paper Result 7.546620" in out
    )


def test_plan_json_fields():
    code, out = run("plan", "1b", "--seed", "2", "--max-iterations", "40", "--json")
    d = json.loads(out)
    for key in (
        "length",
        "cost",
        "violation",
        "feasible",
        "success",
        "min_clearance",
        "middle_points",
        "path",
        "evaluations",
        "iterations",
        "wall_time",
        "seed",
        "algorithm",
        "objective",
        "exact_length",
        "gap_to_exact",
        "paper_length",
    ):
        assert key in d, key
    assert (
        d["seed"] == 2
        and d["algorithm"] == "mpa"
        and len(d["middle_points"]) == d["settings"]["num_middle_points"]
    )
    assert d["path"][0] == [0.0, 0.0] and d["path"][-1] == [8.0, 8.0]
    assert code == (0 if d["success"] else 1)
    assert d["gap_to_exact"] == pytest.approx(d["length"] / d["exact_length"] - 1)


def test_plan_text_pso_paper_objective():
    code, out = run(
        "plan",
        "1a",
        "--algorithm",
        "pso",
        "--preset",
        "paper",
        "--objective",
        "paper",
        "--max-iterations",
        "30",
        "--seed",
        "1",
    )
    assert "pso (paper objective, margin 0.0)" in out and "exact shortest path 7.489709" in out


def test_evaluate_paper_points():
    code, out = run("evaluate", "1a", "--paper", "--objective", "paper", "--json")
    d = json.loads(out)
    assert out.count("\n") == 1  # one object, one line
    # the paper's own path grazes an obstacle: not feasible, exit 1 (as a plan without a path)
    assert (
        code == 1 and d["length"] == pytest.approx(7.546620, abs=1e-5) and d["feasible"] is False
    )
    assert d["min_clearance"] < 0
    code, out = run("evaluate", "1a", "--middle-points", "1,0.2 2,0.5 3,2 3.5,4", "--json")
    d = json.loads(out)
    assert code == (0 if d["feasible"] else 1) and len(d["middle_points"]) == 4


@pytest.mark.parametrize(
    "content,words",
    [
        ('{"start": [0, 0], "goal": [5, 5], "obstacles": [[2, 2, -1]]}', "obstacles[0].r=-1"),
        ('{"start": [0, 0], "obstacles": []}', "goal=None"),
        ('{"start": [0, "a"], "goal": [5, 5]}', "start.y='a'"),
        ('{"start": [0, 0], "goal": [5, 5], "obstacles": [[1, 2]]}', "obstacles[0]"),
        ('{"start": [0, 0], "goal": [5, 5], "obstacles": [{"x": 1, "y": 2}]}', "missing r"),
        ('{"start": [0, 0], "goal": [50, 5]}', "goal=(50.0, 5.0)"),
        ('{"start": [0, 0], "goal": [5, 5], "bounds": [[1, -1], [0, 9]]}', "bounds.x"),
        ('{"start": [0, 0], "goal": [5, 5], "colour": "red"}', "unknown keys"),
        ('{"start": [0, 0], "goal": [5, 5], "obstacles": [[[1, 1], [1, 1]]]}', "obstacles[0]"),
        ('{"start": [0, 0], "goal": ', "not valid JSON"),
    ],
)
def test_bad_scene_files(tmp_path, capsys, content, words):
    f = tmp_path / "scene.json"
    f.write_text(content)
    code, _ = run("plan", "--scene-file", str(f), "--max-iterations", "5")
    assert code == 2
    assert words in capsys.readouterr().err


def test_yaml_scene_file_with_polygon(tmp_path):
    pytest.importorskip("yaml")
    f = tmp_path / "s.yaml"
    f.write_text(
        "start: [0, 0]\ngoal: [6, 6]\nbounds: [[-2, 8], [-2, 8]]\nobstacles:\n"
        "  - [3, 3, 1]\n  - {x: 1, y: 4, r: 0.5}\n  - [[4, 0], [5, 0], [5, 1], [4, 1]]\n"
        "  - {polygon: [[0, 5], [1, 5], [0.5, 6]]}\n"
    )
    sc = load_scene(str(f))
    assert len(sc.obstacles) == 4 and sc.obstacles[2].as_tuple() == pytest.approx(
        (4.5, 0.5, 0.5**0.5)
    )
    code, out = run("plan", "--scene-file", str(f), "--seed", "0", "--json")
    assert code == 0 and json.loads(out)["feasible"]


def test_missing_file_and_scene():
    assert run("plan", "--scene-file", "/nonexistent.json")[0] == 2
    assert run("plan", "zz")[0] == 2
    assert run("plan")[0] == 2


def test_plot_writes_png(tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "p.png"
    code, out = run("plan", "1c", "--seed", "0", "--max-iterations", "30", "--plot", str(png))
    assert png.stat().st_size > 10000 and open(png, "rb").read(8) == b"\x89PNG\r\n\x1a\n"


def test_module_entry_point_and_exit_codes():
    env = {**os.environ, "PYTHONPATH": ROOT}
    r = subprocess.run(
        [sys.executable, "-m", "mpa_planner.core", "scenes"],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=120,
    )
    assert r.returncode == 0 and "4c" in r.stdout
    r = subprocess.run(
        [sys.executable, "-m", "mpa_planner.core", "plan", "nope"],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=120,
    )
    assert r.returncode == 2 and "scene='nope'" in r.stderr


def test_tables_generator_tiny_budget(tmp_path):
    paths = write_all(str(tmp_path), seeds=2, tables=("1", "3"), objectives=("paper",))
    assert [os.path.basename(p) for p in paths] == [
        "table1-5-scenes.md",
        "table3-middle-points.md",
    ]
    text = open(paths[0]).read()
    assert text.count("\n| 1") == 3 and "| 4c |" in text and "7.546620" in text
    rows = table_pso(2, "certified", sizes=(10,), iterations=20)
    assert [r.label for r in rows] == [
        "PSO 10, 20 it",
        "PSO 10, 39 it (= MPA evals)",
        "MPA 10, 20 it",
        "MPA 10, 10 it (= PSO evals)",
    ]
    assert rows[0].evaluations == 10 * 21 and rows[1].evaluations == 10 * 40 == rows[2].evaluations
    md = markdown("t", rows)
    assert md.count("| PSO") == 2 and "7.708715" in md  # paper's Table 4 value beside PSO 10


def test_plan_cost_weight_turns_the_cost_on_for_a_scene():
    base = ("plan", "1a", "--seed", "3", "--margin", "0.1", "--json")
    code, out = run(*base)
    plain = json.loads(out)
    assert code == 0 and plain["traversal_cost"] == 0.0
    code, out = run(*base, "--cost-weight", "2", "--inflation-radius", "1.0",
                    "--cost-scaling-factor", "2")
    costed = json.loads(out)
    assert code == 0 and costed["success"] and costed["traversal_cost"] > 0.0
    # the cost keeps the path farther from the circles than the shortest path does
    assert costed["min_clearance"] > plain["min_clearance"]


def test_an_unreachable_plan_prints_its_reason_in_text_mode(tmp_path):
    # a closed ring of circles round the goal: no route (the text summary once crashed on inf)
    ring = [[3 * np.cos(a), 3 * np.sin(a), 0.5] for a in np.linspace(0, 2 * np.pi, 24, False)]
    f = tmp_path / "ring.json"
    f.write_text(json.dumps({"start": [-8, -8], "goal": [0, 0], "obstacles": ring,
                             "bounds": [[-10, 10], [-10, 10]]}))
    code, out = run("plan", "--scene-file", str(f), "--seed", "1")
    assert code == 1 and "unreachable" in out and "length inf" in out


def test_a_bad_seed_is_one_line_and_exit_2(capsys):
    code, out = run("plan", "1a", "--seed", "-5")
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "seed=-5" in err


def test_a_reader_that_leaves_early_gets_no_traceback():
    for _ in range(3):
        p = subprocess.Popen([sys.executable, "-m", "mpa_planner.core", "scenes"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        p.stdout.close()  # as `| head` does before the writer is done
        err = p.stderr.read().decode()
        p.wait(30)
        assert "Traceback" not in err and "BrokenPipe" not in err, err


def test_a_figure_without_matplotlib_is_one_line_before_planning(monkeypatch, capsys, tmp_path):
    import sys

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # as if not installed
    code, out = run("plan", "1a", "--seed", "0", "--plot", str(tmp_path / "p.png"))
    err = capsys.readouterr().err
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "--plot" in err and "matplotlib" in err and "Traceback" not in err
