"""Functional queries: what the activities imply, by commonsense ("Who should the robot not
disturb?")."""

from __future__ import annotations

import numpy as np

from synth.home.ground_truth_queries.activity import far_talkers, social_groups
from synth.home.ground_truth_queries.candidates import Candidate, pick
from synth.home.ground_truth_queries.facts import Facts

FUNCTIONAL: dict[str, tuple[str, ...]] = {
    "hungry": (
        "Who is likely to want to eat some food?",
        "Who is probably waiting for a meal?",
        "Who will most likely want to be served food soon?",
    ),
    "not_disturb": (
        "Who should the robot not disturb?",
        "Whom should the robot avoid interrupting right now?",
        "Who would not want the robot to interrupt them at the moment?",
    ),
    "not_between": (
        "Which two people should the robot not walk between?",
        "Between which two people should the robot avoid passing?",
        "Which pair of people would the robot interrupt by driving between them?",
    ),
    "reading_light": (
        "Who might need the lights on to keep reading?",
        "Who would want a lamp switched on to see their book?",
        "Whom would the robot help by turning on a reading light?",
    ),
    "tv_view": (
        "Whom should the robot avoid walking in front of while the TV is on?",
        "Whose view of the TV would the robot block by crossing in front of the screen?",
        "Who would be annoyed if the robot stopped in front of the television?",
    ),
    "charger": (
        "Who would want a charger for their device?",
        "Whose device might need charging soon?",
        "Who could use a power bank right now?",
    ),
    "drink_in_bed": (
        "Who may want a drink brought to bed?",
        "Who might like a glass of water brought to their bed?",
        "Who would appreciate breakfast in bed?",
    ),
    "kitchen_help": (
        "Who might need help in the kitchen?",
        "Who would appreciate the robot fetching ingredients?",
        "Who might want an extra pair of hands at the stove?",
    ),
    "weather": (
        "Who could tell the robot what the weather is like outside?",
        "Who would notice first if it started raining?",
        "Who is best placed to see someone coming up to the house?",
    ),
    "closer_talk": (
        "Which two people would find it easier to talk if they were closer together?",
        "Which two people are probably raising their voices to hear each other?",
        "Which pair might want the robot to carry messages between them?",
    ),
}


def functional_candidates(f: Facts, rng: np.random.Generator) -> list[Candidate]:
    out = []
    for kind, answers in functional_answers(f).items():
        if answers:
            out.append(Candidate("functional", kind, pick(rng, FUNCTIONAL[kind]), answers))
    return out


def functional_answers(f: Facts) -> dict[str, tuple[str, ...]]:
    """Each functional kind's answer in this scene; empty where its rule does not settle one."""
    cooks = f.who(lambda h: f.does(h, "COOK"))
    # busy with something of their own that one should not interrupt either
    absorbed = f.who(
        lambda h: f.does(h, "READ") or f.does(h, "USE") or f.does(h, "COOK") or f.does(h, "SEE", "tv")
    )
    groups = social_groups(f)
    single_pair = groups[0] if len(groups) == 1 and len(groups[0]) == 2 else ()
    talking = bool(single_pair) and any(f.does(f.record.entity(h), "SPEAK", "person") for h in single_pair)
    far = far_talkers(f)
    return {
        # sitting and watching someone cook: waiting to eat
        "hungry": f.who(
            lambda h: f.does(h, "SIT") and any(t in cooks for t in f.targets(h, "SEE", "person"))
        ),
        # the only conversation, with nobody else absorbed in something
        "not_disturb": single_pair if talking and not absorbed else (),
        "not_between": single_pair,
        "reading_light": f.who(lambda h: f.does(h, "READ")),
        "tv_view": f.who(lambda h: f.does(h, "SEE", "tv")),
        "charger": f.who(lambda h: f.does(h, "USE", "phone") or f.does(h, "USE", "laptop")),
        "drink_in_bed": f.who(lambda h: f.does(h, "LIE", "bed")),
        "kitchen_help": cooks,
        "weather": f.who(lambda h: f.does(h, "SEE", "window")),
        "closer_talk": far[0] if len(far) == 1 else (),
    }
