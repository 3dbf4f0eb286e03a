"""Executor nodes: what runs roll-outs for a learner (the hardware executor: :mod:`.hardware`)."""
