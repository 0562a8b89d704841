/* HMC5883L: ID A/B/C at 0x0A..0x0C = 'H' '4' '3'. The data registers
 * 0x03..0x08 hold X, Z, Y (MSB first); all six bytes are read in one burst
 * so the data lock releases (SENSORS.md §5.1.5), and the values are
 * returned in x, y, z order. SR 0x09 bit 0 RDY: a measurement is in the
 * output, cleared by reading all six. */
#include "drivers/hmc5883l.h"
#include "drivers/fault.h"
#include "hal/twi.h"

uint8_t hmc5883l_init(uint8_t id[3])
{
    id[0] = id[1] = id[2] = 0;
    twi_result_t r = twi_read_regs(HMC5883L_ADDR, 0x0A, id, 3);
    if (r != TWI_OK) {
        id[0] = id[1] = id[2] = 0;
        return twi_fault(r);
    }
    if (id[0] != 'H' || id[1] != '4' || id[2] != '3')
        return PODA_FAULT_INVALID;
    if ((r = twi_write_reg(HMC5883L_ADDR, 0x00, 0x18)) == TWI_OK && (r = twi_write_reg(HMC5883L_ADDR, 0x01, 0x20)) == TWI_OK)
        r = twi_write_reg(HMC5883L_ADDR, 0x02, 0x00);
    return twi_fault(r);
}

uint8_t hmc5883l_read(int16_t xyz[3], uint8_t *fresh)
{
    uint8_t f = hmc5883l_ready(fresh);
    if (f != 0)
        return f;
    uint8_t b[6];
    twi_result_t r = twi_read_regs(HMC5883L_ADDR, 0x03, b, 6);
    if (r != TWI_OK)
        return twi_fault(r);
    xyz[0] = (int16_t)(((uint16_t)b[0] << 8) | b[1]); /* X */
    xyz[2] = (int16_t)(((uint16_t)b[2] << 8) | b[3]); /* Z */
    xyz[1] = (int16_t)(((uint16_t)b[4] << 8) | b[5]); /* Y */
    for (uint8_t i = 0; i < 3; i++)
        if (xyz[i] == HMC5883L_OVERFLOW)
            return PODA_FAULT_RANGE;
    return 0;
}

uint8_t hmc5883l_ready(uint8_t *set)
{
    uint8_t sr = 0;
    twi_result_t r = twi_read_regs(HMC5883L_ADDR, 0x09, &sr, 1);
    *set = sr & 0x01; /* SR RDY */
    return twi_fault(r);
}
