"""Composing a home: the named stages (`compose`), the people stage, the asset catalog, the files a
composed scene is written to, and the ground-truth queries of a scene."""
