"""``pi2 replay BAG``: publish a recorded run again, or ``--rerun`` its roll-outs and compare the costs.

Publishing works like ``ros2 bag play``: every recorded message (of ``--topics``, default all) goes out on
its topic with the QoS it was recorded with, as the recorded CDR bytes (rclpy publishers accept serialized
messages), at the recorded pace divided by ``--rate``, once or ``--loop``. Any ROS tool, a plotter or a
freshly started learner can consume it. Before the end every reliable publisher waits until its
subscribers acknowledged everything.

``--rerun`` executes the recorded parameter samples again, in process: each accepted roll-out's request
(theta + noise, task seed) is rebuilt by the contract, run on the task from the registry
(:func:`pi2_ros.tasks.make_task` + :func:`pi2_ros.core.task.run_rollout`), and its state and terminal costs
are compared bit for bit with the recorded result. The simulators are deterministic: all must match. Exit
code 0 if they do, 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="bag folder")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor (2: twice as fast)")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics")
    parser.add_argument("--loop", action="store_true", help="play again and again until Ctrl-C")
    parser.add_argument("--delay", type=float, default=0.0, help="seconds to wait before playing")
    parser.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="SECONDS",
                        help="wait up to SECONDS until every topic has a subscriber before playing")
    parser.add_argument("--rerun", action="store_true",
                        help="execute the recorded roll-outs again in process and compare their costs")
    parser.add_argument("--quiet", action="store_true", help="--rerun: print mismatches and the summary only")


# --- rerun ------------------------------------------------------------------------------------------------


def rerun(path: str, out: Any = None, quiet: bool = False) -> tuple[int, int]:
    """Execute every accepted roll-out of the bag again; returns (matching, total). Raises BagError."""
    out = sys.stdout if out is None else out
    import json

    import numpy as np

    from pi2_ros.contract import ContractError, DmpDefinitions, request_from_msg
    from pi2_ros.core.task import run_rollout
    from pi2_ros.recording.reader import BagError
    from pi2_ros.recording.run import check_config, load_run
    from pi2_ros.tasks import make_task

    run = load_run(path, topics=("/pi2/rollout_requests", "/pi2/rollout_results"))
    accepted = run.accepted()
    tasks: dict[tuple[str, str], Any] = {}
    definitions = DmpDefinitions()
    same = 0
    info = run.run_info
    print(f"rerunning {len(accepted)} roll-outs of run {info.run_id} ({info.task}) in process", file=out)
    for (update, index), (req_msg, res_msg) in accepted.items():
        try:  # a recorded request is checked as an executor checks it, its task as the run's configuration
            request, context = request_from_msg(req_msg, definitions)
            key = (context.task, json.dumps(context.task_params, sort_keys=True))
            if key not in tasks:
                check_config(context.task, {"task_params": context.task_params})
                tasks[key] = make_task(context.task, context.task_params)
        except (ContractError, ValueError) as exc:
            raise BagError(f"{run.path}: the recorded request of update {update}, roll-out {index} cannot be "
                           f"rerun: {exc}") from exc
        result = run_rollout(tasks[key], request)
        recorded_q = np.asarray(res_msg.state_costs, dtype=float)
        recorded_phi = float(res_msg.terminal_cost)
        q = np.asarray(result.state_costs, dtype=float)
        match = (result.ok and q.shape == recorded_q.shape and q.tobytes() == recorded_q.tobytes()
                 and np.float64(result.terminal_cost).tobytes() == np.float64(recorded_phi).tobytes())
        what = "evaluation" if index < 0 else f"roll-out {index}"
        cost = float(recorded_q.sum() + recorded_phi)
        if match:
            same += 1
            if not quiet:
                print(f"  update {update:4d} {what:>12}: match     (state + terminal cost {cost:.17g})",
                      file=out)
        else:
            if not result.ok:
                detail = f"the re-run failed: {result.message}"
            elif q.shape != recorded_q.shape:
                detail = f"{q.size} state costs, recorded {recorded_q.size}"
            else:
                detail = (f"max |dq| {float(np.max(np.abs(q - recorded_q))):.3g}, "
                          f"d phi {result.terminal_cost - recorded_phi:.3g}")
            print(f"  update {update:4d} {what:>12}: MISMATCH  ({detail})", file=out)
    verdict = "all match bit for bit" if same == len(accepted) else f"{len(accepted) - same} DIFFER"
    print(f"{same}/{len(accepted)} roll-outs reproduce their recorded costs: {verdict}", file=out)
    return same, len(accepted)


# --- publish ----------------------------------------------------------------------------------------------


def _publishers(node: Any, bag: Any, topics: list[str]) -> dict[str, Any]:
    from pi2_ros.recording.types import message_class, qos_from_rosbags, topic_qos

    pubs = {}
    for name in topics:
        t = bag.topics[name]
        qos = qos_from_rosbags(t.qos[0]) if t.qos else topic_qos(name)
        if qos is None:
            from rclpy.qos import QoSProfile

            qos = QoSProfile(depth=10)
        pubs[name] = node.create_publisher(message_class(t.msgtype), name, qos)
    return pubs


def play(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import ReliabilityPolicy

    from pi2_ros.recording.reader import open_bag
    from pi2_ros.recording.run import load_run

    if args.rate <= 0:
        print("pi2 replay: --rate must be > 0", file=sys.stderr)
        return 2
    load_run(args.path, topics=())  # the bag and its run are valid: nothing damaged is played
    bag = open_bag(args.path)
    topics = list(bag.topics) if not args.topics else args.topics
    unknown = [t for t in topics if t not in bag.topics]
    if unknown:
        bag.close()
        print(f"pi2 replay: {bag.path} has no topic {', '.join(unknown)}; it has {', '.join(bag.topics)}",
              file=sys.stderr)
        return 2
    rclpy.init(args=["pi2_replay"])
    node = rclpy.create_node("pi2_replay")
    sent = 0
    try:
        pubs = _publishers(node, bag, topics)
        if args.wait_for_subscribers > 0:
            deadline = time.monotonic() + args.wait_for_subscribers
            while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in pubs.values()):
                time.sleep(0.02)
            lonely = [t for t, p in pubs.items() if p.get_subscription_count() == 0]
            if lonely:
                print(f"pi2 replay: no subscriber on {', '.join(lonely)} after "
                      f"{args.wait_for_subscribers:g} s; playing anyway", file=sys.stderr)
        if args.delay > 0:
            time.sleep(args.delay)
        print(f"pi2 replay: {bag.path}: {', '.join(topics)} at rate {args.rate:g}"
              f"{' (loop)' if args.loop else ''}", flush=True)
        while True:
            t0 = time.monotonic()
            first = None
            for m in bag.raw(topics):
                first = m.timestamp if first is None else first
                wait = t0 + (m.timestamp - first) / 1e9 / args.rate - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                pubs[m.topic].publish(m.data)
                sent += 1
            if not args.loop:
                break
        for name, pub in pubs.items():
            if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE and pub.get_subscription_count():
                if not pub.wait_for_all_acked(Duration(seconds=10)):
                    print(f"pi2 replay: {name}: not every subscriber acknowledged within 10 s",
                          file=sys.stderr)
        print(f"pi2 replay: published {sent} messages", flush=True)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        print(f"pi2 replay: interrupted after {sent} messages", file=sys.stderr)
        return 130
    finally:
        bag.close()
        node.destroy_node()
        rclpy.try_shutdown()


def run(args: argparse.Namespace) -> int:
    from pi2_ros.recording.reader import BagError

    try:
        if args.rerun:
            same, total = rerun(args.path, quiet=args.quiet)
            return 0 if same == total else 1
        return play(args)
    except BagError as exc:
        print(f"pi2 replay: {exc}", file=sys.stderr)
        return 1
