"""The clutter stage's parts: a support's surfaces from above (`heightfield`), upright boxes
and their overlap (`boxes`), where one thing may go (`spots`) and what goes where (`tables`).
The stage itself, which needs the people, is `synth.home.clutter_stage`."""
