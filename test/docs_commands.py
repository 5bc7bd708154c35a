"""
The shell commands and Python blocks of README.md and docs/*.md, as a reader copies them.

Shared by test/core/test_docs.py (what runs without ROS) and test/node/test_docs_ros.py (the ROS
ones). A command is a line of an indented code block (continuation lines joined, the trailing
comment dropped) or an inline one in backticks that starts with a program; a Python block is a
fenced ``python`` block or an indented block of Python statements. Every one must match a rule of
the test that handles it, so a command added to the docs without a test fails.
"""

from __future__ import annotations

import glob
import os
import re
import shlex
from dataclasses import dataclass

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.path.join(ROOT, "..", "shared")
DOCS = ["README.md"] + sorted(os.path.relpath(p, ROOT)
                              for p in glob.glob(os.path.join(ROOT, "docs", "*.md")))
#: the first words of a shell command in the docs
PROGRAMS = ("mpa-planner", "python", "python3", "make", "ros2", "colcon", "rosdep", "mkdir",
            "cd", "source", "bash", "pip", "git")
#: the first words of a Python statement in an indented block
PYTHON_STARTS = ("from ", "import ")


@dataclass(frozen=True)
class Command:
    """One documented shell command: where it is and its words (comment dropped)."""

    where: str
    text: str

    @property
    def words(self) -> list[str]:
        return shlex.split(self.text)


@dataclass(frozen=True)
class PythonBlock:
    """One documented Python block: where it starts and its source."""

    where: str
    source: str


def _indented_blocks(lines):
    """Yield ``(line number, [lines])`` of each 4-space indented block outside fences."""
    fence, block, start = False, [], 0
    for i, line in enumerate(lines + [""]):
        if line.startswith("```"):
            fence = not fence
        after_blank = i == 0 or not lines[i - 1].strip()
        indented = not fence and line.startswith("    ") and (bool(block) or after_blank)
        if indented:
            if not block:
                start = i + 1
            block.append(line[4:])
        elif block:
            yield start, block
            block = []


def _fenced(text: str, lang: str):
    """Yield ``(line number, source)`` of each fenced block of ``lang``."""
    for m in re.finditer(rf"^```{lang}\n(.*?)^```", text, re.S | re.M):
        yield text[:m.start()].count("\n") + 2, m.group(1)


def _without_comment(line: str) -> str:
    """Return a shell line without its trailing comment (a ``#`` after a space, outside quotes)."""
    quote = None
    for k, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (k == 0 or line[k - 1].isspace()):
            return line[:k].strip()
    return line.strip()


def commands_and_blocks():
    """Return ``([Command], [PythonBlock])`` of every doc."""
    cmds, blocks = [], []
    for doc in DOCS:
        with open(os.path.join(ROOT, doc), encoding="utf-8") as f:
            text = f.read()
        lines = text.split("\n")
        for start, src in _fenced(text, "python"):
            blocks.append(PythonBlock(f"{doc}:{start}", src))
        for start, block in _indented_blocks(lines):
            first = block[0].lstrip()
            if first.startswith(PYTHON_STARTS):
                blocks.append(PythonBlock(f"{doc}:{start}", "\n".join(block)))
                continue
            joined, at = "", start
            for k, line in enumerate(block):
                if not joined:
                    at = start + k
                if line.rstrip().endswith("\\"):
                    joined += line.rstrip()[:-1] + " "
                    continue
                joined += line
                text_ = _without_comment(joined.strip())
                joined = ""
                if text_ and text_.split()[0] in PROGRAMS:
                    cmds.append(Command(f"{doc}:{at}", text_))
        for m in re.finditer(r"`((?:mpa-planner|python3?|make|ros2|bash) [^`]+)`", text):
            line = text[:m.start()].count("\n") + 1
            words = m.group(1)
            if "..." in words or "<" in words:  # a pattern, not a command (`plan ... --json`)
                continue
            cmds.append(Command(f"{doc}:{line}", words))
    return cmds, blocks


def unique(items):
    """Return ``items`` without repeats of the same text (the first place kept)."""
    seen, out = set(), []
    for item in items:
        key = getattr(item, "text", None) or item.source
        if key not in seen:
            seen.add(key)
            out.append(item)
    return out


def rule_of(cmd: Command, rules):
    """Return the first ``(pattern, handling)`` of ``rules`` whose pattern matches ``cmd``."""
    for pattern, handling in rules:
        if re.match(pattern, cmd.text):
            return pattern, handling
    return None
