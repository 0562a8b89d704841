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

/* Largest raw frame: type + body + crc; the config frame (with its LIDAR
 * bias table) is the largest, then the tick frame. */
#define RAW_MAX (1u + sizeof(poda_config_t) + 2u)
_Static_assert(sizeof(poda_hello_t) <= sizeof(poda_config_t), "config is the largest frame");
_Static_assert(sizeof(poda_tick_t) <= sizeof(poda_config_t), "config is the largest frame");
_Static_assert(sizeof(poda_cal_result_t) <= sizeof(poda_config_t), "config is the largest frame");
_Static_assert(sizeof(poda_config_t) <= CMD_BODY_MAX, "commands fit the command buffer");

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

/* Host commands: COBS blocks ended by 0x00, with the same CRC. */
static uint8_t cmd_enc[CMD_BODY_MAX + 8];
static uint16_t cmd_len;
static uint8_t cmd_overlong;

static uint16_t expected_len(uint8_t type)
{
    switch (type) {
    case PODA_CMD_SET_CONFIG:
        return sizeof(poda_config_t);
    case PODA_FRAME_STARTCALIBRATION:
        return sizeof(poda_start_calibration_t);
    case PODA_FRAME_RESET:
        return sizeof(poda_reset_t);
#ifdef PODA_INJECT
    case PODA_FRAME_INJECT:
        return sizeof(poda_inject_t);
#endif
    default:
        return 0xFFFFu;
    }
}

/* Decodes the COBS block in cmd_enc into body; checks CRC, type and length. */
static uint8_t cmd_decode(uint8_t *type, uint8_t *body, uint16_t *n)
{
    static uint8_t raw[CMD_BODY_MAX + 8];
    uint16_t i = 0, out = 0;
    while (i < cmd_len) {
        uint8_t code = cmd_enc[i];
        if (code == 0 || i + code > cmd_len)
            return 0;
        for (uint8_t k = 1; k < code; k++)
            raw[out++] = cmd_enc[i + k];
        i = (uint16_t)(i + code);
        if (code != 0xFF && i < cmd_len)
            raw[out++] = 0;
    }
    if (out < 3)
        return 0;
    uint16_t crc = crc16_ccitt(raw, (uint16_t)(out - 2), 0xFFFFu);
    if ((uint8_t)crc != raw[out - 2] || (uint8_t)(crc >> 8) != raw[out - 1])
        return 0;
    uint16_t len = (uint16_t)(out - 3);
    if (len != expected_len(raw[0]))
        return 0;
    *type = raw[0];
    for (uint16_t k = 0; k < len; k++)
        body[k] = raw[1 + k];
    *n = len;
    return 1;
}

uint8_t telemetry_poll_command(uint8_t *type, uint8_t *body, uint16_t *n, uint8_t *rejected)
{
    uint8_t b;
    while (uart_read(&b)) {
        if (b != 0) {
            if (cmd_len < sizeof cmd_enc)
                cmd_enc[cmd_len++] = b;
            else
                cmd_overlong = 1;
            continue;
        }
        if (cmd_len == 0)
            continue;
        uint8_t ok = !cmd_overlong && cmd_decode(type, body, n);
        cmd_len = 0;
        cmd_overlong = 0;
        if (ok)
            return 1;
        *rejected = 1;
    }
    return 0;
}
