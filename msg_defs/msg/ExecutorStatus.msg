# Executor -> learner, periodically: announcement and heartbeat. An executor not heard from for
# a few periods is considered dead and its roll-outs are reissued to another one.

uint16 CONTRACT_VERSION=5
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
builtin_interfaces/Time stamp
