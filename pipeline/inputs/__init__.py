"""What the pipeline reads: the robot's view of a dataset (`dataset`), per-frame detections
(`detections/`, `DETECTORS`), head observations (`heads/`, `HEAD_SOURCES`) and the restricted
reader of ConceptGraphs' pickles (`safe_pickle`)."""
