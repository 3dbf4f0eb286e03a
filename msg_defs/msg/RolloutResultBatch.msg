# The results of one RolloutRequestBatch (those of its requests meant for this executor), in request order.

uint16 CONTRACT_VERSION=7
uint16 contract_version           # the results' contract version (each result repeats it)
pi2_msgs/RolloutResult[] results
