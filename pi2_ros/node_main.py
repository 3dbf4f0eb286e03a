"""The one ``main()`` every node of this project shares: --help, rclpy init, spin, clean shutdown.

A node started by a process that it must end with (``pi2 train``: :mod:`pi2_ros.processes`) watches that
process. Ctrl-C (SIGINT) and SIGTERM reach rclpy as ``KeyboardInterrupt`` / ``ExternalShutdownException``;
both end the node cleanly with exit code 0. A :class:`~pi2_ros.parameters.ParameterError` at start-up ends it
with a message naming the parameter and exit code 2.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

from pi2_ros.parameters import Param, ParameterError, help_text

__all__ = ["run_node"]


def run_node(
    make_node: Callable[[], Any],
    executable: str,
    description: str,
    params: Sequence[Param],
    argv: Sequence[str] | None = None,
) -> int:
    """Run the node built by ``make_node`` until it finishes, is interrupted, or fails.

    A node with a job that ends (the learner: a training run) has a ``run() -> int`` method, which is
    called instead of spinning; its return value is the exit code. Other nodes spin until stopped.
    """
    argv = list(sys.argv if argv is None else argv)
    user_args = argv[1 : argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if "-h" in user_args or "--help" in user_args:
        print(help_text(executable, description, params))
        return 0
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.impl.implementation_singleton import rclpy_implementation

    from pi2_ros.processes import watch_parent

    rcl_error = rclpy_implementation.RCLError
    try:
        rclpy.init(args=argv)
    except RuntimeError as exc:  # rcl refuses the command line (rclpy's RCLError is a RuntimeError)
        if "SECURITY" in str(exc):  # security enabled without this enclave's files: one line, no traceback
            print(f"{executable}: cannot start: {exc}", file=sys.stderr)
            return 1
        hint = ""
        if "parameter override" in str(exc):
            hint = (" (a JSON value such as task_params must reach ROS as one quoted text: "
                    "-p \"task_params:='{\\\"n_dofs\\\": 2}'\")")
        print(f"{executable}: cannot parse the ROS arguments: {exc}{hint}", file=sys.stderr)
        return 2
    watch_parent()  # started by pi2 train (or a test): end with it, however it ends
    node = None
    try:
        try:
            node = make_node()
        except rcl_error as exc:
            print(f"{executable}: cannot start: {exc}", file=sys.stderr)
            return 1
        if hasattr(node, "run"):
            return int(node.run() or 0)
        rclpy.spin(node)
        return 0
    except ParameterError as exc:
        print(f"{executable}: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except Exception:
        # Ctrl-C/SIGTERM shut the context down under a callback that was about to publish: that is a clean
        # stop, not a crash. Anything raised while the context is still valid is a real error.
        if rclpy.ok():
            raise
        return 0
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
