"""docs/tutorial.md runs as written: every ``$`` command of its console blocks, in order, in a
fresh folder, and each prints the lines shown under it (``...`` matches anything)."""

import re
import shlex
import subprocess
from pathlib import Path

import pytest

from rig.cli import main

ROOT = Path(__file__).resolve().parents[3]
TUTORIAL = ROOT / "docs" / "tutorial.md"


def steps(text: str) -> list[tuple[str, list[str]]]:
    """(command, the output lines shown under it) for every ``$`` line of the console blocks."""
    out = []
    for block in re.findall(r"```console\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            if line.startswith("$ "):
                out.append((line[2:], []))
            elif out:
                out[-1][1].append(line)
    return out


def shown_in(expected: list[str], printed: list[str]) -> str | None:
    """None when the expected lines appear in order among the printed ones, else the first missing."""
    rest = iter(printed)
    for line in expected:
        pattern = re.compile(re.escape(line).replace(re.escape("..."), ".*"))
        if not any(pattern.fullmatch(p) for p in rest):
            return line
    return None


def test_the_tutorial_has_commands():
    commands = [c for c, _ in steps(TUTORIAL.read_text())]
    assert sum(c.startswith("rig ") for c in commands) >= 9
    assert any(c.startswith("rig part from-kicad") for c in commands)
    assert any(c.startswith("rig import") for c in commands)
    assert commands[-1].startswith("rig report")


def test_matching_needs_every_line_in_order():
    assert shown_in(["a ... c", "d"], ["x", "a b c", "d"]) is None
    assert shown_in(["d", "a b c"], ["a b c", "d"]) == "a b c"
    assert shown_in(["1.2..."], ["1.3"]) == "1.2..."


@pytest.mark.render
def test_the_tutorial_runs_as_written(tmp_path, monkeypatch, capsys):
    (tmp_path / "tests").symlink_to(ROOT / "tests")  # its footprint, by the path the page gives
    monkeypatch.chdir(tmp_path)
    for command, expected in steps(TUTORIAL.read_text()):
        if command.startswith("rig "):
            rc = main(shlex.split(command)[1:])
            captured = capsys.readouterr()
            printed = (captured.out + captured.err).splitlines()
        else:
            done = subprocess.run(command, shell=True, cwd=tmp_path, capture_output=True, text=True)
            rc, printed = done.returncode, (done.stdout + done.stderr).splitlines()
        failing = any(line.startswith("rig: error: ") for line in expected)
        assert rc == (2 if failing else 0), (command, printed)
        missing = shown_in(expected, printed)
        assert missing is None, f"{command}\nshown: {missing}\nprinted:\n" + "\n".join(printed)
    assert (tmp_path / "outputs/tutorial/camera-set/report.html").is_file()
