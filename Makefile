# spacebot: the two commands a newcomer needs are `make demo` and `make test`.
VENV   ?= .venv
PY     := $(VENV)/bin/python
SB     := $(VENV)/bin/spacebot
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: setup demo test test-fast bench sweep clean urdf filters calibrate sweeps golden

setup:            ## create .venv, install pinned wheels, build spacebot_msgs (idempotent)
	@bash scripts/setup.sh

demo: setup       ## run the main job and print its summary
	@bash scripts/demo.sh

test: setup       ## the whole test suite (what CI runs)
	@bash scripts/test.sh

bench: setup      ## benchmarks, one JSON object
	@$(SB) bench

filters: setup    ## 20-seed Monte Carlo of both filters (accuracy, NEES), about 1 min
	@$(SB) filters --seeds 20 --out runs/filters_mc20.json

calibrate: setup  ## record 4 contact-free bags (30 s) and calibrate thresholds from them
	@for s in 101 102; do for sc in contact_free_motion contact_free_hold; do \
	  rm -rf runs/calib/$$sc-$$s; $(SB) sim --scenario config/scenarios/$$sc.yaml --seed $$s --duration 30 \
	  --record runs/calib/$$sc-$$s --quiet; done; done
	@$(SB) calibrate runs/calib/*/ --out runs/calib/observer_calibrated.yaml

sweeps: setup     ## the long checks: 20 x 60 s false alarms, 50-contact isolation sweep, actuation-delay sweep, 40-contact reaction sweeps (fixed, drifting, free obstacles)
	@$(SB) sweep false-alarms --seeds 10 --out runs/false_alarms.json
	@$(SB) sweep isolation --contacts 50 --out runs/isolation_sweep.json
	@$(SB) sweep delay --out runs/delay_sweep.json
	@$(SB) sweep reaction --contacts 40 --out runs/reaction_sweep.json
	@$(SB) sweep reaction --contacts 40 --obstacle drifting --latches 0.1 --out runs/reaction_sweep_drifting.json
	@$(SB) sweep reaction --contacts 40 --obstacle free --latches 0.1 --out runs/reaction_sweep_free.json

golden: setup     ## regenerate test/data golden bags (commit them with the change that needs it)
	@bash scripts/make_golden.sh

urdf: setup       ## regenerate config/robot.urdf from config/robot_description.yaml
	@$(PY) -m spacebot.model.urdf_gen

clean:
	rm -rf build runs
