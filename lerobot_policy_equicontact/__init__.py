"""Discovery shim. LeRobot imports installed distributions named ``lerobot_policy_*``; this
module is what it imports. It imports :mod:`lerobot_equicontact`, which registers the policy,
env, processor steps, robot and teleoperators with the LeRobot registries the running command
has imported (and with the others as soon as it imports them). A failure is reported loudly on
stderr, since LeRobot itself only logs it and later fails with "invalid choice".
"""

import sys
import traceback

try:
    import lerobot_equicontact  # noqa: F401
except Exception:  # pragma: no cover - exercised by tests through a subprocess
    sys.stderr.write(
        "\n" + "=" * 78 + "\n"
        "lerobot_equicontact failed to import, so its LeRobot types (policy 'gcompact', env\n"
        "'equicontact_pih', ...) are NOT registered. The error:\n\n"
        + traceback.format_exc()
        + "Fix the error above (a missing dependency? `pip install -e .`), then retry.\n"
        + "=" * 78 + "\n"
    )
    raise
