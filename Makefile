# starref — the two commands a new user runs: `make demo` and `make test`.
# Both install what is missing (Debian packages, scripts/install-deps), configure and build.
BUILD_DIR ?= build
SAN_BUILD_DIR ?= build-sanitize
JOBS ?= 2
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSTARREF_WERROR=ON

VERSION := $(shell sed -n 's/^project.starref VERSION \([0-9.]*\).*/\1/p' CMakeLists.txt)
IMAGE ?= starref-server:$(VERSION)

.PHONY: all deps build demo test test-sanitize bench container clean

all: build

deps:
	@scripts/install-deps

build: deps
	@cmake -S . -B $(BUILD_DIR) $(CMAKE_FLAGS) > $(BUILD_DIR).cmake.log 2>&1 || (cat $(BUILD_DIR).cmake.log; exit 1)
	@cmake --build $(BUILD_DIR) -j$(JOBS)

demo: build
	@scripts/demo $(BUILD_DIR)

test: build
	@cd $(BUILD_DIR) && ctest --output-on-failure -j$(JOBS) --timeout 600
	@$(MAKE) --no-print-directory test-sanitize

# The whole suite again, built by clang with AddressSanitizer and UndefinedBehaviorSanitizer,
# plus every libFuzzer target for STARREF_FUZZ_SECONDS from its seed corpus (tests/fuzz/).
# Leak checking is off: gRPC and Abseil keep process-lifetime singletons on purpose.
SAN_FLAGS ?= -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSTARREF_WERROR=ON -DSTARREF_SANITIZE=ON -DSTARREF_FUZZ=ON \
             -DSTARREF_BUILD_BENCH=OFF -DCMAKE_CXX_COMPILER=clang++-14
test-sanitize: deps
	@cmake -S . -B $(SAN_BUILD_DIR) $(SAN_FLAGS) > $(SAN_BUILD_DIR).cmake.log 2>&1 || (cat $(SAN_BUILD_DIR).cmake.log; exit 1)
	@cmake --build $(SAN_BUILD_DIR) -j$(JOBS)
	@cd $(SAN_BUILD_DIR) && ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 \
	  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ctest --output-on-failure -j$(JOBS) --timeout 900

bench: build
	@scripts/bench $(BUILD_DIR)

# The starref-server image (deploy/Dockerfile), built FROM the local debian:bookworm-slim that
# scripts/container-base makes (there is no registry); needs root. Log in $(BUILD_DIR)/container.log.
# --force-rm: a failed build leaves no working container pinning its layers. After a build, the
# untagged images labelled org.starref.image (earlier builds' layers, the image the tag moved
# from) are pruned, so repeated builds do not fill the disk; the apt-get layers stay cached.
container: deps
	@scripts/container-base
	@mkdir -p $(BUILD_DIR)
	@buildah bud --layers --force-rm --format docker --network=host \
	  --build-arg VERSION=$(VERSION) --build-arg JOBS=$(JOBS) \
	  -f deploy/Dockerfile -t $(IMAGE) . > $(BUILD_DIR)/container.log 2>&1 \
	  || (tail -n 60 $(BUILD_DIR)/container.log; podman image prune -f --filter label=org.starref.image > /dev/null; exit 1)
	@podman image prune -f --filter label=org.starref.image > /dev/null
	@echo "container: $(IMAGE), $$(podman image inspect --format '{{.Size}}' $(IMAGE)) bytes"

clean:
	rm -rf $(BUILD_DIR) $(BUILD_DIR).cmake.log $(SAN_BUILD_DIR) $(SAN_BUILD_DIR).cmake.log
