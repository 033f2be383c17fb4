# SocketCAN tests (included by the Makefile). tests/vcan/run-in-vm.sh runs a shell script
# where vcan0 is up: in a QEMU (TCG) VM booting Debian's linux-image-amd64 with a busybox
# initramfs when this machine's kernel has no CAN, on the host when it has vcan (see the
# comment at the top of that script). tests/python/test_vcan.py proves the harness;
# tests/python/test_vcan_live.py runs armpose-sim's live mode on vcan0 against its log mode
# (the static build, $(SIM_STATIC) of mk/host_static.mk, which adds it as a prerequisite).
# Both are also part of `make test`, which runs every file under tests/python.

.PHONY: test-vcan

test-vcan: deps
	@$(PYENV) $(PYTHON) -m pytest tests/python/test_vcan.py tests/python/test_vcan_live.py \
	    -q -rs -p no:cacheprovider
