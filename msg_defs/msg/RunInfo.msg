# Learner -> recorder, once at start (transient local): what the run is, so that a bag is self-describing.

uint16 CONTRACT_VERSION=7
uint16 contract_version

string run_id
string task
string algorithm
int64 seed
string config_yaml       # the run's whole configuration (task, learner, exploration, updater), YAML
string versions_yaml     # versions of pi2, numpy, pybullet, rclpy, the contract
builtin_interfaces/Time stamp
