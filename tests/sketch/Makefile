# Builds wire_probe.cpp as an Arduino Mega 2560 sketch from Debian's
# arduino-core-avr (core + Wire library), with avr-gcc, no Arduino IDE.
#   make -f tests/sketch/Makefile BUILD=dir
ARDUINO ?= /usr/share/arduino/hardware/arduino/avr
BUILD   ?= build/sketch
HERE    := $(dir $(lastword $(MAKEFILE_LIST)))
CORE    := $(ARDUINO)/cores/arduino
WIRE    := $(ARDUINO)/libraries/Wire/src
FLAGS   := -mmcu=atmega2560 -DF_CPU=16000000L -DARDUINO=10807 -DARDUINO_AVR_MEGA2560 -DARDUINO_ARCH_AVR \
           -I$(CORE) -I$(ARDUINO)/variants/mega -I$(WIRE) -I$(WIRE)/utility -Os -ffunction-sections -fdata-sections -w
CXXFLAGS := $(FLAGS) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics -fpermissive
CFLAGS  := $(FLAGS) -std=gnu11
SRC_C   := $(wildcard $(CORE)/*.c) $(WIRE)/utility/twi.c
# WString.cpp does not build with Debian's avr-g++ 5.4 (a non-constant array size);
# nothing here uses String, and --gc-sections drops what would.
SRC_CXX := $(filter-out %/WString.cpp,$(wildcard $(CORE)/*.cpp)) $(WIRE)/Wire.cpp $(HERE)wire_probe.cpp
SRC_S   := $(wildcard $(CORE)/*.S)
OBJS    := $(addprefix $(BUILD)/,$(notdir $(SRC_C:.c=.c.o) $(SRC_CXX:.cpp=.cpp.o) $(SRC_S:.S=.S.o)))
vpath %.c $(CORE) $(WIRE)/utility
vpath %.cpp $(CORE) $(WIRE) $(HERE)
vpath %.S $(CORE)

$(BUILD)/wire_probe.elf: $(OBJS)
	avr-gcc -mmcu=atmega2560 -Os -Wl,--gc-sections $^ -o $@ -lm

$(BUILD)/%.c.o: %.c | $(BUILD)
	avr-gcc $(CFLAGS) -c $< -o $@
$(BUILD)/%.cpp.o: %.cpp | $(BUILD)
	avr-g++ $(CXXFLAGS) -c $< -o $@
$(BUILD)/%.S.o: %.S | $(BUILD)
	avr-gcc $(FLAGS) -x assembler-with-cpp -c $< -o $@
$(BUILD):
	mkdir -p $@
