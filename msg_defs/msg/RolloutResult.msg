# Executor -> learner: the trajectory-cost stream of one executed roll-out.

uint16 CONTRACT_VERSION=4
uint16 contract_version

string run_id            # copied from the request
uint32 update
int32 rollout
uint32 attempt
string executor_id       # the executor that ran it

uint8 STATUS_OK=0
uint8 STATUS_FAILED=1    # the roll-out ran but failed (simulator error, safety stop, abort)
uint8 STATUS_REFUSED=2   # the request was not executed (malformed, wrong contract version, unknown task)
uint8 status
string message           # why, when status is not OK

float64[] state_costs    # per-time-step state cost q_t, length N (control cost is added by the learner)
float64 terminal_cost    # phi_tN
string[] measurement_names    # task measurements, e.g. via-point error, jump distance
float64[] measurement_values  # same length as measurement_names

float64[] trajectory     # optional: N * n_dofs joint positions, row-major (step, dof)
float64 execution_time   # wall time the executor spent on the roll-out [s]
