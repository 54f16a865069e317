"""LeRobot's own plugin discovery finds the package; failures are loud; the CLI answers."""

import os
import subprocess
import sys
import textwrap


def run_py(code, env=None, timeout=300):
    full_env = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          env=full_env, timeout=timeout)


def test_lerobot_discovery_imports_the_package_without_flags():
    out = run_py(
        """
        import sys
        assert "lerobot_equicontact" not in sys.modules
        from lerobot.utils.import_utils import register_third_party_plugins
        register_third_party_plugins()
        assert "lerobot_equicontact" in sys.modules, sorted(m for m in sys.modules if "equicontact" in m)
        import lerobot_equicontact._registry as r
        for name in r.REGISTRATION_MODULES:
            assert name in sys.modules, name
        print("OK", len(r.REGISTRATION_MODULES))
        """
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("OK")


def test_distribution_name_has_a_lerobot_plugin_prefix():
    import importlib.metadata as md

    names = {d.metadata["Name"] for d in md.distributions()}
    ours = [n for n in names if n and "equicontact" in n]
    assert ours, "the project is not installed (pip install -e .)"
    prefixes = ("lerobot_policy_", "lerobot_env_", "lerobot_robot_", "lerobot_teleoperator_", "lerobot_camera_")
    assert any(n.startswith(prefixes) for n in ours), ours


def test_failing_import_is_loud():
    # Make one of the package's own modules fail to import, as a missing dependency would.
    out = run_py(
        """
        import sys
        sys.modules["lerobot_equicontact._registry"] = None  # -> ImportError inside our __init__
        from lerobot.utils.import_utils import register_third_party_plugins
        register_third_party_plugins()
        """
    )
    assert "lerobot_equicontact failed to import" in out.stderr
    assert "lerobot_equicontact._registry" in out.stderr


def test_import_is_light():
    """Our import adds no heavy module beyond what LeRobot's own registries already import
    (lerobot.configs pulls torchvision, lerobot.processor transformers, lerobot.policies cv2)."""
    out = run_py(
        """
        import sys
        import lerobot.configs, lerobot.envs.configs, lerobot.policies, lerobot.processor, lerobot.robots, lerobot.teleoperators
        before = set(sys.modules)
        import lerobot_equicontact
        added = set(sys.modules) - before
        heavy = ("mujoco", "hid", "pynput", "e3nn", "timm", "open_clip", "torchvision.models", "cv2", "pinocchio")
        print(",".join(sorted(m for m in added if m.split(".")[0] in heavy or m in heavy)))
        """
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"heavy modules imported eagerly: {out.stdout.strip()}"


def venv_bin(name):
    return os.path.join(os.path.dirname(sys.executable), name)


def test_cli_help_lists_subcommands():
    out = subprocess.run([venv_bin("lerobot-equicontact"), "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "info" in out.stdout and "gcompact" in out.stdout
    info = subprocess.run([venv_bin("lerobot-equicontact"), "info"], capture_output=True, text=True, timeout=300)
    assert info.returncode == 0, info.stderr
    assert "Registered through LeRobot's plugin discovery" in info.stdout
