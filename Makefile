# Quick start: `make demo` runs the main job on the bundled fixtures, `make test` runs the tests
# (pytest with the docstrings' doctests, mypy, the API reference with warnings as errors, and the
# packaging smoke test: the wheel and the sdist installed into fresh venvs and used outside the checkout).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# BlazePose for `toolkit detect` / `toolkit track` on videos; --no-deps: see docs/capture.md.
MEDIAPIPE := mediapipe==0.10.14
# Its heavy landmark model (`--detector blazepose-heavy`), from the npm package @mediapipe/pose (npm pack).
HEAVY_MODEL := $(PY) -m toolkit.capture.detectors install blazepose-heavy
NODE_STAMP := tests/node/node_modules/.installed

.PHONY: demo test unit typecheck docs smoke bench interop clean install-video

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test,docs,video,draco]"
	$(PY) -m pip install --quiet --no-deps "$(MEDIAPIPE)"
	$(HEAVY_MODEL)
	touch $(STAMP)

$(NODE_STAMP): tests/node/package.json tests/node/package-lock.json
	cd tests/node && npm ci --no-audit --no-fund --loglevel=error
	touch $(NODE_STAMP)

# The detector alone into the venv (`make install-video PY=other/python` for another Python).
install-video:
	$(PY) -m pip install --quiet -e ".[video]"
	$(PY) -m pip install --quiet --no-deps "$(MEDIAPIPE)"
	$(HEAVY_MODEL)

test: typecheck docs smoke unit

unit: $(STAMP) $(NODE_STAMP)
	$(PY) -m pytest -q

typecheck: $(STAMP)
	$(PY) -m mypy

# The API reference from the docstrings: build/docs/html/index.html.
docs: $(STAMP)
	$(PY) -m sphinx -W --keep-going -q -b html docs/api build/docs/html

smoke: $(STAMP)
	.ci/smoke $(PYTHON)

demo: $(STAMP)
	$(PY) -m toolkit.demo out

bench: $(STAMP)
	$(PY) bench/run.py

# Blender as a real consumer: bpy pins its own numpy, so it gets a venv of its own.
INTEROP_VENV := .interop-venv
$(INTEROP_VENV)/.installed:
	$(PYTHON) -m venv $(INTEROP_VENV)
	$(INTEROP_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(INTEROP_VENV)/bin/python -m pip install --quiet "bpy==4.5.*"
	touch $@

interop: $(STAMP) $(INTEROP_VENV)/.installed
	TOOLKIT_BPY_PYTHON=$(INTEROP_VENV)/bin/python $(PY) -m pytest -q -rA tests/interop

clean:
	rm -rf out .pytest_cache .hypothesis .mypy_cache build dist
