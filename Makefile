# The two commands of the quick start. Each bootstraps .venv from pyproject.toml on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: sway test docs clean

# The compiled kernel is built by the set-up; editing its sources rebuilds it. The build runs in
# .venv itself (no isolated build environment), with pyproject.toml's build requirements
# installed first: the CMake cache in build/ then stays valid from one rebuild to the next.
export BUILD_REQUIRES := import tomllib; print(*tomllib.load(open("pyproject.toml", "rb"))["build-system"]["requires"])
KERNEL := $(wildcard wbc/kernel/src/*.hpp wbc/kernel/src/*.cpp) wbc/kernel/CMakeLists.txt wbc/kernel/headers.py

$(STAMP): pyproject.toml $(KERNEL)
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	@echo "setting up $(VENV) from pyproject.toml, compiling wbc's C++ kernel (about 2 min; log in $(VENV)/install.log)"
	@{ $(BIN)/python -m pip install $$($(BIN)/python -c "$$BUILD_REQUIRES") \
	  && $(BIN)/python -m pip install --no-build-isolation -e '.[test]'; } > $(VENV)/install.log 2>&1 \
	  || { cat $(VENV)/install.log; exit 1; }
	touch $(STAMP)

sway: $(STAMP)
	$(BIN)/wbc sway

test: $(STAMP)
	$(BIN)/python -m pytest -q

# the API reference and the tutorial as HTML, into out/docs (warnings are errors)
docs: $(STAMP)
	$(BIN)/python -m sphinx -W --keep-going -q -b html docs out/docs
	@echo "wrote out/docs/index.html"

clean:
	rm -rf $(VENV) out build
