"""The shipped SROS2 policy and the enclave arguments (what can be checked without DDS Security plugins).

The policy must have the structure of the ROS 2 access-control policy format (version 0.2.0), name every
topic of the contract with the roles msg_defs/README.md gives it, and allow each node exactly what it uses
on a live graph. The PyPI Fast DDS build has no security plugins, so enforcement cannot be tested here;
that ``--enclave`` reaches rcl can: with security enabled, rcl looks the enclave up in the keystore before
anything else and names it when it is missing.
"""

from __future__ import annotations

import os
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from pi2_ros import topics

POLICY = Path(__file__).resolve().parent.parent / "pi2_ros" / "security" / "policy.xml"
CONTRACT_TOPICS = {getattr(topics, n) for n in dir(topics)
                   if n.isupper() and isinstance(getattr(topics, n), str)}
NODE_TOPICS = {"/rosout", "/parameter_events"}
OPERATOR_TOPICS = {"/pi2/abort"}  # the hardware executor's abort_topic (docs/hardware.md)
RULES = {"topics": ("publish", "subscribe"), "services": ("reply", "request")}


def _profiles() -> dict[str, tuple[str, ET.Element]]:
    """node name -> (enclave path, profile element)."""
    root = ET.parse(POLICY).getroot()
    out = {}
    for enclave in root.find("enclaves"):
        for profile in enclave.find("profiles"):
            out[profile.get("node")] = (enclave.get("path"), profile)
    return out


def _allowed(profile: ET.Element, kind: str, rule: str, node: str) -> set[str]:
    """Names the profile allows for ``rule`` ('publish', 'subscribe', 'reply', 'request'), ~ expanded."""
    names = set()
    for group in profile.findall(kind):
        if group.get(rule) == "ALLOW":
            names |= {e.text.strip().replace("~", f"/{node}", 1) for e in group}
    return names


def test_the_policy_has_the_sros2_structure():
    root = ET.parse(POLICY).getroot()
    assert root.tag == "policy" and root.get("version") == "0.2.0"
    assert [c.tag for c in root] == ["enclaves"]
    paths = []
    for enclave in root.find("enclaves"):
        assert enclave.tag == "enclave" and enclave.get("path", "").startswith("/pi2/")
        paths.append(enclave.get("path"))
        assert [c.tag for c in enclave] == ["profiles"]
        for profile in enclave.find("profiles"):
            assert profile.tag == "profile" and profile.get("ns") == "/" and profile.get("node")
            for group in profile:
                assert group.tag in RULES, group.tag
                rules = {k: v for k, v in group.attrib.items()}
                assert rules and set(rules) <= set(RULES[group.tag])
                assert set(rules.values()) <= {"ALLOW", "DENY"}
                child = group.tag[:-1]
                assert len(group) >= 1 and all(e.tag == child and e.text.strip() for e in group)
    assert len(paths) == len(set(paths))
    # the enclaves pi2 train --enclave PREFIX uses
    from pi2_ros.train import enclave_args

    assert {enclave_args("/pi2", r)[1] for r in ("learner", "executor")} <= set(paths)


def test_every_contract_topic_has_the_roles_of_the_contract():
    profiles = _profiles()
    pub = {n: _allowed(p, "topics", "publish", n) for n, (_, p) in profiles.items()}
    sub = {n: _allowed(p, "topics", "subscribe", n) for n, (_, p) in profiles.items()}
    executors = {"executor", "arm_sim", "dog_sim", "hardware_executor"}
    roles = {  # topic -> (who may publish, who must be able to subscribe); pi2_replay publishes anything
        topics.REQUEST_BATCHES: ({"pi2_learner"}, executors),
        topics.REQUESTS: (set(), executors),
        topics.RESULT_BATCHES: (executors, {"pi2_learner"}),
        topics.RESULTS: (executors, {"pi2_learner"}),
        topics.STATUS: (executors, {"pi2_learner"}),
        topics.UPDATES: ({"pi2_learner"}, set()),
        topics.RUN_INFO: ({"pi2_learner"}, {"pi2_learner"}),
    }
    assert set(roles) == CONTRACT_TOPICS, "a topic of pi2_ros/topics.py has no role here"
    for topic, (publishers, subscribers) in roles.items():
        assert {n for n in pub if topic in pub[n]} - {"pi2_replay"} == publishers, topic
        assert subscribers <= {n for n in sub if topic in sub[n]}, topic
    for node in pub:
        for name in pub[node] | sub[node]:
            assert name in CONTRACT_TOPICS | NODE_TOPICS | OPERATOR_TOPICS or not name.startswith("/pi2/"), \
                (node, name)


