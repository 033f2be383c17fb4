# The board image and the STM32F4 driver tests (see below).
