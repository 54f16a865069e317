"""3Dconnexion SpaceMouse HID reports: the device table and a pure parser (no I/O).

A SpaceMouse sends HID input reports whose first byte is the report id:

* **split layout** (older wired devices): report ``1`` carries the translation
  ``tx, ty, tz`` and report ``2`` the rotation ``rx, ry, rz``, each an int16 little-endian
  at bytes ``1-2, 3-4, 5-6``;
* **combined layout** (newer/wireless devices): one 13-byte report ``1`` with all six axes
  at bytes ``1-2, ..., 11-12``;
* report ``3`` holds the buttons as a bit field starting at byte 1.

Raw counts are divided by ``axis_scale`` (350, about full deflection) so that the axes lie in
roughly ``[-1, 1]``. The parser returns the **device axes** (HID order, no sign flips); signs and
permutation to the robot's axes are applied by :class:`~lerobot_equicontact.teleop.twist.TwistMapping`.

The device ids, layouts and button bits come from pyspacemouse's ``devices.toml`` (MIT,
https://github.com/JakubAndrysek/pyspacemouse), restricted to the models listed here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

VENDOR_IDS = (0x256F, 0x046D)  # 3Dconnexion, Logitech (older 3Dconnexion devices)
TRANSLATION_REPORT = 1
ROTATION_REPORT = 2
BUTTON_REPORT = 3
AXIS_SCALE = 350.0


@dataclass(frozen=True)
class SpaceMouseSpec:
    """One device model: HID ids, report layout and button bits ``name -> (byte, bit)`` of report 3."""

    name: str
    vendor_id: int
    product_id: int
    combined: bool  # True: one 13-byte report 1 with all 6 axes
    buttons: tuple[tuple[str, int, int], ...] = ()
    axis_scale: float = AXIS_SCALE

    def axis_bytes(self) -> tuple[tuple[int, int], ...]:
        """``(report id, first byte)`` of each of the 6 device axes ``tx, ty, tz, rx, ry, rz``."""
        if self.combined:
            return tuple((TRANSLATION_REPORT, 1 + 2 * i) for i in range(6))
        return tuple((TRANSLATION_REPORT, 1 + 2 * i) for i in range(3)) + tuple(
            (ROTATION_REPORT, 1 + 2 * i) for i in range(3)
        )


_TWO_BUTTONS = (("LEFT", 1, 0), ("RIGHT", 1, 1))
_PRO_BUTTONS = (("MENU", 1, 0), ("FIT", 1, 1), ("TOP", 1, 2), ("REAR", 1, 4), ("FRONT", 1, 5), ("ROLL_CW", 2, 0))

SPACEMOUSE_SPECS: tuple[SpaceMouseSpec, ...] = (
    SpaceMouseSpec("SpaceNavigator", 0x046D, 0xC626, combined=False, buttons=_TWO_BUTTONS),
    SpaceMouseSpec("SpaceMouseCompact", 0x256F, 0xC635, combined=False, buttons=_TWO_BUTTONS),
    SpaceMouseSpec("SpaceMouseUSB", 0x256F, 0xC641, combined=False),
    SpaceMouseSpec("SpaceMouseWireless", 0x256F, 0xC62E, combined=True, buttons=_TWO_BUTTONS),
    SpaceMouseSpec("SpaceMouseWirelessNew", 0x256F, 0xC63A, combined=True, buttons=_TWO_BUTTONS),
    SpaceMouseSpec("SpaceMousePro", 0x046D, 0xC62B, combined=False, buttons=_PRO_BUTTONS),
    SpaceMouseSpec("SpaceMouseProWireless", 0x256F, 0xC632, combined=True, buttons=_PRO_BUTTONS),
    SpaceMouseSpec("SpaceMouseEnterprise", 0x256F, 0xC633, combined=True, buttons=_PRO_BUTTONS),
    SpaceMouseSpec("UniversalReceiver", 0x256F, 0xC652, combined=True, buttons=_PRO_BUTTONS),
    SpaceMouseSpec("SpaceExplorer", 0x046D, 0xC627, combined=False, buttons=(("BTN_1", 1, 0), ("BTN_2", 1, 1))),
)


def spec_by_name(name: str) -> SpaceMouseSpec:
    for spec in SPACEMOUSE_SPECS:
        if spec.name.lower() == name.lower():
            return spec
    known = ", ".join(s.name for s in SPACEMOUSE_SPECS)
    raise ValueError(f"device_name: unknown SpaceMouse model {name!r}; known models: {known}.")


def spec_by_ids(vendor_id: int, product_id: int) -> SpaceMouseSpec | None:
    for spec in SPACEMOUSE_SPECS:
        if (spec.vendor_id, spec.product_id) == (vendor_id, product_id):
            return spec
    return None


@dataclass
class SpaceMouseState:
    """Latest device axes ``(tx, ty, tz, rx, ry, rz)`` in ~[-1, 1] and button states (0/1)."""

    axes: np.ndarray = field(default_factory=lambda: np.zeros(6))
    buttons: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))


def _int16_le(data: bytes, i: int) -> int:
    return int.from_bytes(bytes(data[i : i + 2]), "little", signed=True)


def parse_report(spec: SpaceMouseSpec, report: bytes, state: SpaceMouseState) -> list[tuple[int, bool]]:
    """Update ``state`` in place from one raw report; return button edges ``[(index, pressed)]``.

    Unknown report ids (LED, battery, ...) and truncated reports are ignored, like the device
    driver does; a report never raises.
    """
    if len(report) == 0:
        return []
    if len(state.buttons) != len(spec.buttons):
        state.buttons = np.zeros(len(spec.buttons), dtype=np.int8)
    report_id = report[0]
    for axis, (rid, byte) in enumerate(spec.axis_bytes()):
        if rid == report_id and byte + 1 < len(report):
            state.axes[axis] = _int16_le(report, byte) / spec.axis_scale
    edges: list[tuple[int, bool]] = []
    if report_id == BUTTON_REPORT:
        for index, (_, byte, bit) in enumerate(spec.buttons):
            if byte < len(report):
                pressed = bool(report[byte] & (1 << bit))
                if pressed != bool(state.buttons[index]):
                    edges.append((index, pressed))
                state.buttons[index] = int(pressed)
    return edges


def encode_axes_report(spec: SpaceMouseSpec, axes: np.ndarray) -> list[bytes]:
    """Inverse of :func:`parse_report` for the axes: the raw report(s) a device sends for ``axes``.

    Used to synthesize recordings (tests, documentation); values are clipped to int16.
    """
    counts = np.clip(np.round(np.asarray(axes, dtype=np.float64) * spec.axis_scale), -32768, 32767).astype("<i2")
    if spec.combined:
        return [bytes([TRANSLATION_REPORT]) + counts.tobytes()]
    return [bytes([TRANSLATION_REPORT]) + counts[:3].tobytes(), bytes([ROTATION_REPORT]) + counts[3:].tobytes()]


def encode_buttons_report(spec: SpaceMouseSpec, pressed: set[str] | set[int]) -> bytes:
    """The button report (id 3) with the named (or indexed) buttons held down."""
    n_bytes = max((byte for _, byte, _ in spec.buttons), default=1)
    data = bytearray(1 + n_bytes)
    data[0] = BUTTON_REPORT
    for index, (name, byte, bit) in enumerate(spec.buttons):
        if name in pressed or index in pressed:
            data[byte] |= 1 << bit
    return bytes(data)
