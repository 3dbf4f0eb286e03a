# The results of one RolloutRequestBatch (those of its requests meant for this executor), in request order.
pi2_msgs/RolloutResult[] results
