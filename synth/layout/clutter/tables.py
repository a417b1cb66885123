"""What goes where: for each kind of support, how many things it carries at density 1 and
which (asset kinds of the manifest, weighted); the same for a room's floor and walls, and
the props each scenario's activity wants at hand. Editing a line here changes what homes hold;
a kind the manifest lacks is skipped."""

from __future__ import annotations

Choices = tuple[tuple[str, float], ...]

_TABLE_TOP: Choices = (
    ("book", 2), ("magazine", 2), ("cup", 2), ("glass", 1.5), ("remote", 1.5), ("vase", 1), ("candle", 1),
    ("fruit_bowl", 1), ("tray", 0.7), ("board_game", 0.5), ("tissue_box", 0.7), ("phone", 0.7),
    ("tablet", 0.7), ("game_controller", 0.5), ("bowl", 0.6), ("bottle", 0.6), ("notepad", 0.6),
    ("headphones", 0.4), ("flower_pot", 0.6), ("photo_frame", 0.4),
)  # fmt: skip
_DINING: Choices = (
    ("plate", 2), ("cup", 1.5), ("glass", 2), ("bowl", 1.5), ("fruit_bowl", 1), ("bottle", 1.2),
    ("water_bottle", 0.8), ("vase", 1), ("candle", 0.8), ("bread", 0.6), ("apple", 0.8), ("orange", 0.6),
    ("banana", 0.6), ("jar", 0.6), ("magazine", 0.4), ("phone", 0.4), ("tray", 0.4), ("notepad", 0.3),
)  # fmt: skip
_COUNTER: Choices = (
    ("kettle", 1), ("toaster", 1), ("microwave", 0.8), ("coffee_maker", 0.8), ("paper_towels", 0.8),
    ("cutting_board", 1.2), ("knife", 0.8), ("wooden_spoon", 0.6), ("spatula", 0.5), ("bowl", 1.2),
    ("jar", 1.5), ("bottle", 1.2), ("water_bottle", 0.6), ("glass", 1), ("cup", 1), ("plate", 0.8),
    ("fruit_bowl", 0.8), ("apple", 0.6), ("orange", 0.6), ("banana", 0.6), ("bread", 0.6),
    ("pot", 0.4), ("tray", 0.4), ("plant_small", 0.4), ("towel", 0.6),
)  # fmt: skip
_DESK: Choices = (
    ("monitor", 1.2), ("keyboard", 1), ("mouse", 1), ("notepad", 1.5), ("book", 1.5), ("pen_holder", 1),
    ("cup", 1.2), ("lamp_small", 0.6), ("headphones", 0.6), ("phone", 0.6), ("tablet", 0.5),
    ("photo_frame", 0.6), ("water_bottle", 0.6), ("plant_small", 0.5), ("speaker", 0.4), ("storage_box", 0.3),
    ("alarm_clock", 0.2), ("magazine", 0.4),
)  # fmt: skip
_NIGHTSTAND: Choices = (
    ("alarm_clock", 1.5), ("book", 1.5), ("glass", 1.2), ("phone", 1), ("photo_frame", 0.8),
    ("candle", 0.6), ("water_bottle", 0.6), ("tissue_box", 0.6), ("magazine", 0.4), ("vase", 0.3),
    ("headphones", 0.3), ("tablet", 0.3),
)  # fmt: skip
_TV_STAND: Choices = (
    ("speaker", 1.5), ("game_console", 1.2), ("remote", 1.2), ("photo_frame", 1), ("plant_small", 0.8),
    ("vase", 0.6), ("candle", 0.6), ("storage_box", 0.6), ("book", 0.6), ("game_controller", 0.8),
    ("basket", 0.4),
)  # fmt: skip
_SHELF: Choices = (
    ("photo_frame", 1.5), ("vase_empty", 1), ("vase", 0.6), ("storage_box", 1.2), ("basket", 1),
    ("candle", 0.8), ("plant_small", 0.8), ("flower_pot", 0.6), ("jar", 0.5), ("board_game", 0.8),
    ("teddy_bear", 0.5), ("toy_blocks", 0.4), ("alarm_clock", 0.4), ("speaker", 0.3), ("headphones", 0.3),
    ("magazine", 0.6), ("notepad", 0.4), ("ball", 0.2),
)  # fmt: skip
_SEAT: Choices = (
    ("cushion", 3), ("blanket", 1.2), ("remote", 0.6), ("magazine", 0.5), ("book", 0.4), ("phone", 0.3),
    ("teddy_bear", 0.2), ("handbag", 0.3), ("tablet", 0.2),
)  # fmt: skip
_BED: Choices = (
    ("cushion", 2), ("teddy_bear", 1), ("blanket", 1), ("clothes", 1.2), ("book", 0.8), ("towel", 0.5),
    ("phone", 0.4), ("tablet", 0.4), ("magazine", 0.4), ("handbag", 0.3), ("backpack", 0.2),
)  # fmt: skip
_FRIDGE_TOP: Choices = (("basket", 1), ("storage_box", 1), ("bottle", 0.5), ("bread", 0.3))

