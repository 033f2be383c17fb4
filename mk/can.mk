# The CAN protocol: firmware/can/armpose.dbc is the single source of truth; the C codec
# firmware/can/generated/armpose_can.[ch] is generated from it by cantools and committed as
# generated (the rest of firmware/can/ is written by hand).
#
#   make can-codegen    regenerate firmware/can/generated/armpose_can.[ch] after a DBC change
#                       (tests/python/test_can_codegen.py fails until then)
#   make can-busload    worst-case bus load and the largest posture rate (also in make bench)
#   $(CAN_CODEC_TOOL)   the C side of tests/python/test_can_codec.py, built by make test
#
# Included from the Makefile; uses its SAN, PYTHON, PYENV, CC, CFLAGS, SANITIZE, LDLIBS and
# host_objs.

CAN_DBC        := firmware/can/armpose.dbc
CAN_CODEC_TOOL := $(SAN)/can-codec-tool
# The tool links the CAN layer alone: it needs nothing else of the firmware.
CAN_SRC        := $(wildcard firmware/can/*.c) $(wildcard firmware/can/generated/*.c)

.PHONY: can-codegen can-busload

can-codegen: deps
	$(PYENV) $(PYTHON) -m armpose.can_codegen --dbc $(CAN_DBC) --output-dir firmware/can/generated

can-busload: deps
	@$(PYENV) $(PYTHON) -m armpose.busload --dbc $(CAN_DBC)

$(CAN_CODEC_TOOL): $(call host_objs,$(SAN),$(CAN_SRC) replay/number_text.c tests/can/can_codec_tool.c)
	$(CC) $(CFLAGS) $(SANITIZE) $^ -o $@ $(LDLIBS)
