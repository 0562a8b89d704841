/* Float conformance program: checks that avr-gcc/avr-libc f32 arithmetic
 * equals host (Rust) f32 arithmetic bit for bit (shared/DESIGN.md §4).
 *
 * It runs each f32 operation the estimator relies on (+ - * /, a*b+c as two
 * operations, sqrtf, int<->float conversions, < and >, negation, fabsf, and
 * the bits of a few decimal literals) on pseudo-random operands from a
 * xorshift32 generator, and sends every result on USART0 (1 Mbaud, polled,
 * no interrupts). tests/float_conformance/conformance.rs regenerates the same
 * operands with the same generator, computes the same operations in Rust f32
 * and compares bit for bit: every generator and case function below has a
 * twin of the same name there, and the two must change together. Draw each
 * random word in its own statement (or as the only call in an expression):
 * C leaves the order of a call's arguments unspecified, Rust does not.
 *
 * Stream (all multi-byte fields little-endian):
 *   header   "PFC1", seed u32, op count u8, then per op: id u8, width u8,
 *            case count u16
 *   payload  per op in header order, per case: the result, `width` bytes
 *            (f32 bits or integer; 1 byte 0/1 for comparisons)
 *   trailer  Fletcher sums s1 u16, s2 u16 (wrapping, over header and
 *            payload), then "END!"
 * then the CPU halts (cli; sleep), which simavr reports as done.
 *
 * Built by `make conformance` with the firmware's own CFLAGS and link line,
 * so it sees the same compiler flags and the same libgcc/libm routines; it
 * uses nothing from firmware/src.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#define SEED 0x5EEDF10Aul

/* Op ids (the Rust side's Op enum uses the same numbers). */
enum {
    OP_LITERAL = 1,
    OP_ADD = 2,
    OP_SUB = 3,
    OP_MUL = 4,
    OP_DIV = 5,
    OP_MUL_ADD = 6, /* a*b + c, two roundings */
    OP_SQRT = 7,
    OP_I16_TO_F = 8,
    OP_U16_TO_F = 9,
    OP_I32_TO_F = 10,
    OP_F_TO_I32 = 11,
    OP_F_TO_I16 = 12,
    OP_LT = 13,
    OP_GT = 14,
    OP_NEG = 15,
    OP_FABS = 16,
};

typedef struct {
    uint8_t id;
    uint8_t width; /* result bytes */
    uint16_t count;
} op_t;

#define N_LITERALS 16
static const op_t OPS[] = {
    {OP_LITERAL, 4, N_LITERALS},
    {OP_ADD, 4, 8192},
    {OP_SUB, 4, 8192},
    {OP_MUL, 4, 8192},
    {OP_DIV, 4, 8192},
    {OP_MUL_ADD, 4, 8192},
    {OP_SQRT, 4, 8192},
    {OP_I16_TO_F, 4, 4096},
    {OP_U16_TO_F, 4, 4096},
    {OP_I32_TO_F, 4, 4096},
    {OP_F_TO_I32, 4, 4096},
    {OP_F_TO_I16, 2, 4096},
    {OP_LT, 1, 4096},
    {OP_GT, 1, 4096},
    {OP_NEG, 4, 4096},
    {OP_FABS, 4, 4096},
};
#define N_OPS (sizeof OPS / sizeof OPS[0])

/* Constants of the kind the estimator is configured with (dt, g, scale
 * factors, variances). Written as decimal literals on both sides, so the
 * literal op also checks that avr-gcc and rustc round them alike. */
static const float LITERALS[N_LITERALS] = {
    0.1f, 0.01f,   0.001f, 9.8066f, 9.80665f, 0.5f,        1.0f,          2.0f,
    0.8f, 0.0039f, 0.02f,  1e-4f,   1e-6f,    3.14159265f, 0.0174532925f, 0.069565217f,
};

/* ---- the generator (xorshift32, Marsaglia 13/17/5) ----
 *
 * The generator is not under test, only its integer results matter, and
 * avr-gcc compiles a constant 32-bit shift as a bit-by-bit loop (up to 23
 * iterations of 7 cycles), which made it cost more than the float
 * operations. So the long shifts are split at a byte boundary (a byte move,
 * then a few single-bit shifts), with OPAQUE stopping gcc from merging the
 * two parts back, and GEN (O2) unrolls the short rest. The operations under
 * test (case_result and the libgcc/libm routines it calls) keep the
 * firmware's flags. */
