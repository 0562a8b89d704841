/* Telemetry framing (docs/protocol.md): COBS(type | body | crc16) 0x00,
 * CRC-16/CCITT-FALSE over type and body, little-endian bodies laid out by
 * the generated poda_proto.h. */
#ifndef TELEMETRY_H
#define TELEMETRY_H
#include "poda_proto.h"
#include <stdint.h>

uint16_t crc16_ccitt(const uint8_t *data, uint16_t n, uint16_t crc);
/* Frames and queues one frame. Returns 1 if the transmit buffer stalled. */
uint8_t telemetry_send(uint8_t type, const void *body, uint16_t n);
/* Feeds received bytes to the command decoder. Returns 1 when a whole,
 * valid command is ready in *type / body (n bytes); sets *rejected when a
 * damaged or unknown one was dropped. */
uint8_t telemetry_poll_command(uint8_t *type, uint8_t *body, uint16_t *n, uint8_t *rejected);
#define CMD_BODY_MAX 320u /* the Config body (SetConfig) is the largest command */
#endif
