"""The MovingAI benchmark reads maps and scenarios the way MovingAI defines them (y down)."""

import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "benchmarks"))

import bench_movingai  # noqa: E402

MAP = "type octile\nheight 3\nwidth 4\nmap\n@...\n.T..\n..GS\n"
SCEN = ("version 1\n"
        "0\tm.map\t4\t3\t1\t0\t3\t2\t2.82842712\n"
        "1\tm.map\t4\t3\t0\t2\t3\t0\t3.82842712\n")


def test_map_rows_are_flipped_to_y_up_and_trees_block(tmp_path):
    (tmp_path / "m.map").write_text(MAP)
    occ = bench_movingai.read_map(str(tmp_path / "m.map"))
    # MovingAI's first text row is y = 0 at the top; ROS's row 0 is at the bottom
    assert occ.tolist() == [[False, False, False, False],   # "..GS": G and S passable
                            [False, True, False, False],    # ".T..": a tree blocks
                            [True, False, False, False]]    # "@...": out of bounds blocks


def test_scenario_points_are_cell_centres_with_y_up(tmp_path):
    (tmp_path / "m.map.scen").write_text(SCEN)
    rows = bench_movingai.read_scenarios(str(tmp_path / "m.map.scen"), 2, height=3)
    assert [b for b, _, _ in rows] == [0, 1]
    (_, s, g) = rows[0]
    assert s == (1.5, 2.5) and g == (3.5, 0.5)  # (1, 0) is the top row, (3, 2) the bottom one
    assert np.hypot(s[0] - g[0], s[1] - g[1]) > 0


def test_without_the_files_it_says_so_and_exits_0(tmp_path, capsys):
    assert bench_movingai.main(["--dir", str(tmp_path)]) == 0
    assert "not found" in capsys.readouterr().out
