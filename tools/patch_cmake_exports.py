"""Point the ROS wheels' exported CMake files at this interpreter's include directories.

The ros-jazzy-* wheels are built in a manylinux image, and their ``*rosidl_generator_pyExport.cmake``
files name that image's Python and numpy include directories (``/opt/python/cp311-cp311/...``), which do
not exist here; CMake then refuses every target that depends on them ("includes non-existent path").
Rewriting those paths to this interpreter's own directories is all it takes. Idempotent.
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

import numpy

_FOREIGN_PYTHON = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
_FOREIGN_NUMPY = re.compile(
    r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/(?:_core|core)/include"
)


def patch(prefix: Path) -> int:
    """Rewrite the foreign include paths in every CMake file under ``prefix/share``; return files changed."""
    python_include = sysconfig.get_paths()["include"]
    numpy_include = numpy.get_include()
    changed = 0
    for path in (prefix / "share").rglob("*.cmake"):
        text = path.read_text()
        if "/opt/python/" not in text:
            continue
        new = _FOREIGN_NUMPY.sub(numpy_include, _FOREIGN_PYTHON.sub(python_include, text))
        if new != text:
            path.write_text(new)
            changed += 1
    return changed


if __name__ == "__main__":
    prefix = Path(sys.argv[1] if len(sys.argv) > 1 else sys.prefix)
    print(f"patch_cmake_exports: {patch(prefix)} CMake files pointed at {sysconfig.get_paths()['include']}")
