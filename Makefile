# The two commands of the quick start. Each bootstraps .venv from pyproject.toml on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: sway test docs clean

# The set-up is keyed on contents, not file times: the dependencies on pyproject.toml's, the
# compiled kernel on its sources' (every file under wbc/kernel). A checkout or a `touch` that
# changes no content rebuilds nothing; an edited kernel source rebuilds the kernel alone (an
# incremental CMake build in build/, no reinstall of the dependencies). The builds run in .venv
# itself (no isolated build environment), with pyproject.toml's build requirements installed
# first, so that the CMake cache in build/ stays valid from one rebuild to the next.
export BUILD_REQUIRES := import tomllib; print(*tomllib.load(open("pyproject.toml", "rb"))["build-system"]["requires"])
hash = $(shell cat $(1) | sha256sum | cut -c1-16)
KERNEL_FILES := $(sort $(shell find wbc/kernel -type f \( -name '*.cpp' -o -name '*.hpp' -o -name '*.txt' -o -name '*.py' \)))
DEPS := $(VENV)/.deps-$(call hash,pyproject.toml)
KERNEL := $(VENV)/.kernel-$(call hash,$(KERNEL_FILES))

$(DEPS):
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	@echo "setting up $(VENV) from pyproject.toml, compiling wbc's C++ kernel (about 2 min; log in $(VENV)/install.log)"
	@{ $(BIN)/python -m pip install $$($(BIN)/python -c "$$BUILD_REQUIRES") \
	  && $(BIN)/python -m pip install --no-build-isolation -e '.[test]'; } > $(VENV)/install.log 2>&1 \
	  || { cat $(VENV)/install.log; exit 1; }
	rm -f $(VENV)/.deps-* $(VENV)/.kernel-* $(VENV)/.installed
	touch $@ $(KERNEL)

# order-only: the set-up above builds the kernel too, and leaves its stamp
$(KERNEL): | $(DEPS)
	@test -f $@ || { echo "rebuilding wbc's C++ kernel (its sources changed; log in $(VENV)/kernel.log)"; \
	  $(BIN)/python -m pip install --no-build-isolation --no-deps -e . > $(VENV)/kernel.log 2>&1 \
	  || { cat $(VENV)/kernel.log; exit 1; }; rm -f $(VENV)/.kernel-*; touch $@; }

sway: $(KERNEL)
	$(BIN)/wbc sway

test: $(KERNEL)
	$(BIN)/python -m pytest -q -n auto --dist loadgroup   # a group (xdist_group) runs on one worker: its caches shared

# the API reference, the tutorial, the reference and the measurements as HTML, into out/docs
# (warnings are errors)
docs: $(KERNEL)
	$(BIN)/python -m sphinx -W --keep-going -q -b html docs out/docs
	@echo "wrote out/docs/index.html"

clean:
	rm -rf $(VENV) out build
