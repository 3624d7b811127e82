# lodcast build. `make demo` and `make test` install missing packages first
# (scripts/deps.sh), so a fresh Debian machine needs nothing else.

PREFIX ?= /usr/local
BUILD  ?= build
CC     ?= cc

PKGS       := libzstd zlib libpng OpenCL lua5.4
PKG_CFLAGS := $(shell pkg-config --cflags $(PKGS) 2>/dev/null)
PKG_LIBS   := $(shell pkg-config --libs $(PKGS) 2>/dev/null)
# teem and niftiio ship no .pc files on Debian.
TEEM_LIBS  := -lteem
NIFTI_CFLAGS := -I/usr/include/nifti
NIFTI_LIBS := -lniftiio -lznz

WARN    := -Wall -Wextra -Wshadow -Wundef -Wmissing-prototypes -Wstrict-prototypes
ifeq ($(CI),true)
WARN    += -Werror
endif
OPT     ?= -O2 -g
CFLAGS  += -std=c11 $(OPT) $(WARN) -D_DEFAULT_SOURCE -D_FILE_OFFSET_BITS=64 $(PKG_CFLAGS) $(NIFTI_CFLAGS)
LDLIBS  += $(TEEM_LIBS) $(NIFTI_LIBS) $(PKG_LIBS) -lm -lpthread

