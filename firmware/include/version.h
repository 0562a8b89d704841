/* Firmware version, reported in the hello frame. */
#ifndef PODA_VERSION_H
#define PODA_VERSION_H
#define FW_VERSION_MAJOR 0
#define FW_VERSION_MINOR 1
#define FW_VERSION_PATCH 0
#endif
