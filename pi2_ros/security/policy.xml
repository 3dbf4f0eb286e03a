<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 access-control policy of the pi2 nodes (the ROS 2 access control policy format, version
     0.2.0). Each enclave may publish and subscribe the topics named here and nothing else; a node in no
     enclave of this policy gets no certificate and cannot join the domain. How to use it, and what it
     stops that the run key cannot: docs/security.md. -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/pi2/learner">
      <profiles>
        <!-- the learner: sends the roll-outs, takes results and heartbeats, publishes updates and the run -->
        <profile ns="/" node="pi2_learner">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics publish="ALLOW">
            <topic>/pi2/policy_updates</topic>
            <topic>/pi2/rollout_request_batches</topic>
            <topic>/pi2/run_info</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/pi2/executors</topic>
            <topic>/pi2/rollout_result_batches</topic>
            <topic>/pi2/rollout_results</topic>
            <topic>/pi2/run_info</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/pi2/executor">
      <profiles>
        <!-- ros2 run pi2_ros executor (what pi2 train starts): runs any installed task's roll-outs, answers them, sends heartbeats -->
        <profile ns="/" node="executor">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics publish="ALLOW">
            <topic>/pi2/executors</topic>
            <topic>/pi2/rollout_result_batches</topic>
            <topic>/pi2/rollout_results</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/pi2/rollout_request_batches</topic>
            <topic>/pi2/rollout_requests</topic>
          </topics>
        </profile>
        <!-- ros2 run pi2_sim arm_sim (the executor for the via-point arm): the same -->
        <profile ns="/" node="arm_sim">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics publish="ALLOW">
            <topic>/pi2/executors</topic>
            <topic>/pi2/rollout_result_batches</topic>
            <topic>/pi2/rollout_results</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/pi2/rollout_request_batches</topic>
            <topic>/pi2/rollout_requests</topic>
          </topics>
        </profile>
        <!-- ros2 run pi2_sim dog_sim: the same for the dog -->
        <profile ns="/" node="dog_sim">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics publish="ALLOW">
            <topic>/pi2/executors</topic>
            <topic>/pi2/rollout_result_batches</topic>
            <topic>/pi2/rollout_results</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/pi2/rollout_request_batches</topic>
            <topic>/pi2/rollout_requests</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/pi2/hardware_executor">
      <profiles>
        <!-- ros2 run pi2_ros hardware_executor: roll-outs on a robot through its controller's topics; aborts
             on ~/abort and /pi2/abort (its operator confirms and arms at its console, not over ROS; it
             listens on ~/rearm and ~/confirm only to refuse them) -->
        <profile ns="/" node="hardware_executor">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics publish="ALLOW">
            <topic>/pi2/executors</topic>
            <topic>/pi2/rollout_result_batches</topic>
            <topic>/pi2/rollout_results</topic>
            <topic>/joint_trajectory_controller/joint_trajectory</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/pi2/rollout_request_batches</topic>
            <topic>/pi2/rollout_requests</topic>
            <topic>/joint_states</topic>
            <topic>~/abort</topic>
            <topic>/pi2/abort</topic>
            <topic>~/confirm</topic>
            <topic>~/rearm</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/pi2/fake_robot">
      <profiles>
        <!-- ros2 run pi2_ros fake_robot: the stand-in robot of the tests -->
        <profile ns="/" node="fake_robot">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics publish="ALLOW">
            <topic>/joint_states</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/joint_trajectory_controller/joint_trajectory</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/pi2/tools">
      <profiles>
        <!-- pi2 replay: publishes a recorded run again, as ros2 bag play does -->
        <profile ns="/" node="pi2_replay">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <topics publish="ALLOW">
            <topic>/pi2/executors</topic>
            <topic>/pi2/policy_updates</topic>
            <topic>/pi2/rollout_request_batches</topic>
            <topic>/pi2/rollout_requests</topic>
            <topic>/pi2/rollout_result_batches</topic>
            <topic>/pi2/rollout_results</topic>
            <topic>/pi2/run_info</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
