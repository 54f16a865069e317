"""The paper's benchmark in simulation: its protocol, the stages that run it, force-profile rollouts
and the results report.

``protocol`` (budgets, methods, rows: plain tables), ``runner`` (the stages, scheduled and
executed), ``stages`` (subprocess helpers, also used by ``demo``), ``force_profile``, ``report``.
The command is ``lerobot-equicontact benchmark`` (``lerobot_equicontact/cli/benchmark.py``, flags
only). Nothing here imports ``lerobot_equicontact.cli``.
"""
