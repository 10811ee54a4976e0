# The two commands of the README:
#   make run    install into .venv and open the demo on the default scene
#   make test   install into .venv (with the test extras) and run the tests
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
STAMP   = $(VENV)/.installed

.PHONY: run test capture screenshots bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/psmlab

# Tests render on Mesa llvmpipe through EGL; the real-window test runs under Xvfb (xvfb-run).
test: $(STAMP)
	$(BIN)/python -m pytest -q

# The README's pictures, made by the capture command (never by hand).
screenshots: $(STAMP)
	$(BIN)/psmlab capture --size 960x540 --out screenshots/default.png

bench: $(STAMP)
	$(BIN)/psmlab bench --suite all --out bench-out

clean:
	rm -rf $(VENV) tests/_out .pytest_cache
