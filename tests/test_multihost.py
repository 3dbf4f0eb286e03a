"""Training across hosts: a learner host and executor hosts as network namespaces on a bridge.

Each host is a namespace with one veth on a Linux bridge (198.18.0.0/24, no route out, a multicast route),
Fast DDS on UDPv4 only (no shared memory between hosts), discovery range SUBNET; every node process runs
inside its host (``ip netns exec``). What the tests do to a link (:mod:`pi2_ros.bench.netns`) happens in
the switch: a bridge port taken down is a partition. Everything is removed at the end of each test,
pass or fail. Skipped where namespaces cannot be made (not root, no iproute2).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest
import yaml

pytest.importorskip("rclpy")
from rosprocs import node_argv, write_learner_params
from test_training_ros import RUN, in_process_curve

from pi2_ros.bench import netns
from pi2_ros.recording.reader import open_bag
from pi2_ros.topics import REQUEST_BATCHES, RESULT_BATCHES, UPDATES

CONFIG_DIR = Path(__file__).resolve().parent.parent / "pi2_ros" / "config"

REASON = netns.unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"cannot emulate hosts here: {REASON}")


@pytest.fixture
def network():
    """Makes :class:`~pi2_ros.bench.netns.Network` s; afterwards stops their processes and removes their
    namespaces, whatever the test did, and checks that none is left."""
    made: list[netns.Network] = []

    def make(hosts: list[str], multicast: bool = True) -> netns.Network:
        made.append(netns.Network(hosts, multicast=multicast))
        return made[-1]

    try:
        yield make
    finally:
        for net in made:
            net.close()
        ours = tuple(f"{netns.PREFIX}-{net.tag}-" for net in made)
        left = [n for n in netns.namespaces() if n.startswith(ours)]
        assert not left, f"namespaces left behind: {left}"


def start_node(net: netns.Network, host: str, name: str, entry: str, ros_args: list[str], tmp_path: Path):
    return net.start(host, name, node_argv(entry, ros_args), log_path=tmp_path / f"{name}.log")


def start_executor(net: netns.Network, host: str, tmp_path: Path, entry: str = "arm_sim"):
    return start_node(net, host, host, entry, ["-p", f"executor_id:={host}", "-p", "heartbeat_period:=0.2"],
                      tmp_path)


def start_learner(net: netns.Network, tmp_path: Path, **params):
    path = write_learner_params(tmp_path / "learner.yaml", **params)
    return start_node(net, "learner", "learner", "learner", ["--params-file", str(path)], tmp_path)


def wait_for_count(proc, text: str, count: int, timeout: float) -> None:
    """Poll ``proc``'s log until ``text`` appears ``count`` times (fails with the log if not)."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.output().count(text) >= count:
            return
        if not proc.alive():
            break
        time.sleep(0.02)
    raise AssertionError(f"{text!r} not seen {count} times in {proc.name}'s log:\n{proc.output()[-4000:]}")


def bag_updates(path: Path) -> list:
    with open_bag(path) as bag:
        return [m for _, _, m in bag.messages([UPDATES])]


def served(log: str) -> dict[str, int]:
    found = re.search(r"roll-outs per executor (\{[^}]*\})", log)
    assert found, log[-3000:]
    return json.loads(found.group(1).replace("'", '"'))


def test_arm_across_hosts_through_partitions(network, tmp_path):
    """Partitions in the middle of updates, each gated on what the learner says, so that the run's speed
    decides nothing: exec1 cut off (its roll-outs go to exec2); then the learner cut off from every
    executor (it says what it waits for); then the learner back with only exec1 reachable: exec1 rejoins
    and does the work; then exec2 back. The curve is identical and stale results are not counted."""
    net = network(["learner", "exec1", "exec2"])
    bag = tmp_path / "bag"
    params = {**RUN, "n_updates": 60, "min_executors": 2, "bag": str(bag)}
    learner = start_learner(net, tmp_path, **params)
    start_executor(net, "exec1", tmp_path)
    start_executor(net, "exec2", tmp_path)
    wait_for_count(learner, "update 3/", 1, 120)
    net.link("exec1", up=False)
    wait_for_count(learner, "executor exec1 died; reissuing", 1, 60)
    net.link("learner", up=False)
    wait_for_count(learner, "waiting up to 30 s for an executor of task 'viapoint'", 1, 60)
    net.link("exec1", up=True)
    net.link("exec2", up=False)
    net.link("learner", up=True)
    wait_for_count(learner, "executor exec1 joined", 2, 60)
    net.link("exec2", up=True)
    assert learner.wait(300) == 0, learner.output()[-4000:]
    out = learner.output()
    curve, _ = in_process_curve(**params)
    updates = bag_updates(bag)
    assert [u.noiseless_cost for u in updates] == curve[1:], "across hosts the curve must be bit-identical"
    # every roll-out counted once: the stale answers exec1 sent for requests already reissued and answered
    # (delivered when its link came back) were dropped
    counts = served(out)
    assert sum(counts.values()) == updates[-1].rollouts_total + 1 + params["n_updates"], (counts, out[-2000:])
    with open_bag(bag) as b:
        batches = [(t, m) for t, _, m in b.messages([REQUEST_BATCHES, RESULT_BATCHES])]
    reissued = [i for i, (t, m) in enumerate(batches) if t == REQUEST_BATCHES
                and any(r.attempt > 0 for r in m.requests)]
    assert reissued, "nothing was reissued: the partition did not land mid-update"
    assert all(r.executor_id == "exec2" for r in batches[reissued[0]][1].requests)
    # the learner came back to exec1 alone: exec1 was asked again and its answers were taken
    after = batches[reissued[-1]:]
    asked = {(r.update, r.rollout) for t, m in after if t == REQUEST_BATCHES for r in m.requests
             if r.executor_id == "exec1"}
    answered = {(r.update, r.rollout) for t, m in after if t == RESULT_BATCHES for r in m.results
                if r.executor_id == "exec1"}
    assert asked & answered, "exec1 got no work after rejoining"


