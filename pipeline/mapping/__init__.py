"""The object 3D scene graph ReaSoN starts from: fused from detections, or imported.

`MAP_IMPORTERS` is the table of map formats `pipeline map` imports, each
`name -> ("module:function", what the file is)`: the command gets one `--import-<name> FILE`
flag per entry, and the function is `(file, out_map_json, scene_id) -> ObjectMap`, writing
`map.json` and its `map_clouds/`. A new format is one module and one entry here.
"""

from __future__ import annotations

MAP_IMPORTERS: dict[str, tuple[str, str]] = {
    "conceptgraphs": (
        "pipeline.mapping.conceptgraphs_import:import_conceptgraphs_map",
        "a ConceptGraphs map (pcd_saves/full_pcd_*.pkl.gz)",
    ),
}
