"""`s3dsg pipeline view`: a browser viewer of a run folder.

`run_view` turns the run (and optionally its ground truth) into plain data to draw; `server`
puts it on a viser page and holds the click command.
"""