# support kind (the furniture template's name) -> (things at density 1, choices)
SURFACES: dict[str, tuple[float, Choices]] = {
    "coffee_table": (5, _TABLE_TOP),
    "dining_table": (7, _DINING),
    "kitchen_counter": (7, _COUNTER),
    "desk": (8, _DESK),
    "nightstand": (4, _NIGHTSTAND),
    "tv_stand": (4, _TV_STAND),
    "bookshelf": (10, _SHELF),
    "sofa": (4, _SEAT),
    "armchair": (2, _SEAT),
    "bed": (4, _BED),
    "fridge": (1, _FRIDGE_TOP),
}

# room type -> (floor things at density 1, choices); they stand against the walls
FLOORS: dict[str, tuple[float, Choices]] = {
    "living_room": (3, (("basket", 1), ("ball", 0.6), ("backpack", 0.6), ("shoes", 0.6), ("cushion", 0.5),
                        ("storage_box", 0.8), ("plant_small", 0.6), ("trash_bin", 0.5), ("toy_blocks", 0.5))),
    "kitchen": (2, (("trash_bin", 2), ("basket", 0.8), ("storage_box", 0.5), ("water_bottle", 0.4))),
    "bedroom": (5, (("laundry_basket", 1.5), ("shoes", 1.5), ("slippers", 1.5), ("backpack", 0.8),
                    ("handbag", 0.6), ("clothes", 0.6), ("storage_box", 0.6), ("ball", 0.3),
                    ("trash_bin", 0.4))),
    "study": (4, (("trash_bin", 2), ("backpack", 1), ("storage_box", 1), ("basket", 0.6), ("shoes", 0.4))),
}  # fmt: skip

# room type -> (wall things at density 1, choices)
WALLS: dict[str, tuple[float, Choices]] = {
    "living_room": (3, (("painting", 3), ("mirror", 1), ("wall_clock", 1), ("poster", 0.6))),
    "kitchen": (2, (("wall_clock", 2), ("painting", 1), ("poster", 0.5))),
    "bedroom": (4, (("painting", 2), ("mirror", 1.5), ("poster", 1), ("wall_clock", 0.6))),
    "study": (4, (("poster", 1.5), ("painting", 1.5), ("wall_clock", 1.2), ("mirror", 0.4))),
}

CURTAIN_SHARE = 0.8  # windows that have curtains (a pair, one each side)

# (frame, target class or "*") of a person's relation -> the props that activity wants within
# reach, on the support nearest the person's hands
ACTIVITY_PROPS: dict[tuple[str, str], tuple[str, ...]] = {
    ("SEE", "tv"): ("remote",),
    ("COOK", "*"): ("cutting_board", "knife", "bowl"),
    ("USE", "laptop"): ("cup", "notepad", "mouse"),
    ("READ", "*"): ("cup",),
    ("REST", "bed"): ("glass",),
    ("REST", "sofa"): ("remote", "magazine"),
    ("SIT", "chair"): ("glass", "plate"),
}
