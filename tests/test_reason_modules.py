"""ReaSoN's submodules on hand-built cases whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.config import ContextConfig
from pipeline.reason.consolidate import Consolidator, Observation, keep_threshold
from pipeline.reason.context import HeadPose, SceneEntity, visible_entities


def _box_surface(lower, upper, step=0.02) -> np.ndarray:
    """Points on the six faces of an axis-aligned box."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    axes = [np.arange(lower[i], upper[i] + 1e-9, step) for i in range(3)]
    pts = []
    for i in range(3):
        j, k = [a for a in range(3) if a != i]
        gj, gk = np.meshgrid(axes[j], axes[k], indexing="ij")
        for value in (lower[i], upper[i]):
            face = np.zeros((gj.size, 3))
            face[:, i], face[:, j], face[:, k] = value, gj.ravel(), gk.ravel()
            pts.append(face)
    return np.concatenate(pts)


def _head_looking(position, direction) -> HeadPose:
    """A head at `position` gazing along `direction` (horizontal), +Y of the head frame down."""
    z = np.asarray(direction, float) / np.linalg.norm(direction)
    x = np.cross(z, [0.0, 0.0, 1.0])  # right = gaze x up ... then y = z x x points down
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return HeadPose(np.asarray(position, float), np.stack([x, y, z], axis=1))


def _entity(name, lower, upper, person=False) -> SceneEntity:
    return SceneEntity(name, "person" if person else name, _box_surface(lower, upper), 0.02, person)


def test_head_frame_has_y_down():
    head = _head_looking((0, 0, 1.5), (1, 0, 0))
    assert np.allclose(head.rotation[:, 1], (0, 0, -1))
    assert np.isclose(np.linalg.det(head.rotation), 1.0)


def test_soi_of_a_box_half_hidden_behind_another_is_about_half():
    head = _head_looking((0.0, 0.0, 1.0), (1, 0, 0))
    far = _entity("far", (4.0, -0.5, 0.5), (4.2, 0.5, 1.5))  # 1 m wide, centred on the gaze
    near = _entity("near", (2.0, -0.6, 0.2), (2.1, 0.0, 1.8))  # hides the far box's left half (y<0)
    seen = {v.entity: v for v in visible_entities(head, [far, near], ContextConfig(width=256))}
    assert seen["near"].visibility > 0.95
    assert seen["far"].visibility == pytest.approx(0.5, abs=0.1)


def test_soi_of_an_unhidden_box_is_one_and_of_a_box_behind_a_wall_zero():
    head = _head_looking((0.0, 0.0, 1.0), (1, 0, 0))
    box = _entity("box", (3.0, -0.3, 0.7), (3.3, 0.3, 1.3))
    wall = _entity("wall", (2.0, -3.0, 0.0), (2.05, 3.0, 2.6))
    alone = {v.entity: v for v in visible_entities(head, [box], ContextConfig())}
    assert alone["box"].visibility > 0.95
    assert alone["box"].bearing_deg < 2 and alone["box"].distance == pytest.approx(3.0, abs=0.03)
    walled = {v.entity: v for v in visible_entities(head, [box, wall], ContextConfig())}
    assert walled.get("box") is None or walled["box"].visibility < 0.02


def test_a_person_facing_away_sees_nothing_in_front_of_the_others():
    # two people face each other across a TV; a third stands beside them facing away
    tv = _entity("tv", (3.0, -0.5, 0.8), (3.1, 0.5, 1.4))
    other = _entity("person_b", (1.5, 1.2, 0.0), (1.9, 1.6, 1.7), person=True)
    facing = _head_looking((0.0, 0.0, 1.6), (1, 0, 0))
    away = _head_looking((0.0, 0.0, 1.6), (-1, 0, 0))
    assert {v.entity for v in visible_entities(facing, [tv, other], ContextConfig())} == {"tv", "person_b"}
    assert visible_entities(away, [tv, other], ContextConfig()) == []


def test_range_limits_what_a_person_sees():
    head = _head_looking((0.0, 0.0, 1.0), (1, 0, 0))
    box = _entity("box", (5.0, -0.3, 0.7), (5.3, 0.3, 1.3))
    assert visible_entities(head, [box], ContextConfig(range_m=4.0)) == []


def test_pruning_rule_on_given_counts():
    c = Consolidator(tau=0.4, n_min=2)
    obs = []
    for n, (target, phrase) in zip(
        (10, 4, 3, 1),
        [("sofa", "sitting on"), ("tv", "watching"), ("tv", "looking at"), ("lamp", "looking at")],
        strict=True,
    ):
        obs += [Observation(k, "person_1", target, phrase, "local") for k in range(n)]
    obs += [Observation(0, "person_2", "chair", "sitting on", "local")]  # one detection only: below N_min
    c.add(obs)
    edges = {(e.subject, e.object, e.frame): e for e in c.edges()}
    # "watching" and "looking at" the TV are one SEE edge of 7; threshold max(0.4 * 10, 2) = 4
    assert edges[("person_1", "tv", "SEE")].count == 7 and edges[("person_1", "tv", "SEE")].kept
    assert edges[("person_1", "sofa", "SIT")].kept
    assert not edges[("person_1", "lamp", "SEE")].kept
    assert not edges[("person_2", "chair", "SIT")].kept  # M = 1, threshold = N_min = 2
    assert edges[("person_1", "tv", "SEE")].phrase == "watching"
    assert keep_threshold(10, 0.4, 2) == 4.0 and keep_threshold(3, 0.4, 2) == 2.0
    assert all(e.kept for e in c.edges(prune=False))
