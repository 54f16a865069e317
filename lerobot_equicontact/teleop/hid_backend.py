"""Where raw SpaceMouse HID reports come from: a real device (hidapi) or a recording (replay).

The teleoperator only needs ``read() -> bytes``: the next pending input report, or ``b""`` when
none is pending (non-blocking). Two backends implement it:

* :class:`HidapiBackend` opens the device with cython-hidapi (``pip install hidapi``, the
  ``spacemouse`` extra of this package);
* :class:`ReplayBackend` plays back a recording made with :func:`record_reports` (JSON lines,
  one line per control tick: ``{"reports": ["<hex>", ...]}``, after a header line
  ``{"device": "<model name>"}``). ``read()`` returns the reports of the current tick, then
  ``b""`` once, which ends the tick; after the last tick it returns ``b""`` forever. As with a
  real device, no report means no change: the axes keep their last reported values, so end a
  recording with a rest report (all axes 0) to stop the motion.

Record your own device (each line = one 1/30 s tick)::

    python -m lerobot_equicontact.teleop.hid_backend --record my_moves.jsonl --seconds 10
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Protocol

from .spacemouse_reports import VENDOR_IDS, SpaceMouseSpec, spec_by_ids, spec_by_name

UDEV_RULE_PATH = "/etc/udev/rules.d/99-spacemouse.rules"
UDEV_RULE = (
    'KERNEL=="hidraw*", ATTRS{idVendor}=="256f", MODE="0666"\n'
    'KERNEL=="hidraw*", ATTRS{idVendor}=="046d", MODE="0666"\n'
)
SETUP_HELP = f"""\
To use a 3Dconnexion SpaceMouse:
  1. install the HID library:  pip install 'lerobot_policy_equicontact[spacemouse]'   (cython-hidapi)
     and Debian's hidraw library: sudo apt-get install libhidapi-hidraw0
  2. let your user read the device: write {UDEV_RULE_PATH} with
{"".join("       " + line + chr(10) for line in UDEV_RULE.splitlines())}     then: sudo udevadm control --reload-rules && sudo udevadm trigger, and re-plug the device;
  3. stop 3Dconnexion's driver or spacenavd if they hold the device (sudo systemctl stop spacenavd).
