# Fuzzing (tests/fuzz/): libFuzzer targets for what the board takes from the bus, the host
# simulator's input files and the estimator in both arithmetics.
#
#   make fuzz                 build every target with clang (libFuzzer + ASan + UBSan) into
#                             $(FUZZ)/ and run each for FUZZ_SECONDS (default 60), one after
#                             the other (make -j2 fuzz: two at once)
#   make fuzz-can-receiver    one target only (also fuzz-app-loop, fuzz-session-reader,
#                             fuzz-candump-log, fuzz-estimator-float, fuzz-estimator-fixed,
#                             fuzz-calibration-file)
#   make fuzz-build           build only
#   make fuzz-merge           refresh the committed corpus: the seeds (tests/fuzz/make_seeds.py)
#                             plus the fewest finds that reach edges the seeds miss
#   FUZZ_ARGS=...             more libFuzzer options for a run (e.g. -fork=1
#                             -ignore_crashes=1 to collect several crashes in one run)
#   $(FUZZ_REPLAY)            the same targets built by $(CC) with the host sanitizers and
#                             tests/fuzz/fuzz_file_driver.c: they replay files or directories
#                             (tests/python/test_fuzz_corpus.py runs the committed corpus and
#                             tests/fuzz/crashes/; built by make test)
#
# Corpora: the seeds in tests/fuzz/corpus/<target>/ (committed, small) are read; what a run
# finds goes to $(FUZZ)/corpus/<target>/, libFuzzer's first corpus directory. Crashes and
# the run's log go to $(FUZZ)/crashes/<target>/ and $(FUZZ)/<target>.log.
#
# clang and libFuzzer come from scripts/apt-packages.txt (clang, libclang-rt-14-dev):
# `make deps` runs before the first clang compile.
#
# Included from the Makefile; uses its BUILD, SAN, CPPFLAGS, CFLAGS, SANITIZE, LDLIBS,
# FIRMWARE_SRC, REPLAY_SRC, HOST_SIM_SRC, HOST_HAL_SRC, host_objs and link_inputs, its deps
# target, and mk/common.mk's TEST_INCLUDES.

include mk/common.mk

FUZZ          := $(BUILD)/fuzz$(ARITH_SUFFIX)
FUZZ_CC       ?= clang
FUZZ_SECONDS  ?= 60
FUZZ_TARGETS  := can_receiver app_loop session_reader candump_log estimator_float \
                 estimator_fixed calibration_file
FUZZ_SANITIZE := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
# The cantools-generated codec converts float to double in its unsigned encoders
# (cantools_unsigned_from_double(roundf(value))), which clang's -Wdouble-promotion reports
# and gcc's does not: relaxed for that one generated file, every other warning kept.
FUZZ_RELAXED  := firmware/can/generated/armpose_can.c
FUZZ_RELAX    := -Wno-double-promotion
# What the app loop target links besides the firmware: the HAL fakes and the ADC encoder.
FUZZ_SUPPORT  := tests/fakes/fake_hal_board.c tests/fakes/fake_hal_storage.c \
                 tests/support/adc_encode.c
# Per target, besides tests/fuzz/fuzz_<target>.c and the firmware archive:
#   FUZZ_LINK_<t>   the harness's helpers (no coverage in the merge build)
#   FUZZ_TESTED_<t> code under test that no archive of the replay build holds
#   FUZZ_HOST_<t>   the clang build's archive of the host simulator's code, when needed
FUZZ_ESTIMATOR_LINK := tests/fuzz/fuzz_estimator_input.c tests/support/resting_arm.c
# The file mode's CAN side of armpose-sim: the log reader and what it runs on.
FUZZ_HOST_CAN := hal/host/host_can_log.c hal/host/host_can.c \
                 hal/host/host_sampling.c hal/host/host_clock.c \
                 hal/host/host_watchdog.c
FUZZ_LINK_app_loop          := $(FUZZ_SUPPORT)
FUZZ_LINK_estimator_float   := $(FUZZ_ESTIMATOR_LINK)
FUZZ_LINK_estimator_fixed   := $(FUZZ_ESTIMATOR_LINK)
FUZZ_TESTED_candump_log     := $(FUZZ_HOST_CAN)
FUZZ_HOST_session_reader    := $(FUZZ)/libarmpose-host.a
FUZZ_HOST_candump_log       := $(FUZZ)/libarmpose-host.a
FUZZ_HOST_calibration_file  := $(FUZZ)/libarmpose-host.a

fuzz_name     = $(subst _,-,$(1))
fuzz_bin      = $(FUZZ)/fuzz-$(call fuzz_name,$(1))
FUZZ_BINS     := $(foreach t,$(FUZZ_TARGETS),$(call fuzz_bin,$(t)))
FUZZ_REPLAY   := $(foreach t,$(FUZZ_TARGETS),$(SAN)/fuzz-$(call fuzz_name,$(t))-replay)
FUZZ_ARGS     ?=