# liblodcast.a is the engine, which reads no environment; the front ends (the
# command line and the Lua layer, which read $LODCAST_DEVICE and $LODCAST_DATA)
# are linked into the lodcast program only.
FRONT_SRC := $(wildcard src/cli_*.c src/lua_*.c src/paths.c)
FRONT_OBJ := $(FRONT_SRC:src/%.c=$(BUILD)/obj/%.o)
LIB_SRC  := $(filter-out $(FRONT_SRC),$(wildcard src/*.c))
LIB_OBJ  := $(LIB_SRC:src/%.c=$(BUILD)/obj/%.o)
TEST_SRC := $(wildcard tests/unit/test_*.c)
TEST_BIN := $(TEST_SRC:tests/unit/%.c=$(BUILD)/tests/%)
# Fuzz targets (tests/fuzz/fuzz_NAME.c): each is also a test binary,
# test_fuzz_NAME, that replays tests/fuzz/corpus/NAME without libFuzzer.
FUZZ_TARGETS := $(patsubst tests/fuzz/fuzz_%.c,%,$(wildcard tests/fuzz/fuzz_*.c))
FUZZ_REPLAY  := $(FUZZ_TARGETS:%=$(BUILD)/tests/test_fuzz_%)

.PHONY: all deps test demo install fuzz bench-prep bench-render bench-ceiling bench-lod bench-host bench-stream bench-peers tradeoff figure-sampling asan ubsan tsan clean

all: $(BUILD)/lodcast

deps:
	@bash scripts/deps.sh

# -MMD -MP: each object depends on exactly the headers it includes (kernels/lc_shared.h too).
DEPFLAGS = -MMD -MP
# Programs built in one step keep their dependency files apart (tests/run.sh runs
# everything in $(BUILD)/tests).
LINKDEPS = -MMD -MP -MF $(BUILD)/deps/$(notdir $@).d -MT $@

$(BUILD)/obj/%.o: src/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(DEPFLAGS) -c $< -o $@

$(BUILD)/liblodcast.a: $(LIB_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(BUILD)/lodcast: $(FRONT_OBJ) $(BUILD)/liblodcast.a
	$(CC) $(CFLAGS) $(LDFLAGS) $^ -o $@ $(LDLIBS)

$(BUILD)/tests/%: tests/unit/%.c $(BUILD)/liblodcast.a
	@mkdir -p $(dir $@)
	@mkdir -p $(BUILD)/deps
	$(CC) $(CFLAGS) $(LINKDEPS) -Isrc -Itests/unit $(LDFLAGS) $< $(BUILD)/liblodcast.a -o $@ $(LDLIBS)

# The option parser belongs to the program, not the library: its test links it alone.
$(BUILD)/tests/test_cli_options: tests/unit/test_cli_options.c $(BUILD)/obj/cli_options.o
	@mkdir -p $(dir $@)
	@mkdir -p $(BUILD)/deps
	$(CC) $(CFLAGS) $(LINKDEPS) -Isrc -Itests/unit $(LDFLAGS) $< $(BUILD)/obj/cli_options.o -o $@ $(LDLIBS)

# The front ends without main, for programs that call them (the fuzz targets).
$(BUILD)/libfront.a: $(filter-out $(BUILD)/obj/cli_main.o,$(FRONT_OBJ))
	@rm -f $@
	ar rcs $@ $^

$(BUILD)/obj/fuzz_replay.o: tests/fuzz/replay.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(DEPFLAGS) -c $< -o $@

$(BUILD)/tests/test_fuzz_%: tests/fuzz/fuzz_%.c $(BUILD)/obj/fuzz_replay.o $(BUILD)/libfront.a $(BUILD)/liblodcast.a
	@mkdir -p $(dir $@)
	@mkdir -p $(BUILD)/deps
	$(CC) $(CFLAGS) $(LINKDEPS) -Isrc -Itests/fuzz $(LDFLAGS) $< $(BUILD)/obj/fuzz_replay.o $(BUILD)/libfront.a \
	  $(BUILD)/liblodcast.a -o $@ $(LDLIBS)

# The libFuzzer binaries (clang only; `make fuzz` builds them into build-fuzz).
$(BUILD)/fuzz/fuzz_%: tests/fuzz/fuzz_%.c $(BUILD)/libfront.a $(BUILD)/liblodcast.a
	@mkdir -p $(dir $@)
	@mkdir -p $(BUILD)/deps
	$(CC) $(CFLAGS) $(LINKDEPS) -Isrc -Itests/fuzz -fsanitize=fuzzer $(LDFLAGS) $< $(BUILD)/libfront.a \
	  $(BUILD)/liblodcast.a -o $@ $(LDLIBS)

JOBS ?= $(shell nproc 2>/dev/null || echo 2)

test: deps
	@$(MAKE) -s --no-print-directory -j$(JOBS) $(BUILD)/lodcast $(TEST_BIN) $(FUZZ_REPLAY)
	@LODCAST_BUILD_FLAGS="$(OPT) $(LDFLAGS)" bash tests/run.sh $(BUILD)

demo: deps
	@$(MAKE) -s --no-print-directory $(BUILD)/lodcast
	@bash scripts/demo.sh $(BUILD)/lodcast

bench-prep: deps
	@$(MAKE) -s --no-print-directory $(BUILD)/lodcast
	@bash scripts/bench_prep.sh $(BUILD)/lodcast

bench-render: deps
	@$(MAKE) -s --no-print-directory $(BUILD)/lodcast
	@$(BUILD)/lodcast scripts/bench_render.lua

# lodcast's samples per second at L0 (NB) against the same samples taken by a
# plain C loop on the same threads (docs in scripts/bench_ceiling.c); the loop
# gets the compiler's best, -O3 -march=native, and the kernel's licence on floats
# (it is built with -cl-fast-relaxed-math). BENCH_CEILING_ARGS: --frames=, --size=, --dir=.
$(BUILD)/bench/bench_ceiling: scripts/bench_ceiling.c $(BUILD)/liblodcast.a
	@mkdir -p $(dir $@)
	@mkdir -p $(BUILD)/deps
	$(CC) $(CFLAGS) -O3 -march=native -ffast-math $(LINKDEPS) -Isrc $(LDFLAGS) $< $(BUILD)/liblodcast.a -o $@ $(LDLIBS)

bench-ceiling: deps
	@$(MAKE) -s --no-print-directory $(BUILD)/lodcast $(BUILD)/bench/bench_ceiling
	@$(BUILD)/lodcast scripts/bench_ceiling.lua --lodcast=$(BUILD)/lodcast --ceiling=$(BUILD)/bench/bench_ceiling \
	  $(BENCH_CEILING_ARGS)

# LOD selection speed and histogram-bin deviation; BENCH_LOD_DIR keeps the brick files for reuse.
# It times Lua policies through the lodcast module, so it links the Lua front end too.
BENCH_LOD_OBJ := $(addprefix $(BUILD)/obj/,lua_api.o lua_lod.o lua_aux.o lua_video.o lua_progress.o paths.o)
$(BUILD)/bench/bench_lod: scripts/bench_lod.c $(BENCH_LOD_OBJ) $(BUILD)/liblodcast.a
	@mkdir -p $(dir $@)
	@mkdir -p $(BUILD)/deps
	$(CC) $(CFLAGS) $(LINKDEPS) -Isrc $(LDFLAGS) $< $(BENCH_LOD_OBJ) $(BUILD)/liblodcast.a -o $@ $(LDLIBS)

bench-lod: deps
	@$(MAKE) -s --no-print-directory $(BUILD)/bench/bench_lod
	@$(BUILD)/bench/bench_lod $(BENCH_LOD_DIR)

# Host work per frame (selection, residency, TF tables) with reuse across frames
# against without, at 262,144 blocks; BENCH_HOST_FILE: a brick file to use instead.
$(BUILD)/bench/bench_host: scripts/bench_host.c $(BUILD)/liblodcast.a
	@mkdir -p $(dir $@)
	@mkdir -p $(BUILD)/deps
	$(CC) $(CFLAGS) $(LINKDEPS) -Isrc $(LDFLAGS) $< $(BUILD)/liblodcast.a -o $@ $(LDLIBS)

bench-host: deps
	@$(MAKE) -s --no-print-directory $(BUILD)/bench/bench_host
	@$(BUILD)/bench/bench_host $(BENCH_HOST_FILE)

# Two kernel folders in one process, frames interleaved (usage in scripts/bench_kernel_ab.c).
$(BUILD)/bench/bench_kernel_ab: scripts/bench_kernel_ab.c $(BUILD)/liblodcast.a
	@mkdir -p $(dir $@)
	@mkdir -p $(BUILD)/deps
	$(CC) $(CFLAGS) $(LINKDEPS) -Isrc $(LDFLAGS) $< $(BUILD)/liblodcast.a -o $@ $(LDLIBS)

# Streaming at scale (docs/STREAMING.md): an 8 GiB volume and a 4x chest made on
# disk under BENCH_STREAM_DIR (kept for reuse), fly-throughs per mode, a long orbit.
$(BUILD)/bench/evict_cache: scripts/evict_cache.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(LDFLAGS) $< -o $@

bench-stream: deps
	@$(MAKE) -s --no-print-directory $(BUILD)/lodcast $(BUILD)/bench/evict_cache
	@$(BUILD)/lodcast scripts/bench_stream.lua --lodcast=$(BUILD)/lodcast --evict=$(BUILD)/bench/evict_cache \
	  --dir=$(or $(BENCH_STREAM_DIR),/tmp/lodcast-bench-stream) $(BENCH_STREAM_ARGS)

# lodcast against VTK's fixed-point ray caster on the same orbits (scripts/bench_peers.lua).
# VTK and Xvfb (with xauth, which xvfb-run needs and xvfb only recommends) are this
# benchmark's packages alone, installed here when missing.
bench-peers: deps
	@bash scripts/deps.sh python3-vtk9 xvfb xauth
	@$(MAKE) -s --no-print-directory $(BUILD)/lodcast
	@$(BUILD)/lodcast scripts/bench_peers.lua --lodcast=$(BUILD)/lodcast $(BENCH_PEERS_ARGS)

# Delta E against data reduction per LOD policy, then ms per frame against
# Delta E over the renderer's settings, both datasets (docs/TRADEOFF.md).
tradeoff: deps
	@$(MAKE) -s --no-print-directory $(BUILD)/lodcast
	@$(BUILD)/lodcast scripts/tradeoff.lua --lodcast=$(BUILD)/lodcast
	@$(BUILD)/lodcast scripts/tradeoff_settings.lua

# The thesis's figure 5.5: full, native and adaptive sampling (out/figure-sampling).
figure-sampling: deps
	@$(MAKE) -s --no-print-directory $(BUILD)/lodcast
	@$(BUILD)/lodcast scripts/figure_sampling.lua --lodcast=$(BUILD)/lodcast

# The program with its kernels and Lua library, and the engine for C programs:
# include/lodcast.h, lib/liblodcast.a and lib/pkgconfig/lodcast.pc (whose
# kerneldir variable is the folder to give lc_renderer_new).
install: $(BUILD)/lodcast $(BUILD)/liblodcast.a
	install -d $(DESTDIR)$(PREFIX)/bin $(DESTDIR)$(PREFIX)/share/lodcast/kernels $(DESTDIR)$(PREFIX)/share/lodcast/lua \
	  $(DESTDIR)$(PREFIX)/include $(DESTDIR)$(PREFIX)/lib/pkgconfig
	install -m 755 $(BUILD)/lodcast $(DESTDIR)$(PREFIX)/bin/lodcast
	cp -R kernels/. $(DESTDIR)$(PREFIX)/share/lodcast/kernels/
	cp -R lua/. $(DESTDIR)$(PREFIX)/share/lodcast/lua/
	install -m 644 src/lodcast.h $(DESTDIR)$(PREFIX)/include/lodcast.h
	install -m 644 $(BUILD)/liblodcast.a $(DESTDIR)$(PREFIX)/lib/liblodcast.a
	sed 's|@PREFIX@|$(abspath $(PREFIX))|' src/lodcast.pc.in > $(DESTDIR)$(PREFIX)/lib/pkgconfig/lodcast.pc

# Every fuzz target for FUZZ_SECONDS each, one after the other, built with
# clang, libFuzzer, ASan and UBSan into build-fuzz (tests/fuzz/run.sh: each
# grows a copy of its corpus in build-fuzz/corpus and prints its executions;
# FUZZ_MERGE=1 merges what is new back into tests/fuzz/corpus).
FUZZ_SECONDS ?= 60
FUZZ_FLAGS := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined \
  -fsanitize=fuzzer-no-link -Wno-missing-field-initializers
fuzz: deps
	@printf 'int LLVMFuzzerTestOneInput(void){return 0;}' | clang -fsanitize=fuzzer -x c - -o /dev/null 2>/dev/null || \
	  bash scripts/deps.sh clang libclang-rt-14-dev
	@$(MAKE) -s --no-print-directory -j$(JOBS) BUILD=build-fuzz CC=clang OPT="$(FUZZ_FLAGS)" \
	  LDFLAGS="-fsanitize=address,undefined" $(FUZZ_TARGETS:%=build-fuzz/fuzz/fuzz_%)
	@bash tests/fuzz/run.sh build-fuzz $(FUZZ_SECONDS) $(FUZZ_TARGETS)

# Sanitizer builds go to their own folders and run the same tests (the fuzz
# corpora too). asan is ASan with UBSan at -O1, where gcc's -Wuse-after-free
# sees the most (.ci/run passes CI=true, so it is an error there). UB stops
# the program (halt_on_error), so a suite fails on it rather than only printing
# it. LeakSanitizer stays on, with use_tls=0: scanning the thread-local storage
# of PoCL's worker threads, alive at exit, its tracer dies ("Tracer caught
# signal 11", test_render exits 1 with every case passed); nothing else of
# lodcast's or PoCL's needs a suppression. print_suppressions=0 keeps LSan's
# note on its own built-in ones off stderr, which suites check is empty.
SAN_ENV := LSAN_OPTIONS=use_tls=0:print_suppressions=0 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
asan:
	@$(SAN_ENV) $(MAKE) -s --no-print-directory test BUILD=build-asan \
	  OPT="-O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer" LDFLAGS="-fsanitize=address,undefined"
ubsan:
	@$(MAKE) -s --no-print-directory test BUILD=build-ubsan OPT="-O1 -g -fsanitize=undefined -fno-sanitize-recover=undefined"
# ThreadSanitizer runs the threaded suites (the cache, the stream's workers and
# waiters, brick reads from several threads, the renderer streaming in both
# modes); .ci/run calls it after the tests.
TSAN_SUITES := test_cache test_stream test_brickfile test_render
tsan: deps
	@$(MAKE) -s --no-print-directory -j$(JOBS) BUILD=build-tsan OPT="-O1 -g -fsanitize=thread" \
	  $(TSAN_SUITES:%=build-tsan/tests/%)
	@LODCAST_SUITES="$(TSAN_SUITES)" bash tests/run.sh build-tsan

clean:
	rm -rf build build-asan build-ubsan build-tsan build-fuzz

-include $(wildcard $(BUILD)/obj/*.d $(BUILD)/deps/*.d)
