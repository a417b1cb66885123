"""Views of a scene for people: the dataset's viser page and the top-down plan image."""
