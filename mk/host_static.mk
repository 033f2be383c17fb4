# The host simulator's platform (hal/host/: the hal/*.h backends of armpose-sim's board
# modes, --adc-replay) and a statically linked armpose-sim for machines without this one's
# libraries: the QEMU VM of tests/vcan/run-in-vm.sh (tests/python/test_vcan_live.py).
#
#   $(SIM_STATIC)   build/host-static/armpose-sim: the release objects, linked -static
#                   (built by make test and make test-vcan)
#
# The port is kept out of LIB_SRC: the unit tests link fakes of the same hal/*.h functions
# (tests/fakes/), the simulator links these.
# Included from the Makefile; uses its BUILD, HOST, SAN, CC, RELEASE_CFLAGS, SANITIZE, LDLIBS,
# HOST_HAL_SRC, SIM_SRC, host_objs and link_inputs.

SIM_STATIC   := $(BUILD)/host-static$(ARITH_SUFFIX)/armpose-sim

$(SIM): $(call host_objs,$(HOST),$(HOST_HAL_SRC))
$(SIM_SAN): $(call host_objs,$(SAN),$(HOST_HAL_SRC))

# The release build's objects: the VM then runs exactly the code of $(SIM).
$(SIM_STATIC): $(call host_objs,$(HOST),$(SIM_SRC) $(HOST_HAL_SRC)) \
               $(HOST)/libarmpose.a
	@mkdir -p $(dir $@)
	$(CC) $(RELEASE_CFLAGS) -static $(link_inputs) -o $@ $(LDLIBS)

# A prerequisite of mk/vcan.mk's target, added here where SIM_STATIC is defined.
test-vcan: $(SIM_STATIC)