#define GEN __attribute__((optimize("O2")))
#define OPAQUE(v) __asm__("" : "+r"(v))

static uint32_t rng_state;

GEN static void rng_seed(uint32_t seed, uint8_t op_id)
{
    rng_state = seed ^ ((uint32_t)op_id * 0x9E3779B9ul);
    if (rng_state == 0)
        rng_state = 1;
}

GEN static uint32_t rnd(void)
{
    uint32_t x = rng_state;
    uint32_t t = x << 8; /* x << 13 */
    OPAQUE(t);
    x ^= t << 5;
    t = x >> 16; /* x >> 17 */
    OPAQUE(t);
    x ^= t >> 1;
    x ^= x << 5;
    rng_state = x;
    return x;
}

static uint32_t f2u(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

static float u2f(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

/* A random word r is used as: bits 0-22 mantissa, bit 23 sign, bits 24-31
 * a selector byte that picks the exponent. */
GEN static uint8_t sel(uint32_t r) { return (uint8_t)(r >> 24); }

/* lo + floor(s * span / 256): a value in [lo, lo + span) from a byte. */
GEN static uint8_t pick(uint8_t s, uint8_t lo, uint16_t span) { return (uint8_t)(lo + (((uint16_t)s * span) >> 8)); }

GEN static float make(uint32_t r, uint8_t exponent)
{
    uint16_t e = (uint16_t)((uint16_t)exponent << 7); /* exponent << 23 */
    OPAQUE(e);
    return u2f(((r & 0x00800000ul) << 8) | ((uint32_t)e << 16) | (r & 0x007FFFFFul));
}

/* |x| in [2^-40, 2^41): products and quotients of two stay normal. */
GEN static float gen_wide(uint32_t r) { return make(r, pick(sel(r), 87, 81)); }

/* Estimator magnitudes: |x| in [2^-10, 2^14) (about 1e-3 to 1.6e4), or one
 * of the literals (1 in 8), random sign. */
GEN static float gen_typical(uint32_t r)
{
    uint8_t s = sel(r);
    if ((s & 7) == 0) {
        float c = LITERALS[(r >> 27) & 15];
        return (r & 0x00800000ul) ? -c : c;
    }
    return make(r, (uint8_t)(117 + (((uint16_t)(s >> 3) * 24) >> 5)));
}

/* A value whose exponent is within 26 of a's (random sign and mantissa):
 * sums and differences with real rounding and cancellation. */
GEN static float gen_near(float a, uint32_t r)
{
    uint16_t hi = (uint16_t)(f2u(a) >> 16); /* the exponent: bits 23-30 */
    OPAQUE(hi);
    uint8_t ea = (uint8_t)(hi >> 7);
    return make(r, (uint8_t)(ea + pick(sel(r), 0, 53) - 26));
}

/* |x| in [2^-4, 2^31): in range of int32_t. */
GEN static float gen_i32_range(uint32_t r) { return make(r, pick(sel(r), 123, 35)); }

/* |x| in [2^-4, 2^15): in range of int16_t. */
GEN static float gen_i16_range(uint32_t r) { return make(r, pick(sel(r), 123, 19)); }

/* ---- the cases ---- */

/* The operands of a two-operand case (add, subtract, compare) by k = i & 3:
 * both wide, both typical, wide and near it (or a itself when `same`),
 * typical and near it. */
static void gen_pair(uint8_t k, uint8_t same, float *a, float *b)
{
    if (k == 0) {
        *a = gen_wide(rnd());
        *b = gen_wide(rnd());
    } else if (k == 1) {
        *a = gen_typical(rnd());
        *b = gen_typical(rnd());
    } else if (k == 2) {
        *a = gen_wide(rnd());
        *b = same ? *a : gen_near(*a, rnd());
    } else {
        *a = gen_typical(rnd());
        *b = gen_near(*a, rnd());
    }
}

static uint32_t case_result(uint8_t id, uint16_t i)
{
    uint8_t k = (uint8_t)(i & 3);
    float a, b, c;
    switch (id) {
    case OP_LITERAL:
        return f2u(LITERALS[i]);
    case OP_ADD:
    case OP_SUB:
        gen_pair(k, 0, &a, &b);
        if (k == 3 && (i & 15) == 15) /* exact cancellation: the result is zero */
            b = id == OP_ADD ? -a : a;
        return f2u(id == OP_ADD ? a + b : a - b);
    case OP_MUL:
    case OP_DIV:
        a = (k == 0 || k == 3) ? gen_wide(rnd()) : gen_typical(rnd());
        b = (k == 0 || k == 2) ? gen_wide(rnd()) : gen_typical(rnd());
        return f2u(id == OP_MUL ? a * b : a / b);
    case OP_MUL_ADD: {
        float p;
        a = k == 0 ? gen_wide(rnd()) : gen_typical(rnd());
        b = k == 0 ? gen_wide(rnd()) : gen_typical(rnd());
        p = a * b;
        if (k == 1)
            c = gen_typical(rnd());
        else if (k == 3)
            c = -p; /* fused, this would be the rounding error of a*b */
        else
            c = gen_near(p, rnd());
        return f2u(a * b + c);
    }
    case OP_SQRT:
        if (k == 0 || k == 3) {
            a = fabsf(gen_wide(rnd()));
        } else if (k == 1) {
            a = fabsf(gen_typical(rnd()));
        } else {
            b = gen_typical(rnd());
            a = b * b; /* a square: the root is |b| when correctly rounded */
        }
        return f2u(sqrtf(a));
    case OP_I16_TO_F:
        return f2u((float)(int16_t)(uint16_t)rnd());
    case OP_U16_TO_F:
        return f2u((float)(uint16_t)rnd());
    case OP_I32_TO_F: {
        uint32_t r = rnd();
        return f2u((float)((int32_t)r >> (r & 31)));
    }
    case OP_F_TO_I32:
        a = (k & 1) ? gen_typical(rnd()) : gen_i32_range(rnd());
        return (uint32_t)(int32_t)a;
    case OP_F_TO_I16:
        a = (k & 1) ? gen_typical(rnd()) : gen_i16_range(rnd());
        return (uint16_t)(int16_t)a;
    case OP_LT:
    case OP_GT:
        gen_pair(k, 1, &a, &b); /* k 2: equal, both comparisons false */
        return id == OP_LT ? (a < b) : (a > b);
    case OP_NEG:
        a = (k & 1) ? gen_typical(rnd()) : gen_wide(rnd());
        return f2u(-a);
    case OP_FABS:
        a = (k & 1) ? gen_typical(rnd()) : gen_wide(rnd());
        return f2u(fabsf(a));
    default:
        return 0;
    }
}

/* ---- output ---- */

static uint16_t sum1, sum2;

static void put(uint8_t byte)
{
    while (!(UCSR0A & _BV(UDRE0)))
        ;
    UDR0 = byte;
    sum1 = (uint16_t)(sum1 + byte);
    sum2 = (uint16_t)(sum2 + sum1);
}

static void put_le(uint32_t v, uint8_t width)
{
    for (uint8_t j = 0; j < width; j++) {
        put((uint8_t)v);
        v >>= 8;
    }
}

int main(void)
{
    /* U2X before UBRR: simavr derives its byte time from the UBRR write. */
    UCSR0A = _BV(U2X0);
    UBRR0 = 1; /* 16 MHz / (8 * (1 + 1)) = 1 Mbaud */
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(TXEN0);

    put('P');
    put('F');
    put('C');
    put('1');
    put_le(SEED, 4);
    put((uint8_t)N_OPS);
    for (uint8_t o = 0; o < N_OPS; o++) {
        put(OPS[o].id);
        put(OPS[o].width);
        put_le(OPS[o].count, 2);
    }
    for (uint8_t o = 0; o < N_OPS; o++) {
        rng_seed(SEED, OPS[o].id);
        for (uint16_t i = 0; i < OPS[o].count; i++)
            put_le(case_result(OPS[o].id, i), OPS[o].width);
    }
    uint16_t s1 = sum1, s2 = sum2;
    put_le(s1, 2);
    put_le(s2, 2);
    put('E');
    put('N');
    put('D');
    UCSR0A |= _BV(TXC0); /* clear TXC, then wait for the last byte to leave */
    put('!');
    while (!(UCSR0A & _BV(TXC0)))
        ;

    cli();
    set_sleep_mode(SLEEP_MODE_PWR_DOWN);
    sleep_enable();
    sleep_cpu();
    for (;;)
        ;
}
