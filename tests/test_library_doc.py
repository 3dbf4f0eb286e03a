"""docs/library.md's example is real: it runs on the core alone and learns, and the core's face exports it."""

from __future__ import annotations

import re
from pathlib import Path

import pi2_ros.core as core

DOC = Path(__file__).resolve().parent.parent / "docs" / "library.md"


def test_every_public_name_of_the_core_exists():
    missing = [name for name in core.__all__ if not hasattr(core, name)]
    assert not missing, f"pi2_ros.core.__all__ names what it does not export: {missing}"


def test_the_library_example_learns_on_the_core_alone(capsys):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert blocks, "docs/library.md has no python example"
    namespace: dict = {}
    exec(compile(blocks[0], str(DOC), "exec"), namespace)  # the doc's own code, as a reader would run it
    curve = namespace["curve"]
    assert len(curve) == 61
    assert curve[-1] < 0.2 * curve[0], f"the example did not learn: {curve[0]} -> {curve[-1]}"
    assert "noiseless cost" in capsys.readouterr().out
    for block in blocks[1:]:  # the later examples go on with the same learner
        exec(compile(block, str(DOC), "exec"), namespace)
    stepped = [line.split() for line in capsys.readouterr().out.splitlines()]
    assert [int(u) for u, _ in stepped] == list(range(60, 120))  # updates() went on where learn() ended
    assert [float(c) for _, c in stepped] == namespace["learner"].curve[61:]