Without a device, use --teleop.type=equicontact_keyboard, or replay a recording with
--teleop.backend=replay --teleop.replay_path=FILE (see docs/teleop.md)."""


class SpaceMouseNotFoundError(ConnectionError):
    """No usable SpaceMouse: the message names the fix (library, udev rule, device)."""


class HIDBackend(Protocol):
    spec: SpaceMouseSpec

    def read(self) -> bytes: ...

    def close(self) -> None: ...


class HidapiBackend:
    """A real device through cython-hidapi, non-blocking."""

    def __init__(self, spec: SpaceMouseSpec | None = None, path: bytes | None = None):
        try:
            import hid
        except ImportError as e:  # the extra is not installed, or libhidapi is missing
            raise SpaceMouseNotFoundError(f"cannot import the 'hid' module ({e}).\n{SETUP_HELP}") from e
        self._hid = hid
        info = self._find(spec, path)
        self.spec = spec or spec_by_ids(info["vendor_id"], info["product_id"])
        device = hid.device()
        try:
            device.open_path(info["path"])
        except OSError as e:
            raise SpaceMouseNotFoundError(
                f"found {self.spec.name} at {info['path']!r} but cannot open it ({e}): "
                f"probably a permission problem.\n{SETUP_HELP}"
            ) from e
        device.set_nonblocking(1)
        self._device = device

    def _find(self, spec: SpaceMouseSpec | None, path: bytes | None) -> dict:
        devices = self._hid.enumerate()
        candidates = [
            d
            for d in devices
            if (path is not None and d["path"] == path)
            or (
                path is None
                and (
                    (spec is not None and (d["vendor_id"], d["product_id"]) == (spec.vendor_id, spec.product_id))
                    or (spec is None and spec_by_ids(d["vendor_id"], d["product_id"]) is not None)
                )
            )
        ]
        if not candidates:
            seen = sorted({f"{d['vendor_id']:04x}:{d['product_id']:04x}" for d in devices if d["vendor_id"] in VENDOR_IDS})
            what = spec.name if spec else "a known 3Dconnexion SpaceMouse"
            raise SpaceMouseNotFoundError(
                f"no HID device matches {what} ({len(devices)} HID devices visible"
                + (f"; 3Dconnexion ids seen but not in the device table: {seen}" if seen else "")
                + f").\n{SETUP_HELP}"
            )
        # Multi-interface devices (wireless receivers) list several paths; the first is the input one.
        return candidates[0]

    def read(self) -> bytes:
        return bytes(self._device.read(64))

    def close(self) -> None:
        if self._device is not None:
            self._device.close()
            self._device = None


class ReplayBackend:
    """Plays back a recording of raw reports, one control tick per line (see module docstring)."""

    def __init__(self, ticks: list[list[bytes]], spec: SpaceMouseSpec, loop: bool = False):
        self.spec = spec
        self._ticks = ticks
        self._loop = loop
        self._tick = 0
        self._pos = 0

    @classmethod
    def from_file(cls, path: str | Path, device_name: str | None = None, loop: bool = False) -> ReplayBackend:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"replay_path: no recording at {path} (make one with record_reports).")
        header, ticks = read_recording(path)
        name = device_name or header.get("device")
        if not name:
            raise ValueError(f"replay_path: {path} has no device header line; pass --teleop.device_name.")
        return cls(ticks, spec_by_name(name), loop=loop)

    @property
    def finished(self) -> bool:
        return self._tick >= len(self._ticks)

    def read(self) -> bytes:
        if self._tick >= len(self._ticks):
            if not self._loop or not self._ticks:
                return b""
            self._tick = 0
        reports = self._ticks[self._tick]
        if self._pos < len(reports):
            self._pos += 1
            return reports[self._pos - 1]
        self._tick += 1
        self._pos = 0
        return b""

    def close(self) -> None:
        pass


def write_recording(path: str | Path, device_name: str, ticks: list[list[bytes]]) -> Path:
    """Write ``ticks`` (per tick, the raw reports received during it) as a replay file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as f:
        f.write(json.dumps({"device": device_name}) + "\n")
        for reports in ticks:
            f.write(json.dumps({"reports": [r.hex() for r in reports]}) + "\n")
    return path


def read_recording(path: str | Path) -> tuple[dict, list[list[bytes]]]:
    header: dict = {}
    ticks: list[list[bytes]] = []
    for n, line in enumerate(Path(path).read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
        except json.JSONDecodeError as e:
            raise ValueError(f"replay_path: {path}:{n} is not JSON ({e}).") from e
        if "reports" in entry:
            ticks.append([bytes.fromhex(r) for r in entry["reports"]])
        elif "device" in entry:
            header = entry
        else:
            raise ValueError(f"replay_path: {path}:{n} has neither 'reports' nor 'device'.")
    return header, ticks


def record_reports(backend: HIDBackend, seconds: float, fps: float = 30.0) -> list[list[bytes]]:
    """Capture raw reports from ``backend`` for ``seconds``, grouped into ticks of ``1/fps``."""
    ticks: list[list[bytes]] = []
    t_end = time.perf_counter() + seconds
    while time.perf_counter() < t_end:
        t_next = time.perf_counter() + 1.0 / fps
        reports = []
        while time.perf_counter() < t_next:
            report = backend.read()
            if report:
                reports.append(report)
            else:
                time.sleep(0.001)
        ticks.append(reports)
    return ticks


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description="Record raw SpaceMouse HID reports for replay.")
    parser.add_argument("--record", required=True, help="output .jsonl file")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--device-name", default=None, help="model name (default: auto-detect)")
    args = parser.parse_args(argv)
    backend = HidapiBackend(spec_by_name(args.device_name) if args.device_name else None)
    print(f"recording {backend.spec.name} for {args.seconds:g} s ...")
    ticks = record_reports(backend, args.seconds)
    backend.close()
    print(f"wrote {write_recording(args.record, backend.spec.name, ticks)} ({len(ticks)} ticks)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
