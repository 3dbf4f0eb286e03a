# Executor -> learner, periodically: announcement and heartbeat. An executor not heard from for
# a few periods is considered dead and its roll-outs are reissued to another one.

uint16 CONTRACT_VERSION=7
uint16 contract_version

string executor_id       # unique, e.g. "arm_sim_<host>_<pid>"
string[] tasks           # task names this executor can run
string kind              # "simulation" or "hardware"
string host
int32 pid

uint8 STATE_IDLE=0
uint8 STATE_BUSY=1
uint8 STATE_STOPPING=2
uint8 state
uint32 queued            # requests waiting at this executor
uint32 rollouts_done     # roll-outs executed since start
float64 heartbeat_period # seconds between two status messages
builtin_interfaces/Time stamp    # strictly increasing: an older heartbeat played again counts for nothing

# A serial executor (a robot: one roll-out at a time, in the order received, each taking seconds) says what
# it is doing, so that a learner times each roll-out from its start there, not from its send: a batch
# queued on a robot takes minutes (see pi2_ros/rollout_deadlines.py).
bool serial
float64 expected_rollout_duration  # seconds one roll-out takes here, measured; 0: none measured yet
string active_run_id               # the roll-out running now; "" when none
uint32 active_update
int32 active_rollout
bool awaiting_operator             # the running roll-out waits for the operator's go-ahead
bool armed                         # false: roll-outs are refused until the operator arms the executor

string key_id            # names the run key this executor holds (not secret): a mismatch is easy to tell
string signature         # HMAC-SHA256 of this message with the run key (64 hex digits)
