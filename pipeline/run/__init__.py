"""`s3dsg pipeline run`: one method over one dataset, into a run folder.

- `cli`: the click command; `orchestrate`: the two passes (perception, then reasoning) and the writes
- `methods`: the table of methods (`METHODS`), one function per frame each
- `frame`: what a method returns per frame and the contexts its calls get
- `scene_model`: what the run knows about the scene (object map, people, each frame's view)
- `people_reconstruction`: people as nodes, reconstructed from person masks over frames
- `graph_out`, `run_info`: the outputs (`graph.json` and clouds; `run.json`)
"""
