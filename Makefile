.PHONY: setup test demo lint

# Sets up what is missing (apt packages, .venv, the project), then does the job.
setup:
	@bash scripts/setup.sh

test: setup
	@.venv/bin/ruff check .
	@.venv/bin/ruff format --check .
	@.venv/bin/python -m pytest -q --durations=15

demo: setup
	@bash scripts/demo.sh

lint: setup
	@.venv/bin/ruff check . && .venv/bin/ruff format --check .
