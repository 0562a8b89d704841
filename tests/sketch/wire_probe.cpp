// A plain Arduino sketch (Wire library, Arduino core from Debian's
// arduino-core-avr): reads each of the five PODA devices the way a hobby
// sketch would and prints the raw values on Serial. tests/sketch.rs builds
// it, runs it under `hil`'s simulator and compares every printed value with
// what the emulated devices served.
#include <Arduino.h>
#include <Wire.h>

static void writeReg(uint8_t addr, uint8_t reg, uint8_t value) {
  Wire.beginTransmission(addr);
  Wire.write(reg);
  Wire.write(value);
  Wire.endTransmission();
}

static uint8_t readRegs(uint8_t addr, uint8_t reg, uint8_t *buf, uint8_t n) {
  Wire.beginTransmission(addr);
  Wire.write(reg);
  if (Wire.endTransmission() != 0) return 0;
  uint8_t got = Wire.requestFrom(addr, n);
  for (uint8_t i = 0; i < got; i++) buf[i] = Wire.read();
  return got == n;
}

void setup() {
  Serial.begin(115200);
  Wire.begin();
  Wire.setClock(400000);
  writeReg(0x53, 0x31, 0x0B);  // ADXL345 full resolution, +-16 g
  writeReg(0x53, 0x2D, 0x08);  // measure
  writeReg(0x68, 0x3E, 0x01);  // ITG-3205 PLL X
  writeReg(0x68, 0x16, 0x1B);  // FS_SEL 3, 42 Hz
  writeReg(0x1E, 0x02, 0x00);  // HMC5883L continuous
  writeReg(0x77, 0xF4, 0x57);  // BMP280 x2/x16 normal
  delay(100);
  Serial.println("BEGIN");
}

static int16_t le(const uint8_t *b) { return (int16_t)(b[0] | (b[1] << 8)); }
static int16_t be(const uint8_t *b) { return (int16_t)((b[0] << 8) | b[1]); }

static uint8_t round_no = 0;

void loop() {
  uint8_t b[8];
  if (readRegs(0x53, 0x32, b, 6)) {
    Serial.print("ADXL "); Serial.print(le(b)); Serial.print(' ');
    Serial.print(le(b + 2)); Serial.print(' '); Serial.println(le(b + 4));
  }
  if (readRegs(0x68, 0x1B, b, 8)) {
    Serial.print("ITG "); Serial.print(be(b)); Serial.print(' '); Serial.print(be(b + 2)); Serial.print(' ');
    Serial.print(be(b + 4)); Serial.print(' '); Serial.println(be(b + 6));
  }
  if (readRegs(0x1E, 0x03, b, 6)) {  // X, Z, Y
    Serial.print("HMC "); Serial.print(be(b)); Serial.print(' ');
    Serial.print(be(b + 4)); Serial.print(' '); Serial.println(be(b + 2));
  }
  if (readRegs(0x77, 0xF7, b, 6)) {
    uint32_t p = ((uint32_t)b[0] << 12) | ((uint32_t)b[1] << 4) | (b[2] >> 4);
    uint32_t t = ((uint32_t)b[3] << 12) | ((uint32_t)b[4] << 4) | (b[5] >> 4);
    Serial.print("BMP "); Serial.print(t); Serial.print(' '); Serial.println(p);
  }
  writeReg(0x62, 0x00, 0x04);  // LIDAR-Lite: measure with bias correction
  uint8_t st = 1;
  for (uint16_t i = 0; i < 1000 && (st & 1); i++) readRegs(0x62, 0x01, &st, 1);
  if (readRegs(0x62, 0x8F, b, 2)) {
    Serial.print("LIDAR "); Serial.println((uint16_t)((b[0] << 8) | b[1]));
  }
  delay(50);
  if (++round_no == 8) {
    Serial.println("DONE");
    Serial.flush();
    for (;;) {}
  }
}
