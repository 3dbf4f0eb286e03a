# Learner -> anyone: the result of one parameter update (paper Table I, steps 5 and 6).
#
# Field order: every float64[] starts 4 bytes past an 8-byte boundary (msg_defs/README.md, "Byte layout").

uint16 CONTRACT_VERSION=7
uint16 contract_version

string run_id
string algorithm             # updater name, e.g. "pi2"
string[] measurement_names   # task measurements of the noiseless roll-out

float64 noiseless_cost       # cost R of the noiseless roll-out with the new theta
uint32 update                # index of the update that produced theta
float64[] measurement_values # same length as measurement_names
float64 exploration_scale    # current noise level (after annealing)
float64 wall_time            # seconds since the run started

uint32 n_dofs
float64[] theta              # parameters after the update, n_dofs * n_bases, row-major (dof, basis)
uint32 n_bases
float64[] rollout_costs      # total cost of each roll-out the update used (new and reused)
uint32 rollouts_total        # roll-outs executed so far in this run, evaluation roll-outs included
uint32[] rollout_updates     # update index each of those roll-outs was executed in (reuse shows here)
int32[] rollout_indices      # roll-out index each was executed as
