# The CAN protocol: DBC, generated codec, bus load (see below).