@pytest.fixture
def graph(ros_context):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    node = Node("pi2_test_policy", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()


def test_the_policy_allows_each_node_what_it_uses_on_a_live_graph(tmp_path, graph):
    from rosprocs import start_executor, start_learner

    node, executor = graph
    procs = [start_learner(tmp_path, task="viapoint", task_params='{"n_dofs": 2}', n_updates=1_000_000,
                           run_id="policy"),
             start_executor(tmp_path, "arm_policy")]
    try:
        names = {"pi2_learner", "arm_sim"}
        deadline = time.monotonic() + 60
        seen: dict[str, dict[str, set[str]]] = {}
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
            if names <= set(node.get_node_names()) and "update 2/" in procs[0].output():
                seen = {n: {
                    "publish": {t for t, _ in node.get_publisher_names_and_types_by_node(n, "/")},
                    "subscribe": {t for t, _ in node.get_subscriber_names_and_types_by_node(n, "/")},
                    "reply": {s for s, _ in node.get_service_names_and_types_by_node(n, "/")},
                } for n in names}
                if all(topics.RESULTS in seen[n]["publish"] | seen[n]["subscribe"] for n in names):
                    break
        assert seen, "\n".join(p.output()[-2000:] for p in procs)
    finally:
        for p in procs:
            p.stop()
    profiles = _profiles()
    for n, used in seen.items():
        _, profile = profiles[n]
        for rule, kind in (("publish", "topics"), ("subscribe", "topics"), ("reply", "services")):
            missing = used[rule] - _allowed(profile, kind, rule, n)
            assert not missing, f"{n} uses {sorted(missing)} ({rule}) which the policy does not allow"
        allowed = _allowed(profile, "topics", "publish", n) | _allowed(profile, "topics", "subscribe", n)
        unused = {t for t in allowed if t.startswith("/pi2/")} - used["publish"] - used["subscribe"]
        assert not unused, f"the policy allows {n} {sorted(unused)}, which it does not use"


def _secure_env(keystore: Path) -> dict[str, str]:
    (keystore / "enclaves").mkdir(parents=True, exist_ok=True)
    return {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce",
            "ROS_SECURITY_KEYSTORE": str(keystore)}


def test_the_enclave_argument_reaches_rcl(tmp_path):
    from rosprocs import node_argv

    from pi2_ros.processes import NodeProcess

    env = _secure_env(tmp_path / "keystore")
    for entry, enclave in (("arm_sim", "/pi2/executor"), ("learner", "/pi2/learner")):
        proc = NodeProcess(entry, node_argv(entry, ["--enclave", enclave]),
                           log_path=tmp_path / f"{entry}.log", env=env)
        code = proc.wait(60)
        assert code != 0 and enclave in proc.output(), proc.output()


def test_pi2_train_passes_the_enclave_on(tmp_path):
    from pi2_ros.processes import NodeProcess

    env = _secure_env(tmp_path / "keystore")
    logs = tmp_path / "logs"
    argv = [str(Path(sys.prefix) / "bin" / "pi2"), "train", "--dofs", "2", "--updates", "2",
            "--enclave", "/pi2", "--log-dir", str(logs)]
    train = NodeProcess("train", argv, log_path=tmp_path / "train.log", env={**env, "PYTHONUNBUFFERED": "1"})
    assert train.wait(120) != 0
    assert "/pi2/learner" in train.output(), train.output()
    executor_log = (logs / "executor_0.log").read_text()
    assert "/pi2/executor" in executor_log, executor_log
    assert not os.environ.get("ROS_SECURITY_ENABLE")