def test_learner_cut_off_longer_than_its_wait_fails_clearly_with_a_valid_bag(network, tmp_path):
    net = network(["learner", "exec1"])
    bag = tmp_path / "bag"
    # an exponential schedule does not depend on n_updates: the run's curve so far is that of a shorter run
    params = {**RUN, "n_updates": 100_000, "schedule": "exponential", "executor_wait": 3.0, "bag": str(bag)}
    learner = start_learner(net, tmp_path, **params)
    start_executor(net, "exec1", tmp_path)
    wait_for_count(learner, "update 3/", 1, 120)
    net.link("learner", up=False)
    assert learner.wait(120) == 1, learner.output()[-4000:]
    out = learner.output()
    assert "waiting up to 3 s for an executor of task 'viapoint'" in out
    assert "training failed: no live executor for task 'viapoint' within 3 s" in out
    updates = bag_updates(bag)  # the bag is complete and valid (open_bag checks it)
    assert len(updates) >= 3
    curve, _ = in_process_curve(**{**params, "n_updates": len(updates)})
    assert [u.noiseless_cost for u in updates] == curve[1:]


def dog_parameters(**changes) -> dict:
    params = yaml.safe_load((CONFIG_DIR / "dog.yaml").read_text())["pi2_learner"]["ros__parameters"]
    return {**params, "run_id": "dog-hosts", "rollout_timeout": 120.0, "executor_wait": 120.0, **changes}


@pytest.mark.timeout(600)
def test_dog_across_hosts_equals_single_host(network, tmp_path):
    pytest.importorskip("pybullet")
    net = network(["learner", "dog1"])
    bag = tmp_path / "bag"
    # a short run (one update of 4 roll-outs): the dog's roll-outs are what costs time here
    params = dog_parameters(n_updates=1, n_rollouts=4, n_reuse=2, bag=str(bag))
    learner = start_learner(net, tmp_path, **params)
    start_executor(net, "dog1", tmp_path, "dog_sim")
    assert learner.wait(500) == 0, learner.output()[-4000:]
    curve, _ = in_process_curve(**{**params, "bag": ""})
    assert [u.noiseless_cost for u in bag_updates(bag)] == curve[1:]


def test_training_across_hosts_without_multicast_through_the_discovery_server(network, tmp_path):
    """The bridge drops multicast; ``pi2 train --discovery-server ... --start-discovery-server`` on the
    learner host, executors on two other hosts pointed at it with ROS_DISCOVERY_SERVER."""
    net = network(["learner", "exec1", "exec2"], multicast=False)
    server = f"{net.hosts['learner'].address}:11811"
    bag = tmp_path / "bag"
    argv = ["--task", "viapoint", "--dofs", "2", "--updates", "8", "--seed", "3", "--run-id", "ds",
            "--executors", "0", "--min-executors", "2", "--discovery-server", server,
            "--start-discovery-server", "--bag", str(bag), "--log-dir", str(tmp_path / "train")]
    train = net.start("learner", "train", [str(Path(sys.prefix) / "bin" / "pi2"), "train", *argv],
                      log_path=tmp_path / "train.log")
    for host in ("exec1", "exec2"):
        net.start(host, host, node_argv("arm_sim", ["-p", f"executor_id:={host}"]),
                  log_path=tmp_path / f"{host}.log", env={"ROS_DISCOVERY_SERVER": server})
    assert train.wait(300) == 0, train.output()[-4000:]
    # the bridge does drop multicast: a datagram to the DDS discovery group is counted as dropped
    probe = ("import socket; "
             "socket.socket(socket.AF_INET, socket.SOCK_DGRAM).sendto(b'x', ('239.255.0.1', 7400))")
    before = net.multicast_dropped()
    assert net.start("exec1", "probe", [sys.executable, "-c", probe]).wait(60) == 0
    assert net.multicast_dropped() > before, "the bridge let multicast through: the test proves nothing"
    assert set(served(train.output())) == {"exec1", "exec2"}
    import argparse

    from pi2_ros.train import add_arguments, learner_parameters

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    params = learner_parameters(parser.parse_args(argv))
    curve, _ = in_process_curve(**{**params, "bag": ""})
    assert [u.noiseless_cost for u in bag_updates(bag)] == curve[1:]


def test_a_farm_of_executor_hosts_serves_concurrent_runs_each_as_alone():
    """Three runs at once (learners on the learner host) over two executor hosts: every run's curve is
    the one it has alone, in-process, and both hosts served every run."""
    import argparse

    from pi2_ros.bench import viapoint
    from pi2_ros.bench.farm import Farm

    parser = argparse.ArgumentParser()
    viapoint.add_arguments(parser)
    jobs = viapoint.make_jobs(parser.parse_args(["--dofs", "2", "--seeds", "3", "--updates", "10"]), ["pi2"])
    with Farm("viapoint", 2, hosts=True) as farm:
        outs = farm.run("pi2_ros.bench.viapoint:run_one", [[job] for job in jobs],
                        [job["config"]["task_params"] for job in jobs])
        ids = farm.executor_ids
    alone = [viapoint.run_one(job) for job in jobs]
    assert [o["curve"] for o in outs] == [a["curve"] for a in alone]
    for o in outs:
        assert set(o["farm"]["served"]) == set(ids), o["farm"]
