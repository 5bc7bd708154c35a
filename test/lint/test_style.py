"""The standard ament_python lint tests: flake8 and pep257, ROS 2's line length of 99."""
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CHECKED = ("mpa_planner", "test", "benchmarks", "launch", "setup.py")
PATHS = [os.path.join(ROOT, p) for p in CHECKED]


def _linter(module):
    if os.environ.get("MPA_REQUIRE_ROS") == "1":
        return __import__(module, fromlist=["main_with_errors"])
    why = f"{module} is not installed (make setup installs it)"
    return pytest.importorskip(module, reason=why)


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    main_with_errors = _linter("ament_flake8.main").main_with_errors
    rc, errors = main_with_errors(argv=["--linelength", "99", *PATHS])
    assert rc == 0, f"{len(errors)} code style errors:\n" + "\n".join(errors)


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    main = _linter("ament_pep257.main").main
    assert main(argv=PATHS) == 0, "docstring style errors (printed above)"
