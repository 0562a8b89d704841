#include "telemetry.h"
#include "hal/uart.h"
#include <avr/pgmspace.h>

/* CRC-16/CCITT-FALSE (polynomial 0x1021, MSB first, initial value from the
 * caller), a byte at a time from a 256-entry table in flash: entry i is the
 * CRC register after shifting i << 8 through eight bit steps, so one byte
 * costs a table read and two XORs (about 15 cycles) instead of eight bit
 * steps (about 100). */
static const uint16_t crc_table[256] PROGMEM = {
    0x0000, 0x1021, 0x2042, 0x3063, 0x4084, 0x50A5, 0x60C6, 0x70E7,
    0x8108, 0x9129, 0xA14A, 0xB16B, 0xC18C, 0xD1AD, 0xE1CE, 0xF1EF,
    0x1231, 0x0210, 0x3273, 0x2252, 0x52B5, 0x4294, 0x72F7, 0x62D6,
    0x9339, 0x8318, 0xB37B, 0xA35A, 0xD3BD, 0xC39C, 0xF3FF, 0xE3DE,
    0x2462, 0x3443, 0x0420, 0x1401, 0x64E6, 0x74C7, 0x44A4, 0x5485,
    0xA56A, 0xB54B, 0x8528, 0x9509, 0xE5EE, 0xF5CF, 0xC5AC, 0xD58D,
    0x3653, 0x2672, 0x1611, 0x0630, 0x76D7, 0x66F6, 0x5695, 0x46B4,
    0xB75B, 0xA77A, 0x9719, 0x8738, 0xF7DF, 0xE7FE, 0xD79D, 0xC7BC,
    0x48C4, 0x58E5, 0x6886, 0x78A7, 0x0840, 0x1861, 0x2802, 0x3823,
    0xC9CC, 0xD9ED, 0xE98E, 0xF9AF, 0x8948, 0x9969, 0xA90A, 0xB92B,
    0x5AF5, 0x4AD4, 0x7AB7, 0x6A96, 0x1A71, 0x0A50, 0x3A33, 0x2A12,
    0xDBFD, 0xCBDC, 0xFBBF, 0xEB9E, 0x9B79, 0x8B58, 0xBB3B, 0xAB1A,
    0x6CA6, 0x7C87, 0x4CE4, 0x5CC5, 0x2C22, 0x3C03, 0x0C60, 0x1C41,
    0xEDAE, 0xFD8F, 0xCDEC, 0xDDCD, 0xAD2A, 0xBD0B, 0x8D68, 0x9D49,
    0x7E97, 0x6EB6, 0x5ED5, 0x4EF4, 0x3E13, 0x2E32, 0x1E51, 0x0E70,
    0xFF9F, 0xEFBE, 0xDFDD, 0xCFFC, 0xBF1B, 0xAF3A, 0x9F59, 0x8F78,
    0x9188, 0x81A9, 0xB1CA, 0xA1EB, 0xD10C, 0xC12D, 0xF14E, 0xE16F,
    0x1080, 0x00A1, 0x30C2, 0x20E3, 0x5004, 0x4025, 0x7046, 0x6067,
    0x83B9, 0x9398, 0xA3FB, 0xB3DA, 0xC33D, 0xD31C, 0xE37F, 0xF35E,
    0x02B1, 0x1290, 0x22F3, 0x32D2, 0x4235, 0x5214, 0x6277, 0x7256,
    0xB5EA, 0xA5CB, 0x95A8, 0x8589, 0xF56E, 0xE54F, 0xD52C, 0xC50D,
    0x34E2, 0x24C3, 0x14A0, 0x0481, 0x7466, 0x6447, 0x5424, 0x4405,
    0xA7DB, 0xB7FA, 0x8799, 0x97B8, 0xE75F, 0xF77E, 0xC71D, 0xD73C,
    0x26D3, 0x36F2, 0x0691, 0x16B0, 0x6657, 0x7676, 0x4615, 0x5634,
    0xD94C, 0xC96D, 0xF90E, 0xE92F, 0x99C8, 0x89E9, 0xB98A, 0xA9AB,
    0x5844, 0x4865, 0x7806, 0x6827, 0x18C0, 0x08E1, 0x3882, 0x28A3,
    0xCB7D, 0xDB5C, 0xEB3F, 0xFB1E, 0x8BF9, 0x9BD8, 0xABBB, 0xBB9A,
    0x4A75, 0x5A54, 0x6A37, 0x7A16, 0x0AF1, 0x1AD0, 0x2AB3, 0x3A92,
    0xFD2E, 0xED0F, 0xDD6C, 0xCD4D, 0xBDAA, 0xAD8B, 0x9DE8, 0x8DC9,
    0x7C26, 0x6C07, 0x5C64, 0x4C45, 0x3CA2, 0x2C83, 0x1CE0, 0x0CC1,
    0xEF1F, 0xFF3E, 0xCF5D, 0xDF7C, 0xAF9B, 0xBFBA, 0x8FD9, 0x9FF8,
    0x6E17, 0x7E36, 0x4E55, 0x5E74, 0x2E93, 0x3EB2, 0x0ED1, 0x1EF0,
};

static inline uint16_t crc_byte(uint16_t crc, uint8_t b)
{
    return (uint16_t)((crc << 8) ^ pgm_read_word(&crc_table[(uint8_t)(crc >> 8) ^ b]));
}

uint16_t crc16_ccitt(const uint8_t *data, uint16_t n, uint16_t crc)
{
    for (uint16_t i = 0; i < n; i++)
        crc = crc_byte(crc, data[i]);
    return crc;
}

