"""LeRobot policy types of EquiContact.

``gcompact``: the Geometric Compliant ACT (G-CompACT) low-level policy, see ``policies/gcompact``.
Only the configuration is imported at package import time (it registers the draccus choice); the
model and its vision/text towers load when a policy is built.
"""
