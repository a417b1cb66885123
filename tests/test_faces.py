"""synth.people.face on the camera path's clock: idle faces move a little, speakers pause."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from s3dsg.entities import HumanState
from s3dsg.errors import InputError
from s3dsg.geometry import Box3D
from s3dsg.scene import HumanFrame, ScenePerson, SceneRecord
from synth.config import FacesConfig, load_config
from synth.people import body as bm
from synth.people import face_mesh, place_person, sample_phenotype
from synth.people.face import face_track, timed_faces

CFG = FacesConfig()
FRAME_S = 0.8  # the small preset's frame spacing along its camera path (60 frames over ~47 s)


@pytest.fixture(scope="module")
def seated():
    rng = np.random.default_rng(3)
    return place_person("sitting", sample_phenotype(rng), (1.0, 2.0, 0.45), (0.0, -1.0, 0.0), 0.45, rng=rng)


def _times(n: int = 60, step: float = FRAME_S) -> np.ndarray:
    return np.arange(n) * step


def _mouth_motion(body, track) -> float:
    """Mean frame-to-frame displacement (m) of the vertices a jaw opening moves."""
    open_mouth = face_mesh(body, {"jawOpen": 0.5}).vertices
    mouth = np.linalg.norm(open_mouth - body.mesh.vertices, axis=1) > 1e-4
    meshes = [face_mesh(body, f).vertices[mouth] for f in track]
    return float(np.mean([np.linalg.norm(b - a, axis=1).mean() for a, b in itertools.pairwise(meshes)]))


def test_non_speakers_mouth_motion_is_nonzero_and_below_speakers(seated):
    listener = face_track(False, "listening", _times(30), np.random.default_rng(0), CFG)
    speaker = face_track(True, "talking", _times(30), np.random.default_rng(0), CFG)
    quiet, talk = _mouth_motion(seated, listener), _mouth_motion(seated, speaker)
    assert 0.0 < quiet < 0.35 * talk, (quiet, talk)


def test_blinks_at_the_activity_rate_and_last_a_blink():
    fine = _times(12_000, 0.05)  # 10 minutes at 20 Hz
    for activity, rate in (("resting", 17.0), ("reading a book", 4.5), ("listening", 26.0)):
        track = face_track(False, activity, fine, np.random.default_rng(5), CFG)
        lids = np.array([f["eyeBlinkLeft"] for f in track])
        assert lids.max() == pytest.approx(1.0, abs=0.2)
        blinks = int(np.sum((lids[1:] > 0) & (lids[:-1] == 0)))
        assert abs(blinks / 10.0 - rate) < 0.35 * rate + 1.5, (activity, blinks)
        # each blink shuts the lids for 0.1-0.4 s: the lids are moving ~rate x 0.25 s of the time
        share = float(np.mean(lids > 0))
        assert share < rate / 60.0 * 0.45, (activity, share)
    asleep = face_track(False, "napping", _times(), np.random.default_rng(5), CFG)
    assert all(f["eyeBlinkLeft"] == 1.0 and f["mouthSmileLeft"] == 0.0 for f in asleep)


def test_speakers_pause_and_listen():
    fine = _times(6_000, 0.05)  # 5 minutes
    track = face_track(True, "talking", fine, np.random.default_rng(2), CFG)
    idle = face_track(False, "talking", fine, np.random.default_rng(2), CFG)
    jaw = np.array([f["jawOpen"] for f in track])
    rest = max(f["jawOpen"] for f in idle)
    # a speaker's jaw goes beyond a breath only within talkspurts; the pauses are long
    loud = jaw > rest + 0.05
    share = CFG.talk_spurt_s / (CFG.talk_spurt_s + CFG.speaker_pause_s)
    assert 0.25 < float(np.mean(loud)) < share
    edges = np.diff(np.r_[0, (~loud).astype(int), 0])
    quiet_runs = (np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)) * 0.05
    assert np.sum(quiet_runs > 2.0) >= 5  # silences of seconds: the other one talks
    assert jaw.max() <= 0.6


def test_eaters_chew():
    t = _times(200, 0.05)
    eating = np.array([f["jawOpen"] for f in face_track(False, "eating", t, np.random.default_rng(0), CFG)])
    resting = np.array([f["jawOpen"] for f in face_track(False, "resting", t, np.random.default_rng(0), CFG)])
    assert resting.max() <= CFG.breath_jaw + 1e-9
    assert eating.max() > CFG.breath_jaw + 0.5 * CFG.chew_jaw
    spectrum = np.abs(np.fft.rfft(eating - eating.mean()))
    peak = np.fft.rfftfreq(len(t), 0.05)[int(np.argmax(spectrum))]
    assert CFG.chew_hz[0] - 0.1 <= peak <= CFG.chew_hz[1] + 0.1


def test_same_seed_same_faces_and_rates_of_zero_still():
    a = face_track(True, "talking", _times(), np.random.default_rng(7), CFG)
    assert a == face_track(True, "talking", _times(), np.random.default_rng(7), CFG)
    assert a != face_track(True, "talking", _times(), np.random.default_rng(8), CFG)
    zero = FacesConfig(blinks_per_min_rest=0.0, smiles_per_min=0.0, breath_jaw=0.0)
    still = face_track(False, "resting", _times(), np.random.default_rng(7), zero)
    assert all(v == 0.0 for f in still for v in f.values())


def _person(pid: str, speaking: bool) -> ScenePerson:
    head, gaze = (0.0, 0.0, 1.2), (1.0, 0.0, 0.0)
    return ScenePerson(
        id=pid,
        instance_id=1,
        box=Box3D.from_bounds((-0.3, -0.3, 0.0), (0.3, 0.3, 1.3)),
        state=HumanState(posture="sitting", head_position=head, gaze_direction=gaze, activity="listening"),
        scenario="conversation",
        speaking=speaking,
        track=[HumanFrame(frame=i, head_position=head, gaze_direction=gaze) for i in range(6)],
    )


def test_idle_off_leaves_the_record_and_on_redraws_every_face():
    record = SceneRecord.model_construct(humans=[_person("person_0", True), _person("person_1", False)])
    assert timed_faces(record, _times(6), FacesConfig(idle=False), seed=3) is record
    moved = timed_faces(record, _times(6), CFG, seed=3)
    listener = moved.humans[1].track
    assert [f.frame for f in listener] == list(range(6)) and listener[0].head_position == (0.0, 0.0, 1.2)
    assert len({tuple(sorted(f.facial_actions.items())) for f in listener}) > 1
    again = timed_faces(record, _times(6), CFG, seed=3)
    assert [f.facial_actions for f in again.humans[1].track] == [f.facial_actions for f in listener]
    # a path of other frames than the composed track (a stage rendered with other --frames)
    # gets a track of its own frames, each with the still body's head
    short = timed_faces(record, _times(3), CFG, seed=3, frames=[0, 2, 7]).humans[1].track
    assert [f.frame for f in short] == [0, 2, 7] and {f.head_position for f in short} == {(0.0, 0.0, 1.2)}
    with pytest.raises(ValueError, match="2 frames for 3 frame times"):
        timed_faces(record, _times(3), CFG, seed=3, frames=[0, 1])


def test_zero_idle_actions_keep_the_first_builds_bytes(seated):
    face = {"jawOpen": 0.3, "mouthClose": 0.1}
    still = face_mesh(seated, face).vertices
    same = face_mesh(seated, {**face, "eyeBlinkLeft": 0.0, "mouthSmileRight": 0.0}).vertices
    assert still.tobytes() == same.tobytes()
    blink = face_mesh(seated, {"eyeBlinkLeft": 1.0, "eyeBlinkRight": 1.0}).vertices
    moved = np.linalg.norm(blink - seated.mesh.vertices, axis=1) > 1e-4
    assert moved.any()
    assert np.all(np.linalg.norm(blink[moved] - seated.head_position, axis=1) < 0.08)  # the eyelids
    with pytest.raises(ValueError, match="facial actions must be among"):
        bm.forward(seated.phenotype, None, {"eyeWideLeft": 1.0})


def test_faces_config_in_presets_and_bad_ranges(tmp_path):
    assert load_config("tiny").faces.idle
    path = tmp_path / "c.toml"
    path.write_text("[faces]\nblink_s = [0.4, 0.1]\n")
    with pytest.raises(InputError, match=r"faces\.blink_s"):
        load_config("tiny", path)
    path.write_text("[faces]\nidle = false\n")
    assert not load_config("tiny", path).faces.idle


def test_the_face_basis_matches_the_body_model(seated):
    """Faces re-posed from the per-body basis equal the model's own forward pass (both builds),
    and an unknown action or an idle one forced into the speech build is refused."""
    from synth.people.face_basis import face_basis, posed_vertices
    from synth.people.skeleton import transform_points

    rng = np.random.default_rng(11)
    for trial in range(8):
        actions = bm.ALL_FACIAL_ACTIONS if trial % 2 else bm.FACIAL_ACTIONS
        facial = {a: float(rng.uniform(0.0, 0.9)) for a in actions if rng.uniform() < 0.7}
        model = bm.forward(seated.phenotype, seated.rotations, facial).vertices
        want = transform_points(seated.root_transform, model)
        got = posed_vertices(seated.phenotype, seated.rotations, seated.root_transform, facial)
        assert np.abs(got - want).max() < 1e-9
    still = posed_vertices(seated.phenotype, seated.rotations, seated.root_transform, {})
    assert np.array_equal(still, seated.mesh.vertices)  # no action: the placed body itself
    basis = face_basis(seated.phenotype, seated.rotations, seated.root_transform, idle_build=True)
    assert all(0 < len(rows) < len(still) // 2 for rows, _ in basis.moves.values())  # local
    with pytest.raises(ValueError, match="facial actions"):
        posed_vertices(seated.phenotype, seated.rotations, seated.root_transform, {"wink": 1.0})
    with pytest.raises(ValueError, match="idle build"):
        bm.forward(seated.phenotype, seated.rotations, {"eyeBlinkLeft": 1.0}, idle_build=False)
