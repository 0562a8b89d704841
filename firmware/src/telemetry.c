#include "telemetry.h"
#include "hal/uart.h"

uint16_t crc16_ccitt(const uint8_t *data, uint16_t n, uint16_t crc)
{
    for (uint16_t i = 0; i < n; i++) {
        crc ^= (uint16_t)data[i] << 8;
        for (uint8_t b = 0; b < 8; b++)
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
}

/* Largest raw frame: type + body + crc. */
#define RAW_MAX (1u + sizeof(poda_hello_t) > 1u + sizeof(poda_tick_t) ? 1u + sizeof(poda_hello_t) + 2u : 1u + sizeof(poda_tick_t) + 2u)

uint8_t telemetry_send(uint8_t type, const void *body, uint16_t n)
{
    static uint8_t raw[RAW_MAX];
    static uint8_t enc[RAW_MAX + RAW_MAX / 254u + 2u];
    if (n + 3u > sizeof raw)
        return 0;
    raw[0] = type;
    const uint8_t *b = (const uint8_t *)body;
    for (uint16_t i = 0; i < n; i++)
        raw[1 + i] = b[i];
    uint16_t crc = crc16_ccitt(raw, (uint16_t)(n + 1), 0xFFFFu);
    raw[n + 1] = (uint8_t)crc;
    raw[n + 2] = (uint8_t)(crc >> 8);
    uint16_t len = (uint16_t)(n + 3);

    /* COBS encode. */
    uint16_t out = 1, code_at = 0;
    uint8_t code = 1;
    for (uint16_t i = 0; i < len; i++) {
        if (raw[i] == 0) {
            enc[code_at] = code;
            code_at = out++;
            code = 1;
        } else {
            enc[out++] = raw[i];
            if (++code == 0xFF) {
                enc[code_at] = code;
                code_at = out++;
                code = 1;
            }
        }
    }
    enc[code_at] = code;
    enc[out++] = 0;
    return uart_write(enc, out);
}
