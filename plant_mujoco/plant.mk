# MuJoCo plant: include from the root Makefile (`include plant_mujoco/plant.mk`) and
# add `py-test` to `test`. Python 3.11; pins in plant_mujoco/requirements.txt.
PYTHON ?= python3
VENV ?= .venv

.PHONY: py-venv py-test

$(VENV)/.installed: plant_mujoco/requirements.txt plant_mujoco/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q -r plant_mujoco/requirements.txt
	$(VENV)/bin/pip install -q --no-deps -e plant_mujoco
	touch $@

py-venv: $(VENV)/.installed

py-test: py-venv
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(VENV)/bin/python -m pytest -q tests/python
