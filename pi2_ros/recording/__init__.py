"""Recording training runs to rosbag2 (MCAP) bags, and reading, recovering, inspecting and resuming them.

One concept per module: :mod:`.types` (message types, definitions and QoS for the bag), :mod:`.recorder`
(the learner's bag writer), :mod:`.reader` (open and validate a bag, iterate its messages),
:mod:`.recover` (repair a bag whose writer was killed), :mod:`.info` (``pi2 bag info``), :mod:`.resume`
(continue a run from its bag). See docs/recording.md.
"""
