"""The task's physical objects (metres, kilograms): the peg and the platform it goes into.

The reference (hole) frame every provider estimates sits on this board: origin at the centre of the
hole opening on the top surface, ``z`` into the hole, ``x``/``y`` along the hole's edges; the board
occupies ``|x|, |y| <= BOARD_HALF``, ``0 <= z <= BOARD_THICKNESS``, and a tape square (inner half
side ``TAPE_INNER_HALF``, ``TAPE_WIDTH`` wide) surrounds the hole on the top face. The simulator
builds its scene from these numbers (:mod:`lerobot_equicontact.envs.scene`, which re-exports them)
and the point-cloud template defaults to them (:mod:`lerobot_equicontact.reference.template`).
Constants only: imports nothing.
"""

# --- tool ---------------------------------------------------------------------------------
PEG_SIDE = 0.025  # square side / round diameter
PEG_LENGTH = 0.09
PEG_TOP = 0.07  # z of the peg's top face in the flange frame (held between the fingers)
TOOL_TCP_OFFSET = PEG_TOP + PEG_LENGTH  # flange -> peg tip along z (0.16 m)
PEG_DENSITY = 2700.0  # aluminium

# --- board --------------------------------------------------------------------------------
HOLE_DEPTH = 0.03
BOARD_THICKNESS = 0.04
BOARD_HALF = 0.09
CHAMFER = 0.002
TAPE_INNER_HALF = 0.045
TAPE_WIDTH = 0.012