.PHONY: fuzz fuzz-build fuzz-merge $(foreach t,$(FUZZ_TARGETS),fuzz-$(subst _,-,$(t)) \
        fuzz-merge-$(subst _,-,$(t)))

fuzz: $(foreach t,$(FUZZ_TARGETS),fuzz-$(subst _,-,$(t)))

fuzz-build: $(FUZZ_BINS)

fuzz-merge: $(foreach t,$(FUZZ_TARGETS),fuzz-merge-$(subst _,-,$(t)))

# clang objects of their own, stamped with their own flags like the host builds.
FUZZ_FLAGS_STAMP := $(FUZZ)/flags-$(shell echo '$(FUZZ_CC) $(CPPFLAGS) $(CFLAGS) $(FUZZ_SANITIZE) $(FUZZ_RELAX)' | md5sum | cut -c1-12)
$(shell test -f $(FUZZ_FLAGS_STAMP) || { mkdir -p $(FUZZ) && rm -f $(FUZZ)/flags-* && touch $(FUZZ_FLAGS_STAMP); })
$(FUZZ_FLAGS_STAMP):
	@mkdir -p $(@D) && touch $@

$(FUZZ)/obj/%.o: %.c $(FUZZ_FLAGS_STAMP) | deps
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(CPPFLAGS) $(TEST_INCLUDES) $(CFLAGS) \
	    $(if $(filter $(FUZZ_RELAXED),$<),$(FUZZ_RELAX)) \
	    $(FUZZ_SANITIZE) -fsanitize=fuzzer-no-link -c $< -o $@

# An archive, as for the host builds: the CAN target pulls in the CAN layer alone.
$(FUZZ)/libarmpose.a: $(call host_objs,$(FUZZ),$(FIRMWARE_SRC))
	@rm -f $@
	$(AR) rcs $@ $^

# The host simulator's code (session reader, replay parsers, the HAL backends), for the
# targets of its input files; linked before the firmware archive it calls into.
$(FUZZ)/libarmpose-host.a: $(call host_objs,$(FUZZ),$(HOST_SIM_SRC) $(REPLAY_SRC) $(HOST_HAL_SRC))
	@rm -f $@
	$(AR) rcs $@ $^

define fuzz_binary
$(call fuzz_bin,$(1)): $(call host_objs,$(FUZZ),tests/fuzz/fuzz_$(1).c $(FUZZ_LINK_$(1)) \
                         $(FUZZ_TESTED_$(1))) $(FUZZ_HOST_$(1)) $(FUZZ)/libarmpose.a
	$$(FUZZ_CC) $$(CFLAGS) $$(FUZZ_SANITIZE) -fsanitize=fuzzer $$(link_inputs) -o $$@ $$(LDLIBS)
endef
$(foreach t,$(FUZZ_TARGETS),$(eval $(call fuzz_binary,$(t))))

# One run: new finds into $(FUZZ)/corpus/<target>/, the seeds read as a second corpus.
# The log is kept; the summary is the executions, the last coverage line and any crash.
# UBSan prints a stack trace before libFuzzer takes the abort as a crash.
define fuzz_run
fuzz-$(subst _,-,$(1)): $(call fuzz_bin,$(1))
	@mkdir -p $(FUZZ)/corpus/$(1) $(FUZZ)/crashes/$(1)
	@echo "fuzz $(1): $(FUZZ_SECONDS) s, log in $(FUZZ)/$(1).log"
	@status=0; \
	UBSAN_OPTIONS=print_stacktrace=1 $(call fuzz_bin,$(1)) -max_total_time=$(FUZZ_SECONDS) \
	    -timeout=25 -print_final_stats=1 -artifact_prefix=$(FUZZ)/crashes/$(1)/ $(FUZZ_ARGS) \
	    $(FUZZ)/corpus/$(1) tests/fuzz/corpus/$(1) >$(FUZZ)/$(1).log 2>&1 || status=$$$$?; \
	echo "fuzz $(1): $$$$(grep -Eo 'stat::number_of_executed_units: [0-9]+' $(FUZZ)/$(1).log \
	    | grep -Eo '[0-9]+$$$$' || echo '?') executions, \
	    $$$$(grep -E '^#[0-9]+' $(FUZZ)/$(1).log | tail -n1 | grep -Eo 'cov: [0-9]+ ft: [0-9]+ corp: [^ ]+')"; \
	if [ $$$$status -ne 0 ]; then \
	    grep -E 'ERROR|SUMMARY|invariant failed|runtime error|Test unit written' $(FUZZ)/$(1).log; \
	    echo "fuzz $(1): FAILED (exit $$$$status), see $(FUZZ)/$(1).log"; \
	fi; \
	exit $$$$status
