"""The shipped task prompts are verbatim the paper's."""

from lerobot_equicontact.prompts import PROMPT_SETS, prompt_for_episode

# Paper, appendix "Implementation Details" > "Text Prompts" > "PiH - Placing": the full list, 18 items
# in the paper's order (the 15th repeats the 1st; the 2nd and the 16th differ only in word order).
PAPER_PIH_PLACING = [
    "A yellow peg approaching a light-gray assembly target marked with blue.",
    "A cylindrical yellow peg inserted into a round light-gray hole on a square board with blue tape edges.",
    "A yellow dowel being aligned with a light-gray target that has blue markings on a flat surface.",
    "A yellow peg going into a light-gray round hole with blue tape border.",
    "A yellow cylindrical peg and a round light-gray hole with blue tape around the square board.",
    "A yellow plastic dowel aligning with a round light-gray socket, blue tape square.",
    "A thick yellow pin approaching a light-gray round socket with blue tape.",
    "A yellow peg being inserted into a light-gray circular hole on a board with blue tape.",
    "A thick yellow stick above a light-gray round socket with blue tape.",
    "A thick light-yellow stick aligning to a light-gray assembly target with blue marks.",
    "A yellow plastic dowel being inserted into a round socket with blue tape on a flat surface.",
    "Peg-in-hole task: yellow plastic peg and light-gray round hole with blue tape around the board.",
    "A cylindrical yellow peg entering a light-gray circular recess with a blue tape border.",
    "A yellow peg being aligned with a light-gray target that has blue markings on a flat surface.",
    "A yellow peg approaching a light-gray assembly target marked with blue.",
    "A yellow cylindrical peg inserted into a round light-gray hole on a square board with blue tape edges.",
    "A yellow peg reoriented to align with a light-gray circular hole bordered with blue tape.",
    "A yellow cylindrical peg re-aligning to fit into a round light-gray hole with blue tape edges.",
]

# Same section, "PiH - Picking": 3 of the 13 prompts are published (the third without a final period).
PAPER_PIH_PICKING = [
    "A black robotic gripper is about to pick up a yellow peg.",
    "A robotic pick-up: a black gripper and a yellow peg object.",
    "A black robotic gripper reaching toward a yellow cylindrical dowel",
]


def test_placing_prompts_are_the_papers_full_list_without_the_exact_repeat():
    assert len(PAPER_PIH_PLACING) == 18
    assert list(PROMPT_SETS["pih_place"]) == list(dict.fromkeys(PAPER_PIH_PLACING))
    assert len(PROMPT_SETS["pih_place"]) == 17


def test_picking_prompts_are_the_papers_published_ones():
    assert list(PROMPT_SETS["pih_pick"]) == PAPER_PIH_PICKING


def test_every_prompt_is_drawn_for_some_episode():
    for name, prompts in PROMPT_SETS.items():
        assert {prompt_for_episode(i, name) for i in range(len(prompts))} == set(prompts)
