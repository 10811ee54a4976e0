# The two commands of the README:
#   make run    install into .venv and open the demo on the default scene
#   make test   install into .venv (with the test extras) and run the tests
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
STAMP   = $(VENV)/.installed

.PHONY: run test capture screenshots technique-plots bench clean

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
DEBUG_VIEWS = shadow_map gbuffer.triangles ao psm.transmittance psm.local psm.coverage ssao.depth_layers ssao.ao_layers sampling_grid ssao.diff receivers.transmittance
SHOT = $(BIN)/psmlab capture --size 640x360 --set render.shadow_map_size=2048
screenshots: $(STAMP)
	$(BIN)/psmlab capture --size 960x540 --out screenshots/default.png
	$(BIN)/psmlab capture --scene assets/scenes/plume.toml --size 960x540 --time 12 --out screenshots/plume.png
	$(SHOT) --set psm.mode=psm --out screenshots/psm_mode_psm.png
	$(SHOT) --set psm.mode=external --out screenshots/psm_mode_external.png
	$(SHOT) --set psm.mode=off --out screenshots/psm_mode_off.png
	for n in 1 2 4; do $(SHOT) --set ssao.interleave=$$n --view ao --out screenshots/ao_interleave_$$n.png; done
	# issue 15's failure cases, side by side: FOM rings on thin sheets, the moments leak on far-apart layers
	$(SHOT) --scene assets/scenes/sheets.toml --set psm.mode=psm --set psm.format=optical_depth --out screenshots/sheets_psm.png
	$(SHOT) --scene assets/scenes/sheets.toml --set psm.mode=fom --set fom.coefficients=2 --set fom.window=none --out screenshots/sheets_fom_k2.png
	$(SHOT) --scene assets/scenes/sheets.toml --set psm.mode=fom --set fom.coefficients=8 --set fom.window=hanning --out screenshots/sheets_fom_k8.png
	$(SHOT) --scene assets/scenes/layers.toml --set psm.mode=psm --set psm.format=optical_depth --out screenshots/layers_psm.png
	$(SHOT) --scene assets/scenes/layers.toml --set psm.mode=moments --out screenshots/layers_moments.png
	$(SHOT) --scene assets/scenes/layers.toml --set psm.mode=moments --set moments.overestimation=0 --out screenshots/layers_moments_lower.png
	xvfb-run -a -s "-screen 0 1280x800x24" $(BIN)/psmlab --size 1280x720 --frames 20 --screenshot screenshots/window.png
	for v in $(DEBUG_VIEWS); do \
	  xvfb-run -a -s "-screen 0 1280x800x24" $(BIN)/psmlab --frames 20 --debug-view $$v --screenshot screenshots/view_$$v.png || exit 1; \
	done

# Every particle-shadow technique's error and memory (the README's trade; the tables in techniques.md).
technique-plots: $(STAMP)
	$(BIN)/psmlab accuracy --suite techniques --plots docs/plots > docs/plots/techniques.md

bench: $(STAMP)
	$(BIN)/psmlab bench --suite all --out bench-out

clean:
	rm -rf $(VENV) tests/_out .pytest_cache
