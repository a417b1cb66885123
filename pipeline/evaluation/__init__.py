"""Scoring ReaSoN and its baselines as the paper does: relations (tables II, III) and queries (table IV).

`matching` voxelises point clouds and matches a run's nodes to ground-truth entities by IoU;
`relations` scores predicted activity relations and gives every miss its reason; `report`
writes report.json, report.md and misses.csv; `tables` the benchmark's tables and figure;
`queries` and `baselines` the social scene understanding queries.
"""
