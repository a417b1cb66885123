"""The object 3D scene graph ReaSoN starts from: fused from detections, or imported."""
