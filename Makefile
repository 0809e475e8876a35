# Every target creates or refreshes .venv by itself.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: setup test flight bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	$(PY) -m stack.compiled
	touch $(STAMP)

setup: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

# The main job: the SITL stack (lpv-fly: plant + autopilot, lockstep at FLIGHT_SPEED x real time;
# setpoints are scheduled on vehicle time) flies thesis scenario 1 through gcs_scripts/fly_scenario.py
# over MAVLink, on the autopilot's EKF with realistic sensors (FLIGHT_SENSORS); metrics table on
# stdout, figure + telemetry CSV + JSON in $(FLIGHT_OUT).
FLIGHT_OUT ?= build/flight
FLIGHT_SPEED ?= 2
FLIGHT_SENSORS ?= --noise realistic --no-ground-truth
flight: $(STAMP)
	rm -rf $(FLIGHT_OUT) && mkdir -p $(FLIGHT_OUT)
	$(VENV)/bin/lpv-fly --speed $(FLIGHT_SPEED) $(FLIGHT_SENSORS) --params-file $(FLIGHT_OUT)/params.json \
	    --gcs-port 0 --offboard-port 0 --gcs-local-port 0 --offboard-local-port 0 --plant-port 0 \
	    -- sh -c '$(PY) gcs_scripts/fly_scenario.py --url udpin:127.0.0.1:$$LPV_OFFBOARD_PORT --scenario 1 --out $(FLIGHT_OUT)'

bench: $(STAMP)
	$(PY) benchmarks/synthesis.py

clean:
	rm -rf $(VENV) .pytest_cache
