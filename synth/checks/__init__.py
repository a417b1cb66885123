"""Checks and figures of datasets: the dataset contract, camera figures, benchmark coverage."""
