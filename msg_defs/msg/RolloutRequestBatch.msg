# Several roll-out requests for one executor in one message: the learner sends one such batch per executor
# per update (and a batch of one for a reissue), so the per-message cost of the transport is paid once per
# executor and update, not once per roll-out. Each request carries its own contract version and executor id;
# the executor answers with one RolloutResultBatch holding a result for every request meant for it.
#
# What the requests of a batch share is sent once: a request whose theta is empty takes the batch's theta,
# one whose dmp has n_dofs = 0 takes the batch's dmp. A request may carry its own.
#
# Field order: every float64[] starts 4 bytes past an 8-byte boundary (msg_defs/README.md, "Byte layout").

uint16 CONTRACT_VERSION=7
uint16 contract_version           # the requests' contract version (each request repeats it)
float64[] theta                   # n_dofs * n_bases, row-major (dof, basis); empty: every request has its own
pi2_msgs/DmpDefinition dmp        # n_dofs = 0: every request has its own
pi2_msgs/RolloutRequest[] requests
# HMAC-SHA256 with the run key of the whole batch, its requests included (64 hex digits)
string signature
