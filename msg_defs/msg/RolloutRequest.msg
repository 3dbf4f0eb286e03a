# Learner -> executor: run one roll-out of the DMP with parameters theta + eps_t (paper Table I, step 1).
#
# Field order: every float64[] starts 4 bytes past an 8-byte boundary (msg_defs/README.md, "Byte layout").

uint16 CONTRACT_VERSION=7
uint16 contract_version  # must equal CONTRACT_VERSION; an executor refuses any other

string run_id            # identifies the training run; results of other runs are ignored
string nonce             # random, fresh at every start of the learner: a result is signed over it, so no
                         # result for an earlier start (or another learner) of the same run can answer
uint32 update            # update (iteration) index this roll-out belongs to
int32 rollout            # roll-out index within the update; -1 for the noiseless evaluation roll-out
uint32 attempt           # 0 for the first issue, +1 for each reissue (timeout or failure)
string executor_id       # the executor meant to run it; empty = any executor
string task              # task name, e.g. "viapoint" or "dog"
string task_params       # task parameters as a JSON object, e.g. {"dofs": 10}
bool has_seed            # whether the task's own randomness is re-seeded before the roll-out
int64 seed

pi2_msgs/DmpDefinition dmp

bool return_trajectory   # ask for the joint trajectory in the result (plots, replay checks)
float64[] theta          # n_dofs * n_bases, row-major (dof, basis)

# Exploration noise eps_t, piecewise constant in time (compact form of an (N, n_dofs, n_bases) array):
# segment s holds from time step noise_start_steps[s] up to the next segment's start (or the end).
# Per-step Gaussian noise is N segments; the paper's most-active-basis noise is n_bases segments.
# No segments = a noiseless roll-out.
bool evaluation               # true for the noiseless roll-out of Table I, step 6 (no noise segments)
float64[] noise               # S * n_dofs * n_bases, row-major (segment, dof, basis); or, when
                              # noise_basis is not empty, S * n_dofs, row-major (segment, dof)
uint32[] noise_start_steps    # S strictly increasing step indices, the first 0
# Basis form (the learner sends it whenever every segment's noise sits on one basis function, the same for
# every DOF, as the paper's most-active-basis noise does): per segment the index of that basis function;
# every other basis gets 0. Empty = the full (segment, dof, basis) block.
uint32[] noise_basis          # S basis indices, each < n_bases

# HMAC-SHA256 of this request with the run key (64 hex digits; see msg_defs/README.md). A request sent
# alone carries its own; in a RolloutRequestBatch it is empty and the batch's signature covers it.
string signature
