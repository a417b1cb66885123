"""People: the anny body model, a pose library, placement on supports (posing and gaze in `place`,
looks in `appearance`, penetration tests in `collision`), faces that move.

Importing this package imports neither torch nor anny: they load on the first pose.
"""

from synth.people.appearance import PART_NAMES, Appearance, sample_appearance
from synth.people.body import FACIAL_ACTIONS, PHENOTYPE_KEYS, get_model, sample_phenotype
from synth.people.collision import Obstacle, bodies_overlap, penetrates, penetration_depth, prepare_obstacle
from synth.people.face import face_mesh, face_parts, facial_track, head_track
from synth.people.place import PlacedBody, place_person
from synth.people.poses import POSES, PoseSpec, get_pose, pose_names, sample_pose

__all__ = [
    "FACIAL_ACTIONS",
    "PART_NAMES",
    "PHENOTYPE_KEYS",
    "POSES",
    "Appearance",
    "Obstacle",
    "PlacedBody",
    "PoseSpec",
    "bodies_overlap",
    "face_mesh",
    "face_parts",
    "facial_track",
    "get_model",
    "get_pose",
    "head_track",
    "penetrates",
    "penetration_depth",
    "place_person",
    "pose_names",
    "prepare_obstacle",
    "sample_appearance",
    "sample_phenotype",
    "sample_pose",
]
