"""Topic names and QoS of the learner/executor contract (documented in msg_defs/README.md).

Requests, results and policy updates must not be lost: RELIABLE + KEEP_ALL (KEEP_LAST 10 was measured to
drop most of a burst). Executor heartbeats are periodic and only the latest matters: RELIABLE + KEEP_LAST 10.
The run description is latched (TRANSIENT_LOCAL) so a recorder or tool that joins late still gets it.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

REQUESTS = "/pi2/rollout_requests"
RESULTS = "/pi2/rollout_results"
STATUS = "/pi2/executors"
UPDATES = "/pi2/policy_updates"
RUN_INFO = "/pi2/run_info"

WORK_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
STATUS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
