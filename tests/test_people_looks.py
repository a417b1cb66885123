"""People who look like what they do: a grasp closes the holding hand, the held thing sits in
and moves with that hand, conversations draw gestures from a library, hair and shoes have
volume."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from synth.people import place_person, sample_phenotype
from synth.people import poses as pz
from synth.people.appearance import HAIR_THICKNESS, part_split

HOLDING = ("sitting_remote", "standing_cup", "standing_phone", "cooking", "sitting_reading")


def _person(pose: str, seed: int = 0, height: float | None = None):
    rng = np.random.default_rng(seed)
    spec = pz.get_pose(pose)
    h = {"standing": 0.0, "sitting": 0.45, "lying": 0.55}[spec.posture] if height is None else height
    return place_person(pose, sample_phenotype(rng), (0.0, 0.0, h), (0.0, 1.0, 0.0), h, rng=rng)


@pytest.mark.parametrize("pose", HOLDING)
def test_a_holding_hand_closes_its_fingers(pose) -> None:
    spec = pz.get_pose(pose)
    body = _person(pose)
    side = "R" if spec.held_hand == "right" else "L"
    for k in (2, 3, 4, 5):
        # Each finger joint turned by the grasp: the rotation is no longer the identity.
        assert f"finger{k}-2.{side}" in body.pose, f"finger {k} of {pose} is straight"
    other = "L" if side == "R" else "R"
    if spec.held_hand != "both":
        assert not any(b.startswith("finger") and b.endswith(other) for b in body.pose)


def _held(pose: str, kind: str, seed: int):
    from synth.assets.manifest import load_manifest
    from synth.assets.textures import sample_palette
    from synth.home.catalog import Catalog
    from synth.home.people_stage import _held_object
    from synth.layout.furniture import HomeBuilder

    rng = np.random.default_rng(seed)
    body = _person(pose, seed)
    builder = HomeBuilder(Catalog(load_manifest(), sample_palette(np.random.default_rng(0))))
    plan = SimpleNamespace(pose=pose, facing=np.array([0.0, 1.0, 0.0]))
    return body, _held_object(builder, kind, body, plan, "person_0", rng)


@pytest.mark.parametrize(
    ("pose", "kind"),
    [
        ("sitting_remote", "remote"),
        ("standing_cup", "cup"),
        ("cooking", "spatula"),
        ("standing_phone", "phone"),
    ],
)
def test_the_held_thing_is_in_the_hand_and_moves_with_it(pose, kind) -> None:
    offsets, palms = [], []
    for seed in range(4):  # each draw poses the arm a little differently
        body, item = _held(pose, kind, seed)
        palm = body.hand_positions["right"]
        centre = item.to_world((0.0, 0.0, item.size[2] / 2))
        assert np.linalg.norm(centre - palm) < 0.16, (
            f"{kind} is {np.linalg.norm(centre - palm):.2f} m from the palm"
        )
        offsets.append(centre - palm)
        palms.append(palm)
    spread_palm = np.ptp(np.array(palms), axis=0).max()
    spread_offset = np.ptp(np.array(offsets), axis=0).max()
    assert spread_palm > 0.01  # the hands did move between draws
    assert spread_offset < spread_palm  # and the thing moved with them


def test_a_phone_in_the_hand_faces_the_eyes() -> None:
    body, item = _held("standing_phone", "phone", 1)
    top = item.pose[:3, :3] @ np.array([0.0, 0.0, 1.0])
    centre = item.to_world((0.0, 0.0, item.size[2] / 2))
    to_eyes = body.head_position - centre
    assert top @ to_eyes / np.linalg.norm(to_eyes) > 0.95


def test_conversations_draw_their_gestures_from_the_library() -> None:
    rng = np.random.default_rng(0)
    talking = {pz.gesture("talking", rng) for _ in range(40)}
    listening = {pz.gesture("listening", rng) for _ in range(40)}
    assert talking == set(pz.GESTURES["talking"]) and listening == set(pz.GESTURES["listening"])
    for name in (*talking, *listening):
        assert pz.get_pose(name).posture == "standing"
    # Different gestures put the hands in different places.
    hands = {n: _person(n).hand_positions["right"] for n in pz.GESTURES["talking"]}
    gaps = [np.linalg.norm(hands[a] - hands[b]) for a in hands for b in hands if a < b]
    assert min(gaps) > 0.05


def test_hair_and_shoes_stand_off_the_body() -> None:
    for seed in range(6):
        body = _person("standing", seed)
        looks = body.appearance
        if not looks.hair:
            continue
        whole = body.mesh.vertices
        hair = next(p for p in body.parts if p.name.endswith("_hair"))
        verts, _ = part_split(looks, "hair")
        lift = np.linalg.norm(hair.vertices - whole[verts], axis=1)
        assert lift.max() == pytest.approx(HAIR_THICKNESS[int(looks.long_hair)], rel=0.05)
        assert lift.min() < 1e-9  # its rim meets the skin
        shoes = next(p for p in body.parts if p.name.endswith("_shoes"))
        sverts, _ = part_split(looks, "shoes")
        # The soles stay where they stand.
        assert shoes.vertices[:, 2].min() == pytest.approx(whole[sverts][:, 2].min(), abs=1e-3)
        return
    pytest.fail("no person with hair in six draws")
