"""Topic names and QoS of the learner/executor contract (documented in msg_defs/README.md).

The learner sends its roll-outs as one RolloutRequestBatch per executor (REQUEST_BATCHES), executors answer a
batch with one RolloutResultBatch (RESULT_BATCHES) and a single request (REQUESTS, e.g. ``pi2 replay
--rerun``) with a single result (RESULTS); the learner takes results from both.

Requests, results and policy updates must not be lost: RELIABLE + KEEP_ALL (KEEP_LAST 10 was measured to
drop most of a burst). Policy updates are also TRANSIENT_LOCAL: a plotter or recorder that joins a run late
(and asks for TRANSIENT_LOCAL) still gets every update so far. Executor heartbeats are periodic and only the
latest matters: RELIABLE + KEEP_LAST 10. The run description is latched (TRANSIENT_LOCAL, depth 1).
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

REQUESTS = "/pi2/rollout_requests"
RESULTS = "/pi2/rollout_results"
REQUEST_BATCHES = "/pi2/rollout_request_batches"
RESULT_BATCHES = "/pi2/rollout_result_batches"
STATUS = "/pi2/executors"
UPDATES = "/pi2/policy_updates"
RUN_INFO = "/pi2/run_info"

WORK_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
UPDATES_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
STATUS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
