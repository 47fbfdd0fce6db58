# spacebot: the two commands a newcomer needs are `make demo` and `make test`.
VENV   ?= .venv
PY     := $(VENV)/bin/python
SB     := $(VENV)/bin/spacebot
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: setup demo test test-fast bench sweep clean urdf

setup:            ## create .venv, install pinned wheels, build spacebot_msgs (idempotent)
	@bash scripts/setup.sh

demo: setup       ## run the main job and print its summary
	@bash scripts/demo.sh

test: setup       ## the whole test suite (what CI runs)
	@bash scripts/test.sh

bench: setup      ## benchmarks, one JSON object
	@$(SB) bench

urdf: setup       ## regenerate config/robot.urdf from config/robot_description.yaml
	@$(PY) -m spacebot.model.urdf_gen

clean:
	rm -rf build runs
