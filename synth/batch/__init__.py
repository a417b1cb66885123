"""Benchmark batches (`s3dsg synth benchmark`): scene plans, `batch.json`, the runner, the
executors and the summary."""
