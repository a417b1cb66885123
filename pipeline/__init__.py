"""Job 3: the paper's ReaSoN method and its evaluation; the folders are listed in docs/pipeline.md."""
