# Quick start: `make demo` and `make test`. Both install missing Debian packages first.
BUILD ?= build
SAN_BUILD ?= build-asan
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: deps build demo test test-asan bench fuzz format clean

deps:
	scripts/install_deps.sh

build: deps
	cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j $(JOBS)

demo: build
	scripts/demo.sh $(BUILD)/mrf3d

test: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS) --timeout 900

# The whole suite once more under AddressSanitizer and UndefinedBehaviorSanitizer (-O1, asserts on).
test-asan: deps
	cmake -S . -B $(SAN_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE="-O1 -g1" \
	  -DCMAKE_C_FLAGS_RELEASE="-O1 -g1" -DMRF3D_SANITIZE=ON -DMRF3D_BUILD_BENCH=OFF
	cmake --build $(SAN_BUILD) -j $(JOBS)
	cd $(SAN_BUILD) && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 MRF3D_SANITIZED=1 \
	  LSAN_OPTIONS=suppressions=$(CURDIR)/tests/lsan.supp \
	  ctest --output-on-failure -j $(JOBS) --timeout 1800

bench:
	scripts/install_deps.sh --bench
	cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j $(JOBS)
	$(BUILD)/mrf3d-bench fusion --json

# Builds the libFuzzer targets with clang and runs each for FUZZ_SECONDS over its seed corpus.
FUZZ_SECONDS ?= 20
fuzz:
	scripts/install_deps.sh --fuzz
	cmake -S . -B build-fuzz -G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
	  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMRF3D_BUILD_FUZZERS=ON -DMRF3D_BUILD_TESTS=OFF -DMRF3D_BUILD_BENCH=OFF
	cmake --build build-fuzz -j $(JOBS)
	scripts/run_fuzzers.sh build-fuzz $(FUZZ_SECONDS)

format:
	clang-format -i $$(git ls-files '*.h' '*.cpp')

clean:
	rm -rf $(BUILD) $(SAN_BUILD) build-fuzz