/* Largest raw frame: type + body + crc; the config frame (with its LIDAR
 * bias table) is the largest, then the tick frame. */
#define RAW_MAX (1u + sizeof(poda_config_t) + 2u)
_Static_assert(sizeof(poda_hello_t) <= sizeof(poda_config_t), "config is the largest frame");
_Static_assert(sizeof(poda_tick_t) <= sizeof(poda_config_t), "config is the largest frame");
_Static_assert(sizeof(poda_cal_result_t) <= sizeof(poda_config_t), "config is the largest frame");
_Static_assert(sizeof(poda_config_t) <= CMD_BODY_MAX, "commands fit the command buffer");

/* One pass over type, body and CRC: each byte goes into the CRC and
 * straight into the COBS encoder (the same blocks as encoding the whole raw
 * frame afterwards, without a copy of it). `code_p` is the current block's
 * code byte, `o` the next free byte, `code` the block's length + 1. */
#define COBS_PUT(x)                                                                                                   \
    do {                                                                                                               \
        uint8_t v_ = (x);                                                                                              \
        if (v_ == 0) {                                                                                                 \
            *code_p = code;                                                                                            \
            code_p = o++;                                                                                              \
            code = 1;                                                                                                  \
        } else {                                                                                                       \
            *o++ = v_;                                                                                                 \
            if (++code == 0xFF) {                                                                                      \
                *code_p = code;                                                                                        \
                code_p = o++;                                                                                          \
                code = 1;                                                                                              \
            }                                                                                                          \
        }                                                                                                              \
    } while (0)

_Static_assert(UART_TX_BUF >= RAW_MAX + RAW_MAX / 254u + 2u, "a transmit buffer holds the largest encoded frame");

/* Encoded straight into a transmit buffer, which goes on the line as it is. */
uint8_t telemetry_send(uint8_t type, const void *body, uint16_t n)
{
    if (n + 3u > RAW_MAX)
        return 0;
    static uint8_t stalled; /* static: no stack frame, so Y is free for the loop below */
    stalled = 0;
    uint8_t *enc = uart_tx_acquire(&stalled);
    uint8_t *code_p = enc, *o = enc + 1;
    uint8_t code = 1;
    uint16_t crc = crc_byte(0xFFFFu, type);
    COBS_PUT(type);
    const uint8_t *b = (const uint8_t *)body;
    const uint8_t *end = b + n;
    /* The body: for each byte, crc = crc_byte(crc, v) and COBS_PUT(v), in
     * assembly (28 cycles a byte where the compiler's loop took 41: it
     * kept the four pointers in registers it had to shuffle each byte).
     * Per byte: the table entry at (crc >> 8 ^ v) * 2 gives the new CRC,
     * (crc << 8) ^ entry; a non-zero v is stored and lengthens the block;
     * a zero, or a block of 254, stores the block's code at code_p and
     * opens the next (code_p = o++, code = 1). */
    uint8_t v;
    __asm volatile("1:\n\t"
                   "cp %A[b], %A[end]\n\t"
                   "cpc %B[b], %B[end]\n\t"
                   "breq 9f\n\t"
                   "ld %[v], %a[b]+\n\t"
                   "mov r30, %B[crc]\n\t"
                   "eor r30, %[v]\n\t"
                   "ldi r31, 0\n\t"
                   "lsl r30\n\t"
                   "rol r31\n\t"
                   "subi r30, lo8(-(%[table]))\n\t"
                   "sbci r31, hi8(-(%[table]))\n\t"
                   "lpm __tmp_reg__, Z+\n\t"
                   "lpm %B[crc], Z\n\t"
                   "eor %B[crc], %A[crc]\n\t"
                   "mov %A[crc], __tmp_reg__\n\t"
                   "tst %[v]\n\t"
                   "breq 2f\n\t"
                   "st %a[o]+, %[v]\n\t"
                   "inc %[code]\n\t"
                   "cpi %[code], 0xFF\n\t"
                   "brne 1b\n"
                   "2:\n\t"
                   "movw r30, %[cp]\n\t"
                   "st Z, %[code]\n\t"
                   "movw %[cp], %[o]\n\t"
                   "adiw %[o], 1\n\t"
                   "ldi %[code], 1\n\t"
                   "rjmp 1b\n"
                   "9:\n\t"
                   : [b] "+x"(b), [o] "+y"(o), [cp] "+r"(code_p), [crc] "+r"(crc), [code] "+d"(code), [v] "=&r"(v)
                   : [end] "r"(end), [table] "i"(crc_table)
                   : "r30", "r31", "memory");
    COBS_PUT((uint8_t)crc);
    COBS_PUT((uint8_t)(crc >> 8));
    *code_p = code;
    *o++ = 0;
    uart_tx_send(enc, (uint16_t)(o - enc));
    return stalled;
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
    case PODA_FRAME_GETCONFIG:
        return sizeof(poda_get_config_t);
#ifdef PODA_INJECT
    case PODA_FRAME_INJECT:
        return sizeof(poda_inject_t);
#endif
    default:
        return 0xFFFFu;
    }
}

/* Decodes the COBS block in cmd_enc into body; checks CRC, type and length.
 * In place: a block of code c stands for c - 1 bytes and at most one zero,
 * so the decoded byte `out` never passes the encoded one being read
 * (out <= i + k - 1 < i + k), and the raw frame needs no buffer of its own. */
static uint8_t cmd_decode(uint8_t *type, uint8_t *body, uint16_t *n)
{
    uint8_t *raw = cmd_enc;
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
