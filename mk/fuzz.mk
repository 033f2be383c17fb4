# Fuzzing (tests/fuzz/): libFuzzer targets for what the board takes from the bus.
#
#   make fuzz                 build both targets with clang (libFuzzer + ASan + UBSan) into
#                             $(FUZZ)/ and run each for FUZZ_SECONDS (default 60), one after
#                             the other (make -j2 fuzz: both at once)
#   make fuzz-can-receiver    one target only (also fuzz-app-loop)
#   make fuzz-build           build only
#   make fuzz-merge           refresh the committed corpus: the seeds (tests/fuzz/make_seeds.py)
#                             plus the fewest finds that reach edges the seeds miss
#   $(FUZZ_REPLAY)            the same targets built by $(CC) with the host sanitizers and
#                             tests/fuzz/fuzz_file_driver.c: they replay files or directories
#                             (tests/python/test_fuzz_corpus.py runs the committed corpus;
#                             built by make test)
#
# Corpora: the seeds in tests/fuzz/corpus/<target>/ (committed, small) are read; what a run
# finds goes to $(FUZZ)/corpus/<target>/, libFuzzer's first corpus directory. Crashes and
# the run's log go to $(FUZZ)/crashes/<target>/ and $(FUZZ)/<target>.log.
#
# clang and libFuzzer come from scripts/apt-packages.txt (clang, libclang-rt-14-dev):
# `make deps` runs before the first clang compile.
#
# Included from the Makefile; uses its BUILD, SAN, CPPFLAGS, CFLAGS, SANITIZE, LDLIBS,
# FIRMWARE_SRC, host_objs and link_inputs, and its deps target.

FUZZ          := $(BUILD)/fuzz$(ARITH_SUFFIX)
FUZZ_CC       ?= clang
FUZZ_SECONDS  ?= 60
FUZZ_TARGETS  := can_receiver app_loop
FUZZ_SANITIZE := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
# The cantools-generated codec converts float to double in its unsigned encoders
# (cantools_unsigned_from_double(roundf(value))), which clang's -Wdouble-promotion reports
# and gcc's does not: relaxed for that one generated file, every other warning kept.
FUZZ_RELAXED  := firmware/can/armpose_can.c
FUZZ_RELAX    := -Wno-double-promotion
# What the app loop target links besides the firmware: the HAL fakes and the ADC encoder.
FUZZ_SUPPORT  := tests/fakes/fake_hal_board.c tests/fakes/fake_hal_storage.c \
                 tests/support/adc_encode.c

fuzz_bin      = $(FUZZ)/fuzz-$(subst _,-,$(1))
FUZZ_BINS     := $(foreach t,$(FUZZ_TARGETS),$(call fuzz_bin,$(t)))
FUZZ_REPLAY   := $(SAN)/fuzz-can-receiver-replay $(SAN)/fuzz-app-loop-replay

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
	$(FUZZ_CC) $(CPPFLAGS) -Itests/support -Itests/fakes $(CFLAGS) \
	    $(if $(filter $(FUZZ_RELAXED),$<),$(FUZZ_RELAX)) \
	    $(FUZZ_SANITIZE) -fsanitize=fuzzer-no-link -c $< -o $@

# An archive, as for the host builds: the CAN target pulls in the CAN layer alone.
$(FUZZ)/libarmpose.a: $(call host_objs,$(FUZZ),$(FIRMWARE_SRC))
	@rm -f $@
	$(AR) rcs $@ $^

$(call fuzz_bin,can_receiver): $(call host_objs,$(FUZZ),tests/fuzz/fuzz_can_receiver.c) \
                               $(FUZZ)/libarmpose.a
	$(FUZZ_CC) $(CFLAGS) $(FUZZ_SANITIZE) -fsanitize=fuzzer $(link_inputs) -o $@ $(LDLIBS)

$(call fuzz_bin,app_loop): $(call host_objs,$(FUZZ),tests/fuzz/fuzz_app_loop.c $(FUZZ_SUPPORT)) \
                           $(FUZZ)/libarmpose.a
	$(FUZZ_CC) $(CFLAGS) $(FUZZ_SANITIZE) -fsanitize=fuzzer $(link_inputs) -o $@ $(LDLIBS)

# One run: new finds into $(FUZZ)/corpus/<target>/, the seeds read as a second corpus.
# The log is kept; the summary is the executions, the last coverage line and any crash.
# UBSan prints a stack trace before libFuzzer takes the abort as a crash.
define fuzz_run
fuzz-$(subst _,-,$(1)): $(call fuzz_bin,$(1))
	@mkdir -p $(FUZZ)/corpus/$(1) $(FUZZ)/crashes/$(1)
	@echo "fuzz $(1): $(FUZZ_SECONDS) s, log in $(FUZZ)/$(1).log"
	@status=0; \
	UBSAN_OPTIONS=print_stacktrace=1 $(call fuzz_bin,$(1)) -max_total_time=$(FUZZ_SECONDS) \
	    -timeout=25 -print_final_stats=1 -artifact_prefix=$(FUZZ)/crashes/$(1)/ \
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
	$(FUZZ_CC) $(CPPFLAGS) -Itests/support -Itests/fakes $(CFLAGS) \
	    $(if $(filter $(FUZZ_RELAXED),$<),$(FUZZ_RELAX)) $(FUZZ_SANITIZE) -c $< -o $@

$(FUZZ)/merge-can-receiver: $(FUZZ)/nocov/tests/fuzz/fuzz_can_receiver.o $(FUZZ)/libarmpose.a
	$(FUZZ_CC) $(CFLAGS) $(FUZZ_SANITIZE) -fsanitize=fuzzer $(link_inputs) -o $@ $(LDLIBS)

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
$(SAN)/fuzz-can-receiver-replay: $(call host_objs,$(SAN),tests/fuzz/fuzz_can_receiver.c \
                                 tests/fuzz/fuzz_file_driver.c) $(SAN)/libarmpose.a
	$(CC) $(CFLAGS) $(SANITIZE) $(link_inputs) -o $@ $(LDLIBS)

$(SAN)/fuzz-app-loop-replay: $(call host_objs,$(SAN),tests/fuzz/fuzz_app_loop.c \
                             tests/fuzz/fuzz_file_driver.c $(FUZZ_SUPPORT)) $(SAN)/libarmpose.a
	$(CC) $(CFLAGS) $(SANITIZE) $(link_inputs) -o $@ $(LDLIBS)
