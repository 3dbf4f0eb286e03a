# Executor -> learner: the trajectory-cost stream of one executed roll-out.
#
# Field order: every float64[] starts 4 bytes past an 8-byte boundary (msg_defs/README.md, "Byte layout").

uint16 CONTRACT_VERSION=7
uint16 contract_version

string run_id            # copied from the request
string executor_id       # the executor that ran it
string message           # why, when status is not OK
string signature         # HMAC-SHA256 with the run key of this result and its request's nonce (64 hex)
string[] measurement_names    # task measurements, e.g. via-point error, jump distance

float64 terminal_cost    # phi_tN
uint32 update            # copied from the request
int32 rollout            # copied from the request
uint32 attempt           # copied from the request
float64[] state_costs    # per-time-step state cost q_t, length N (control cost is added by the learner)
float64 execution_time   # wall time the executor spent on the roll-out [s]

uint8 STATUS_OK=0
uint8 STATUS_FAILED=1    # the roll-out ran but failed (simulator error, safety stop, abort)
uint8 STATUS_REFUSED=2   # the request was not executed (malformed, wrong contract version, unknown task)
uint8 status
float64[] measurement_values  # same length as measurement_names

uint32 trajectory_dofs   # columns of trajectory; 0 without one
float64[] trajectory     # optional: N * trajectory_dofs joint positions, row-major (step, dof)
