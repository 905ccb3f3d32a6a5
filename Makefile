# One command each, on a fresh machine: `make demo` runs the embedded default, `make test` the tests.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
# The LeRobot export's own environment (lerobot 0.4.4 needs torch < 2.11; see docs/data.md).
LEROBOT_VENV ?= $(VENV)-lerobot
# Mesa's EGL/GL for MuJoCo's offscreen rendering on a machine without a GPU or a display;
# tools/install-vulkan.sh adds Mesa 25's lavapipe Vulkan device for SAPIEN (ManiSkill). FFmpeg's
# shared libraries let torchcodec decode LeRobot's videos; Chromium (with a font) renders the batch report in a test, and drives the live view in tests (chromium-driver).
SYSTEM_PACKAGES := libegl1 libgl1 libopengl0 libegl-mesa0 libgl1-mesa-dri libglx-mesa0 ffmpeg chromium chromium-driver fonts-dejavu-core
# strace: the host tests prove that a host CLI sends nothing off the machine (docs/hosts.md).
SYSTEM_PACKAGES += strace
# The agent host CLIs (Codex CLI, Gemini CLI), pinned by tools/hosts/package-lock.json and installed in the
# project, never globally (`faea codex`, `faea gemini` run them); they need Node.js >= 20 and npm.
HOSTS_DIR := tools/hosts

.PHONY: install install-lerobot install-hosts system-deps demo test lint bench clean

# The main environment (about 4.3 GB); the LeRobot export's own one is built by `make install-lerobot`
# (about 8.3 GB) or by `make test`, never by `make demo`.
install: $(VENV)/.installed install-hosts

install-lerobot: $(LEROBOT_VENV)/.installed

install-hosts: $(HOSTS_DIR)/node_modules/.installed

# No install scripts: the CLIs need none (node-pty, an optional native helper of Gemini's, is not built).
$(HOSTS_DIR)/node_modules/.installed: $(HOSTS_DIR)/package-lock.json
	@if ! command -v npm >/dev/null || ! node -e 'process.exit(+process.versions.node.split(".")[0] >= 20 ? 0 : 1)'; then \
		echo "faea: the Codex and Gemini hosts need Node.js >= 20 and npm; without them only Claude and the scripted agent run"; \
		exit 0; \
	fi; \
	npm ci --prefix $(HOSTS_DIR) --ignore-scripts --no-audit --no-fund --loglevel=error && touch $@

# torch first, pinned: ManiSkill needs it, and an open range would let pip pull a multi-GB CUDA
# build; 2.13.0 is the CPU build these machines carry (pip finds it; see docs/maniskill.md).
$(VENV)/.installed: pyproject.toml
	@sh tools/check-disk.sh 6 $(VENV)
	@$(MAKE) --no-print-directory system-deps
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e ".[metaworld,libero,maniskill,agent,data,ray,dev]"
	# robomimic's own HDF5 loader, for the export tests: without its dependencies, which would pull a
	# CUDA torch and a CMake build (egl_probe); its dataset module needs only torch, h5py, tqdm, termcolor.
	$(BIN)/pip install --quiet --no-deps robomimic==0.3.0 termcolor
	@touch $@

# lerobot 0.4.4 with the torch it supports: PyPI's torch 2.10 (a CUDA build that runs on the CPU,
# about 8 GB installed); torchcodec decodes its videos through the system's FFmpeg (system-deps).
$(LEROBOT_VENV)/.installed: tools/lerobot-requirements.txt
	@sh tools/check-disk.sh 10 $(LEROBOT_VENV)
	@$(MAKE) --no-print-directory system-deps
	$(PYTHON) -m venv $(LEROBOT_VENV)
	$(LEROBOT_VENV)/bin/pip install --quiet --upgrade pip
	$(LEROBOT_VENV)/bin/pip install --quiet -r tools/lerobot-requirements.txt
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

test: install install-lerobot
	$(BIN)/pytest

lint: install
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: install
	$(BIN)/python bench/run_all.py

clean:
	rm -rf $(VENV) $(LEROBOT_VENV) $(HOSTS_DIR)/node_modules runs .pytest_cache
