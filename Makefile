# Thin entry points. `make demo` runs the main job, `make test` builds and runs the tests.
BUILD ?= build
JOBS  ?= $(shell nproc 2>/dev/null || echo 2)
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release
# ccache, when installed, is used for the compiles (CI installs it; it shares objects between clones).
CMAKE_FLAGS += $(if $(shell command -v ccache 2>/dev/null),-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)

.PHONY: all demo test configure format format-check clean

all: configure
	cmake --build $(BUILD) -j $(JOBS)

configure:
	cmake -S . -B $(BUILD) $(CMAKE_FLAGS)

test:
	bash .ci/install-deps test
	cmake -S . -B $(BUILD) $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j $(JOBS)
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

demo:
	bash .ci/install-deps demo
	cmake -S . -B $(BUILD) $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j $(JOBS) --target roll_axis_experiment pgnn_cli
	$(BUILD)/examples/roll_axis_experiment --out out/roll_axis
	bash examples/emps_example.sh $(BUILD)/examples/pgnn out/emps

# Sources in the style of .clang-format (clang-format 14); format-check is the CI's dry run.
format:
	bash .ci/format-check --fix

format-check:
	bash .ci/format-check

clean:
	rm -rf $(BUILD) out
