"""ReaSoN's four submodules, one module each, plus the per-frame perception they share (the models
that answer their calls are `pipeline.models`; the methods built from them, `pipeline.run.methods`).

- `descriptor`: Activity Descriptor (set-of-marks images, calls 1 and 2)
- `context`: Interaction Context Estimator (head pose, frustum, silhouette occlusion index)
- `solver`: Activity Solver (call 3 over the partial 3DSG a person can see)
- `consolidate`: Activity Consolidation (frames, counts, pruning)

and the contract with the models that answer the calls: `calls` (a call, its outcome, the
`Reasoner` interface), `answers` (the answers' schemas), `observations` (what a call's context
holds). The back ends in `pipeline.models` implement it; nothing here imports them.
"""
