"""pi2_throw: an example task package for pi2, a planar arm throwing a ball to a target.

See docs/your-own-task.md of pi2.
"""