endef
$(foreach t,$(FUZZ_TARGETS),$(eval $(call fuzz_run,$(t))))

# The seeds stay whole; a find is kept only for an edge that neither the seeds nor other
# finds reach: edges only, no hit counts (-use_counters=0), counted by a build whose
# harness, fakes and encoder carry no coverage. For the app loop only the code under test
# (firmware/app, firmware/can) counts: the estimator's numerical branches, which any
# sample sequence reaches somewhere, would otherwise each keep a file. The committed set so
# stays a few dozen files.
FUZZ_MERGE_COVERED := $(filter firmware/app/% firmware/can/%,$(FIRMWARE_SRC))

$(FUZZ)/nocov/%.o: %.c $(FUZZ_FLAGS_STAMP) | deps
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(CPPFLAGS) $(TEST_INCLUDES) $(CFLAGS) \
	    $(if $(filter $(FUZZ_RELAXED),$<),$(FUZZ_RELAX)) $(FUZZ_SANITIZE) -c $< -o $@

# Every target but the app loop's: the harness and its helpers without coverage, the code
# under test with it.
define fuzz_merge_binary
$(FUZZ)/merge-$(call fuzz_name,$(1)): $(patsubst %.c,$(FUZZ)/nocov/%.o,tests/fuzz/fuzz_$(1).c \
                                        $(FUZZ_LINK_$(1))) \
                                      $(call host_objs,$(FUZZ),$(FUZZ_TESTED_$(1))) \
                                      $(FUZZ_HOST_$(1)) $(FUZZ)/libarmpose.a
	$$(FUZZ_CC) $$(CFLAGS) $$(FUZZ_SANITIZE) -fsanitize=fuzzer $$(link_inputs) -o $$@ $$(LDLIBS)
endef
$(foreach t,$(filter-out app_loop,$(FUZZ_TARGETS)),$(eval $(call fuzz_merge_binary,$(t))))

$(FUZZ)/merge-app-loop: $(patsubst %.c,$(FUZZ)/nocov/%.o,tests/fuzz/fuzz_app_loop.c $(FUZZ_SUPPORT) \
                            $(filter-out $(FUZZ_MERGE_COVERED),$(FIRMWARE_SRC))) \
                        $(call host_objs,$(FUZZ),$(FUZZ_MERGE_COVERED))
	$(FUZZ_CC) $(CFLAGS) $(FUZZ_SANITIZE) -fsanitize=fuzzer $(link_inputs) -o $@ $(LDLIBS)

define fuzz_merge
fuzz-merge-$(subst _,-,$(1)): $(FUZZ)/merge-$(subst _,-,$(1))
	@rm -rf $(FUZZ)/merge/$(1) && mkdir -p $(FUZZ)/merge/$(1) $(FUZZ)/corpus/$(1)
	@cp tests/fuzz/corpus/$(1)/seed-* $(FUZZ)/merge/$(1)/
	@$(FUZZ)/merge-$(subst _,-,$(1)) -set_cover_merge=1 -use_counters=0 $(FUZZ)/merge/$(1) \
	    tests/fuzz/corpus/$(1) $(FUZZ)/corpus/$(1) >$(FUZZ)/merge-$(1).log 2>&1 || \
	    { tail -n 20 $(FUZZ)/merge-$(1).log; exit 1; }
	@find tests/fuzz/corpus/$(1) -type f ! -name 'seed-*' -delete
	@find $(FUZZ)/merge/$(1) -type f ! -name 'seed-*' -exec cp {} tests/fuzz/corpus/$(1)/ \;
	@echo "fuzz-merge $(1): $$$$(ls tests/fuzz/corpus/$(1) | wc -l) files in tests/fuzz/corpus/$(1)"
endef
$(foreach t,$(FUZZ_TARGETS),$(eval $(call fuzz_merge,$(t))))

# The replay builds: the host sanitized objects and archive, the file driver for a main.
define fuzz_replay
$(SAN)/fuzz-$(call fuzz_name,$(1))-replay: $(call host_objs,$(SAN),tests/fuzz/fuzz_$(1).c \
                                             tests/fuzz/fuzz_file_driver.c $(FUZZ_LINK_$(1)) \
                                             $(FUZZ_TESTED_$(1))) $(SAN)/libarmpose.a
	$$(CC) $$(CFLAGS) $$(SANITIZE) $$(link_inputs) -o $$@ $$(LDLIBS)
endef
$(foreach t,$(FUZZ_TARGETS),$(eval $(call fuzz_replay,$(t))))
