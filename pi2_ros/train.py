"""``pi2 train``: the project's launcher (``ros2 launch`` is not installable from PyPI).

Starts N executor processes (``pi2_ros executor`` with the run's task) and one learner process through the
same ``ros2 run`` entry points a user would start by hand (resolved on the ament prefix), hands the learner
only the parameters the user gave (a params file, then the options: the learner resolves the rest itself,
as under ``ros2 run``), passes its progress through, and stops every process it started, by its own
process group, when the learner ends or on Ctrl-C; if ``pi2 train`` itself is killed (SIGKILL included),
its processes end with it (:mod:`pi2_ros.processes`). Every run gets a fresh run key (a 0600 file in the log
folder) that the learner and the executors sign with (docs/security.md). Exits with the learner's exit code
(non-zero if training failed). ``pi2_ros/launch/train.launch.py`` starts the same for users with a full
ROS 2 install.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", help="task to learn, any installed one (default: the params file's, else "
                                       "viapoint)")
    parser.add_argument("--task-params", metavar="JSON", help='task parameters, e.g. \'{"n_dofs": 10}\'')
    parser.add_argument("--dofs", type=int, help="the task's n_dofs parameter (via-point arm: links)")
    parser.add_argument("--executors", type=int, default=1, help="executor processes to start (default 1)")
    parser.add_argument("--updates", type=int, help="parameter updates (default: the task's recommendation)")
    parser.add_argument("--seed", type=int, help="random seed of the run")
    parser.add_argument("--algo", help="updater name (default pi2)")
    parser.add_argument("--sigma", type=float, nargs="+",
                        help="exploration noise std: one for every DOF or one per DOF (default: the task's "
                             "recommendation for the updater and DOF count)")
    parser.add_argument("--run-id", help="name of the run (default: a fresh id)")
    parser.add_argument("--params-file", type=Path,
                        help="learner parameters YAML (ros2 run's --params-file; the options above win)")
    parser.add_argument("--bag", type=Path, help="record the run to this rosbag2 folder")
    parser.add_argument("--resume", type=Path, metavar="BAG",
                        help="continue the run recorded in BAG (its task and configuration; the other "
                             "options set only executors and logs); records to --bag (default: BAG-resumed)")
    parser.add_argument("--log-dir", type=Path, help="where the executors' logs go (default: a temp dir)")
    parser.add_argument("--key-file", type=Path, metavar="FILE",
                        help="run key the learner and the executors sign with (docs/security.md); default: a "
                             "fresh one for this run in the log folder, or, with --executors 0, this host's "
                             "default key ($ROS_HOME/pi2/run.key), which executors started by hand use")
    parser.add_argument("--enclave", metavar="PATH",
                        help="SROS2 enclave prefix, e.g. /pi2: the learner runs in PATH/learner, the "
                             "executors in PATH/executor (docs/security.md)")
    hosts = parser.add_argument_group("executors on other hosts (docs/multi-host.md)")
    hosts.add_argument("--min-executors", type=int, metavar="N",
                       help="executors to wait for before training, counting those started on other hosts "
                            "(default: --executors, at least 1); --executors 0 starts the learner alone")
    hosts.add_argument("--discovery-server", metavar="ADDRESS[:PORT]",
                       help="discover through the Fast DDS discovery server at this address instead of "
                            "multicast: sets ROS_DISCOVERY_SERVER for every process started here")
    hosts.add_argument("--start-discovery-server", action="store_true",
                       help="also run that discovery server here, listening on ADDRESS:PORT")


def learner_parameters(args: argparse.Namespace) -> dict[str, Any]:
    """The learner's ROS parameters: the params file's, then the command line's; only what the user set.

    Everything left out is resolved by the learner node (:func:`pi2_ros.config.resolve`), exactly as for
    ``ros2 run pi2_ros learner``.
    """
    from pi2_ros.learner_node import PARAMS

    params: dict[str, Any] = {}
    if args.params_file is not None:
        try:
            doc = yaml.safe_load(Path(args.params_file).read_text()) or {}
            params = dict(doc["pi2_learner"]["ros__parameters"])
        except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
            raise SystemExit(
                f"pi2 train: cannot read learner parameters from {args.params_file}: {exc}") from exc
        unknown = set(params) - {p.name for p in PARAMS}
        if unknown:
            raise SystemExit(f"pi2 train: {args.params_file}: unknown learner parameters {sorted(unknown)}")
    if args.task is not None:
        params["task"] = args.task
    if args.task_params is not None or args.dofs is not None:
        try:
            task_params = json.loads(args.task_params or params.get("task_params") or "{}")
        except json.JSONDecodeError as exc:
            raise SystemExit(f"pi2 train: --task-params is not JSON: {exc}") from exc
        if not isinstance(task_params, dict):
            raise SystemExit("pi2 train: --task-params must be a JSON object")
        if args.dofs is not None:
            task_params["n_dofs"] = args.dofs
        params["task_params"] = json.dumps(task_params, sort_keys=True)
    if args.sigma is not None:
        params["sigma"] = [float(s) for s in args.sigma]
    for flag, name in (("updates", "n_updates"), ("seed", "seed"), ("algo", "algorithm"),
                       ("run_id", "run_id")):
        value = getattr(args, flag)
        if value is not None:
            params[name] = value
    wanted = getattr(args, "min_executors", None)
    params["min_executors"] = max(1, args.executors if wanted is None else wanted)
    if args.bag is not None:
        params["bag"] = str(args.bag)
    return params


def resolved_config(params: dict[str, Any]) -> Any:
    """The run the learner will build from ``params`` (SystemExit with the reason if it cannot)."""
    from pi2_ros.learner_node import run_config_from_parameters
    from pi2_ros.parameters import ParameterError

    try:
        return run_config_from_parameters(params)
    except ParameterError as exc:
        raise SystemExit(f"pi2 train: {exc}") from exc


def run_key_file(args: argparse.Namespace, log_dir: Path) -> Path:
    """The run key file (``--key-file``; else a fresh key in ``log_dir``, or with ``--executors 0`` the
    host's default key, the one nodes started by hand on this host use)."""
    from pi2_ros.signing import KeyFileError, create_key_file, default_key_path, load_key

    path = args.key_file
    if path is None and args.executors == 0:
        path = default_key_path()
    if path is None:
        path = log_dir / "run.key"
        path.unlink(missing_ok=True)  # a log folder used again: a new run, a new key
        create_key_file(path)
    try:
        load_key("" if path == default_key_path() else path)  # created if it is the default and missing
    except KeyFileError as exc:
        raise SystemExit(f"pi2 train: --key-file: {exc}") from exc
    return path


def enclave_args(prefix: str | None, role: str) -> list[str]:
    """``--enclave PREFIX/ROLE`` for a node's --ros-args (none without a prefix); the roles are the enclaves
    of the shipped SROS2 policy (pi2_ros/security/policy.xml)."""
    if not prefix:
        return []
    return ["--enclave", f"{prefix.rstrip('/')}/{role}"]


def run(args: argparse.Namespace) -> int:
    from pi2_ros.processes import NodeProcess, ros2_run_path

    if args.executors < 0:
        raise SystemExit("pi2 train: --executors must be >= 0")
    if args.resume is not None:  # the recorded run decides task and configuration (recording/resume.py)
        from pi2_ros.recording.reader import BagError
        from pi2_ros.recording.resume import default_bag
        from pi2_ros.recording.run import load_run

        try:  # checks the bag and its configuration before anything starts
            args.task = load_run(args.resume, topics=()).run_info.task
        except BagError as exc:
            raise SystemExit(f"pi2 train: --resume: {exc}") from exc
        from pi2_ros.tasks import task_spec

        try:  # a name from the bag picks a registered task, never a file
            task_spec(args.task)
        except ValueError as exc:
            raise SystemExit(f"pi2 train: --resume: {args.resume}: the recorded task: {exc}") from exc
        args.bag = args.bag or default_bag(args.resume)
        print(f"pi2 train: resuming {args.resume}, recording to {args.bag}", flush=True)
    if args.bag is not None:  # before anything starts: a bag that cannot be written fails now, in one line
        from pi2_ros.parameters import ParameterError
        from pi2_ros.recording.recorder import check_bag_path

        try:
            check_bag_path(args.bag)
        except ParameterError as exc:
            raise SystemExit(f"pi2 train: --bag: {exc}") from exc
    if args.enclave is not None and not args.enclave.startswith("/"):
        raise SystemExit(f"pi2 train: --enclave must be an absolute path such as /pi2, got {args.enclave!r}")
    params = learner_parameters(args)
    if args.resume is not None:
        params["resume_from"] = str(args.resume)
    else:  # fail here, before any process starts, on what the learner would refuse
        args.task = resolved_config(params).task
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    log_dir = args.log_dir or Path(tempfile.mkdtemp(prefix="pi2-train-"))
    log_dir.mkdir(parents=True, exist_ok=True)
    key_file = run_key_file(args, log_dir)
    params["key_file"] = str(key_file)
    params_file = log_dir / "learner_params.yaml"
    params_file.write_text(yaml.safe_dump({"pi2_learner": {"ros__parameters": params}}, sort_keys=False))
    started: list[NodeProcess] = []
    interrupted = False

    def _interrupt(signum: int, frame: object) -> None:
        nonlocal interrupted
        interrupted = True

    previous = signal.signal(signal.SIGINT, _interrupt)
    previous_term = signal.signal(signal.SIGTERM, _interrupt)
    try:
        started += _discovery_server(args, log_dir)
        for i in range(args.executors):
            executor_id = f"executor_{i}_{os.getpid()}"
            argv = [str(ros2_run_path("pi2_ros", "executor")), "--ros-args", "-p", f"task:={args.task}",
                    "-p", f"executor_id:={executor_id}", "-p", f"key_file:={key_file}",
                    *enclave_args(args.enclave, "executor")]
            started.append(NodeProcess(f"executor_{i}", argv, log_path=log_dir / f"executor_{i}.log"))
        print(f"pi2 train: {args.executors} x pi2_ros/executor for task {args.task}, logs in {log_dir}; run "
              f"key {key_file} (an executor started by hand joins with -p key_file:={key_file})", flush=True)
        argv = [str(ros2_run_path("pi2_ros", "learner")), "--ros-args", "--params-file", str(params_file),
                *enclave_args(args.enclave, "learner")]
        learner = NodeProcess("learner", argv)
        started.append(learner)
        warned = False
        while learner.alive() and not interrupted:
            if not warned and not any(p.alive() for p in started[:-1]):
                warned = True
                print(f"pi2 train: every executor exited; see {log_dir}", file=sys.stderr)
            time.sleep(0.1)
        if interrupted:
            print("pi2 train: interrupted, stopping", file=sys.stderr)
            learner.stop()
            return 130
        code = learner.wait()
        if code != 0:
            print(f"pi2 train: training failed (learner exit code {code}); logs in {log_dir}",
                  file=sys.stderr)
        return code
    finally:
        for p in reversed(started):
            p.stop()
        signal.signal(signal.SIGINT, previous)
        signal.signal(signal.SIGTERM, previous_term)


def _discovery_server(args: argparse.Namespace, log_dir: Path) -> list[Any]:
    """With ``--discovery-server``: point every process started from here at it (ROS_DISCOVERY_SERVER),
    and with ``--start-discovery-server`` start it; returns the server's process, if started."""
    if args.discovery_server is None:
        if args.start_discovery_server:
            raise SystemExit("pi2 train: --start-discovery-server needs --discovery-server ADDRESS:PORT")
        return []
    from pi2_ros.discovery import parse_address, server_command
    from pi2_ros.processes import NodeProcess

    try:
        address, port = parse_address(args.discovery_server)
    except ValueError as exc:
        raise SystemExit(f"pi2 train: --discovery-server: {exc}") from exc
    os.environ["ROS_DISCOVERY_SERVER"] = f"{address}:{port}"
    if not args.start_discovery_server:
        return []
    argv, env = server_command(address, port)
    server = NodeProcess("discovery_server", argv, log_path=log_dir / "discovery_server.log", env=env)
    if not server.wait_for_output("Server is running", 30):
        out = server.output()
        server.stop()
        raise SystemExit(f"pi2 train: the discovery server on {address}:{port} did not start: {out[-1000:]}")
    print(f"pi2 train: discovery server on {address}:{port}", flush=True)
    return [server]
