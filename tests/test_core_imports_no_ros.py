"""pi2_ros.core and pi2_sim.viapoint must import without ROS: rclpy is made unimportable in a subprocess."""

import pkgutil
import subprocess
import sys
from pathlib import Path

import pi2_ros.core

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = r"""
import importlib, sys

class _BlockROS:
    # A meta-path finder that refuses every ROS module, as if ROS were not installed.
    def find_spec(self, name, path=None, target=None):
        root = name.split(".")[0]
        if root in ("rclpy", "rosidl_runtime_py", "rosbag2_py") or root.startswith("rosidl"):
            raise ImportError(f"{name} blocked by test")
        return None

sys.meta_path.insert(0, _BlockROS())
for mod in sys.argv[1:]:
    importlib.import_module(mod)
loaded = sorted(m for m in sys.modules if m.split(".")[0] == "rclpy" or m.startswith("rosidl"))
assert not loaded, loaded
print("ok")
"""


def core_modules():
    names = [f"pi2_ros.core.{m.name}" for m in pkgutil.iter_modules(pi2_ros.core.__path__)]
    return ["pi2_ros.core", *names, "pi2_ros.config", "pi2_ros.tasks", "pi2_ros.recommended", "pi2_sim.tasks",
            "pi2_sim.viapoint", "pi2_ros.bench.viapoint"]


def test_core_imports_without_ros():
    mods = core_modules()
    assert "pi2_ros.core.pi2" in mods and "pi2_ros.core.learner" in mods
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT, *mods],
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
