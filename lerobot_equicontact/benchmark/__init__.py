"""The paper's benchmark in simulation: force-profile rollouts and the results report.

The command is ``lerobot-equicontact benchmark`` (``lerobot_equicontact/cli/benchmark.py``).
"""
