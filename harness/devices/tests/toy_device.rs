//! A new device emulator needs only its register map and physics: this toy
//! thermometer (made up for the test, at 0x48) is a [`RegisterDevice`] of
//! about forty lines, and the device base does the rest — ACKs, the register
//! pointer surviving STOP, auto-increment, the served log, the counters,
//! faults, and downcasting it back out of the [`Bus`] — exactly as for the
//! five real emulators.

use poda_devices::regs::{Protocol, RegFile};
use poda_devices::{Bus, Chip, DeviceStats, Emulated, Fault, I2cDevice, Nanos, RegisterDevice, Served, Track};

const ADDR: u8 = 0x48;
const WHO_AM_I: u8 = 0x0F;
const CTRL: u8 = 0x20;
const STATUS: u8 = 0x27;
const TEMP_H: u8 = 0x28;
const TEMP_L: u8 = 0x29;
/// CTRL bit 0: measuring. CTRL bit 7: reset (the chip then ignores its address for 1 ms).
const CTRL_ON: u8 = 0x01;
const CTRL_RESET: u8 = 0x80;
const RESET_NS: Nanos = 1_000_000;

/// The toy's register map and physics, and nothing else.
#[derive(Default, Clone)]
struct Toy {
    new_data: bool,
    last_seen: Nanos,
    resetting_until: Nanos,
}

impl RegisterDevice for Toy {
    type Sample = i16;
    const NAME: &'static str = "toy";
    const DATA_START: u8 = TEMP_H;

    fn update(&mut self, chip: &mut Chip<i16>, now: Nanos) {
        let on = chip.regs.get(CTRL) & CTRL_ON != 0;
        if on && chip.track.has_sample_in(self.last_seen, now) {
            self.new_data = true;
        }
        self.last_seen = self.last_seen.max(now);
        if !chip.regs.in_read_burst() {
            let t = if on { *chip.track.at(now) } else { 0 };
            chip.regs.set_be16(TEMP_H, t as u16);
        }
        chip.regs.set(STATUS, u8::from(self.new_data));
    }

    fn write_reg(&mut self, chip: &mut Chip<i16>, reg: u8, value: u8, now: Nanos) {
        if reg == CTRL {
            if value & CTRL_RESET != 0 {
                chip.regs.set(CTRL, 0);
                self.resetting_until = now + RESET_NS;
            } else {
                chip.regs.set(CTRL, value & CTRL_ON);
            }
        }
    }

    fn output(regs: &RegFile) -> i16 {
        regs.get_be16(TEMP_H) as i16
    }

    fn after_read(&mut self, _chip: &mut Chip<i16>, reg: u8) {
        if reg == TEMP_L {
            self.new_data = false;
        }
    }

    fn answers(&self, now: Nanos) -> bool {
        now >= self.resetting_until
    }
}

fn toy(track: Track<i16>) -> Emulated<Toy> {
    let mut regs = RegFile::new(Protocol::sequential());
    regs.set(WHO_AM_I, 0xA5);
    Emulated::from_parts(ADDR, regs, track, Toy::default())
}

fn write(bus: &mut Bus, bytes: &[u8], t: Nanos) -> bool {
    let mut acked = bus.start(ADDR << 1, t);
    for &b in bytes {
        acked &= bus.write(b, t);
    }
    bus.stop(t);
    acked
}

fn read(bus: &mut Bus, n: usize, t: Nanos) -> Vec<u8> {
    bus.start(ADDR << 1 | 1, t);
    let out = (0..n).map(|i| bus.read(i + 1 < n, t)).collect();
    bus.stop(t);
    out
}

fn read_regs(bus: &mut Bus, reg: u8, n: usize, t: Nanos) -> Vec<u8> {
    write(bus, &[reg], t);
    read(bus, n, t)
}

#[test]
fn a_toy_device_needs_only_its_registers_and_physics() {
    let track = Track::new(vec![(0, 2150), (5_000_000, -40)]).expect("valid track");
    let mut bus = Bus::new();
    bus.attach(toy(track));
    assert_eq!(bus.devices().collect::<Vec<_>>(), vec![("toy", ADDR, &[][..])]);

    // Probe, identity, unimplemented registers read 0 and ignore writes.
    assert!(write(&mut bus, &[], 0), "a zero-length write is ACKed");
    assert!(!bus.start((ADDR + 1) << 1, 0), "nobody at 0x49");
    bus.stop(0);
    assert_eq!(read_regs(&mut bus, WHO_AM_I, 1, 0), vec![0xA5]);
    assert!(write(&mut bus, &[0x10, 0x55], 0));
    assert_eq!(read_regs(&mut bus, 0x10, 1, 0), vec![0]);

    // Off: data reads 0. On: the track sample-and-hold, big-endian, one burst
    // auto-incrementing from STATUS, and the pointer survives the STOP.
    assert_eq!(read_regs(&mut bus, TEMP_H, 2, 0), vec![0, 0]);
    assert!(write(&mut bus, &[CTRL, CTRL_ON], 1_000));
    assert_eq!(read_regs(&mut bus, TEMP_H, 2, 2_000), 2150i16.to_be_bytes().to_vec());
    assert_eq!(read_regs(&mut bus, STATUS, 1, 6_000_000), vec![1], "a new sample at 5 ms");
    write(&mut bus, &[STATUS], 6_000_000);
    assert_eq!(read(&mut bus, 1, 6_000_000), vec![1]);
    assert_eq!(read(&mut bus, 2, 6_000_000), (-40i16).to_be_bytes().to_vec(), "pointer moved on to TEMP_H");
    assert_eq!(read_regs(&mut bus, STATUS, 1, 6_000_000), vec![0], "cleared by reading TEMP_L");

    // The served log and the counters come from the base.
    let dev = bus.device::<Emulated<Toy>>().expect("the toy is on the bus");
    let served: Vec<Served<i16>> = dev.served().to_vec();
    assert_eq!(
        served,
        vec![
            Served { t_ns: 0, sample: 0 },
            Served { t_ns: 2_000, sample: 2150 },
            Served { t_ns: 6_000_000, sample: -40 }
        ]
    );
    assert_eq!(dev.reg(CTRL), CTRL_ON);
    assert_eq!(dev.pointer(), STATUS + 1);
    assert_eq!(
        dev.stats(),
        DeviceStats { read_transactions: 8, write_transactions: 10, bytes_read: 11, bytes_written: 11 }
    );
    assert_eq!(dev.name(), "toy");

    // Its own NACK window (answers), then the bus's faults, apply as to any device.
    assert!(write(&mut bus, &[CTRL, CTRL_RESET], 7_000_000));
    assert!(!write(&mut bus, &[], 7_500_000), "re-initialising: NACK");
    assert!(write(&mut bus, &[], 8_000_000));
    assert_eq!(read_regs(&mut bus, CTRL, 1, 8_000_000), vec![0]);
    assert!(bus.set_fault("toy", Fault::SilentFrom(9_000_000)));
    assert_eq!(read_regs(&mut bus, WHO_AM_I, 1, 9_000_000), vec![0xFF], "silent: the pull-ups read 0xFF");
}
