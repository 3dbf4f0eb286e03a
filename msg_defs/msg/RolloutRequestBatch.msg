# Several roll-out requests for one executor in one message: the learner sends one such batch per executor
# per update (and a batch of one for a reissue), so the per-message cost of the transport is paid once per
# executor and update, not once per roll-out. Each request carries its own contract version and executor id;
# the executor answers with one RolloutResultBatch holding a result for every request meant for it.
pi2_msgs/RolloutRequest[] requests
