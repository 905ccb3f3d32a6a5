# One command each, on a fresh machine: `make demo` runs the embedded default, `make test` the tests.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
# Mesa's EGL/GL for MuJoCo's offscreen rendering on a machine without a GPU or a display;
# tools/install-vulkan.sh adds Mesa 25's lavapipe Vulkan device for SAPIEN (ManiSkill).
SYSTEM_PACKAGES := libegl1 libgl1 libopengl0 libegl-mesa0 libgl1-mesa-dri libglx-mesa0

.PHONY: install system-deps demo test lint bench clean

install: $(VENV)/.installed

# torch first, pinned: ManiSkill needs it, and an open range would let pip pull a multi-GB CUDA
# build; 2.13.0 is the CPU build these machines carry (pip finds it; see docs/maniskill.md).
$(VENV)/.installed: pyproject.toml
	@$(MAKE) --no-print-directory system-deps
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e ".[metaworld,libero,maniskill,agent,ray,dev]"
	@touch $@

system-deps:
	@sh tools/install-vulkan.sh
	@missing=""; for p in $(SYSTEM_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		echo "installing system packages:$$missing"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	else \
		echo "MuJoCo rendering needs these system packages; run:  sudo apt-get install$$missing"; \
	fi

demo: install
	$(BIN)/faea run --benchmark metaworld --task pick-place-v3 --out runs

test: install
	$(BIN)/pytest

lint: install
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: install
	$(BIN)/python bench/run_all.py

clean:
	rm -rf $(VENV) runs .pytest_cache
