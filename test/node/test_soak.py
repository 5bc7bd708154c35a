"""
A short Nav2 soak over DDS (benchmarks/soak_nav2.py, about 90 s).

The node under a behaviour tree's load on a warehouse-size costmap that changes every second.

Asserts what the node guarantees its clients (#21): every goal ends, a preempted goal is answered
promptly after the newer one's acceptance, no path enters a lethal cell, memory stays flat after
the warm-up, and SIGINT ends the node within a second with exit code 0 and no traceback. The
figures of a 10-minute run are the benchmark's (README).
"""

import json
import os
import subprocess
import sys

import pytest

from ros_harness import require_ros, ros_env

require_ros()
pytestmark = pytest.mark.slow
nav2 = pytest.importorskip("nav2_msgs.action", reason="nav2_msgs is not installed "
                           "(make setup builds it from ../shared/ros-extras)")

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DURATION, WARMUP = 90.0, 30.0
#: every K-th goal is followed 50 ms later by another, which preempts its plan (plans on this map
#: take longer than that), so that preemptions happen however fast the plans are
PREEMPT_EVERY = 5
#: results kept this long (s), so that the node reaches its steady memory within the warm-up
RESULT_TIMEOUT = 5.0
#: MB the node's RSS floor (sampled at 10 Hz; the least RSS of the last quarter of the samples
#: after the warm-up minus the first quarter's, about 45 s apart) may grow after the warm-up. The
#: floor is what stays allocated between plans: a leak raises it, while a sample swings +-40 MB
#: with the warehouse-size arrays of the plans and costmaps in flight (the quarters' medians
#: moved +52 MB in a CI run whose RSS went 450 -> 416 MB in its last 30 s). A bound above the
#: allocator's steps (13-25 MB), so it catches gross leaks only (#21 measured 116 MB a minute
#: before its fixes). Finished goals kept (rclpy's 900 s: +11 MB in 90 s today) are
#: test_action_results.py's to catch, and #21's 20 MB in 9 minutes the 10-minute benchmark's
#: (README).
RSS_GROWTH = 40.0
#: ms within which a preempted goal is answered after the newer goal's acceptance (the benchmark
#: measures p99 31 ms, max 31 ms over 10 minutes, 72 ms once before; here a loaded CI machine is
#: allowed more)
PREEMPTED_WITHIN = 200.0


@pytest.fixture(scope="module")
def soak(tmp_path_factory):
    out = tmp_path_factory.mktemp("soak") / "soak.json"
    env = ros_env()  # this run's DDS domain
    run = subprocess.run(
        [sys.executable, os.path.join(ROOT, "benchmarks", "soak_nav2.py"),
         "--duration", str(DURATION), "--warmup", str(WARMUP), "--json", str(out),
         "--preempt-every", str(PREEMPT_EVERY),
         "--node-param", f"action_result_timeout:={RESULT_TIMEOUT}"],
        env=env, capture_output=True, text=True, timeout=DURATION + 120)
    assert run.returncode == 0, run.stdout + run.stderr
    with open(out, encoding="utf-8") as f:
        r = json.load(f)
    r["printout"] = run.stdout
    return r


def test_every_goal_ends_and_preempted_ones_are_answered_at_once(soak):
    r = soak
    assert r["sent"] >= DURATION - 2, r["printout"]
    assert r["answered"] == r["sent"] and not r["unanswered"], r["printout"]
    assert r["succeeded"] > 0 and r["succeeded"] + r["preempted"] == r["answered"], r["printout"]
    assert r["preempted"] >= DURATION / PREEMPT_EVERY / 2, r["printout"]
    assert r["preempted_answer_ms"]["max"] <= PREEMPTED_WITHIN, r["printout"]
    assert r["lethal_paths"] == 0, r["printout"]


def test_memory_stays_flat_after_the_warm_up(soak):
    assert soak["rss_floor_growth_after_warmup_mb"] <= RSS_GROWTH, soak["printout"]


def test_sigint_ends_the_node_within_a_second_cleanly(soak):
    r = soak
    assert r["exit_s"] <= 1.0 and r["exit_code"] == 0, r["printout"]
    assert not r["traceback"], "\n".join(r["node_log_tail"])
