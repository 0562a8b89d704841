//! The exact figures `hil bench` reports, on the real firmware under
//! simavr (the built-in hover, 3 s): the stack is painted at boot
//! (firmware/src/hal/stack.c) and its high-water mark read back from the
//! simulated SRAM; awake cycles come from the sleep callback's count. These
//! are cycle- and byte-exact, so they are tested here; wall-clock figures
//! are only ever printed by `hil bench` / `cargo bench`.

use poda_proto::dev;
use poda_runner::bench::{elf_sizes, stack_high_water, RAMEND, STACK_PAINT};
use poda_runner::firmware;

#[test]
fn the_stack_is_painted_and_its_high_water_mark_is_measured() {
    let out = poda_hil::run_hover(10, 3.0, &[]);
    let sizes = elf_sizes(&firmware::prebuilt(10).expect("10 Hz ELF")).expect("avr-size");
    let end = sizes.end_of_static();
    assert!(sizes.text > 4096 && sizes.sram_static() > 0, "{sizes:?}");
    // Painted: right above the static data the SRAM still holds the paint.
    assert!(out.data_space[end..end + 64].iter().all(|&b| b == STACK_PAINT), "no paint above _end = {end:#x}");
    let used = stack_high_water(&out.data_space, end).expect("data space");
    // The firmware calls several levels deep (main -> est_step -> kf6 ...)
    // with float temporaries: tens to a few hundred bytes, never the whole SRAM.
    assert!((64..2048).contains(&used), "stack high-water {used} B");
    assert!(end + (used as usize) < RAMEND, "stack met the static data");
}

#[test]
fn awake_cycles_are_counted_apart_from_sleep() {
    let out = poda_hil::run_hover(10, 3.0, &[]);
    assert!(out.awake_cycles > 0 && out.awake_cycles < out.cycles, "{} of {}", out.awake_cycles, out.cycles);
    // Every tick's step (sensor reads + estimator) runs awake: the awake
    // total cannot be less than the steps the ticks report.
    let steps: u64 = out.ticks.iter().map(|t| t.frame.step_cycles as u64).sum();
    assert!(out.awake_cycles >= steps, "awake {} < sum of steps {steps}", out.awake_cycles);
    // At 10 Hz the CPU sleeps most of the time.
    assert!(out.awake_cycles * 5 < out.cycles, "awake {} of {}", out.awake_cycles, out.cycles);
}

#[test]
fn the_250_hz_build_runs_the_whole_pipeline_bit_exact() {
    // The TICK_HZ=250 build, the whole pipeline (five sensors read, the
    // estimator, a tick frame each tick), checked frame by frame against
    // the reference, every tick in its 4 ms period: none late (the cycles
    // are exact, so this is a fact of the firmware, not of the machine;
    // `hil bench`'s `overruns_250hz` is the same over 60 s). Before the
    // LiDAR was read every 2nd tick, each read waited for the measurement
    // the last one started and the loop ran behind its tick.
    let out = poda_hil::run_hover(250, 10.0, &[]);
    assert_eq!(out.hello.frame.tick_hz, 250);
    // 10 s less the boot before the first tick (about 60 ms): 2485.
    assert!(out.ticks.len() >= 2480, "{} ticks in 10 s", out.ticks.len());
    for w in out.ticks.windows(2) {
        let gap = w[1].frame.t_us - w[0].frame.t_us;
        assert_eq!(gap, 4_000, "tick {}: {gap} us after the one before", w[1].frame.seq);
        assert_eq!(w[1].frame.status & poda_proto::status::OVERRUN, 0, "tick {}: late", w[1].frame.seq);
    }
    // The parts slower than the tick are read no faster than they make
    // samples (main.c READ_EVERY): the HMC5883L (75 Hz) every 3rd tick,
    // the BMP280 (each read starting its next conversion, 43.2 ms at most:
    // 20 Hz) every 12th, the LiDAR (each read starting its next 4.5 ms
    // measurement) every 2nd; the others every tick. A tick that
    // does not read one has its health and fault bits clear; each one's
    // last read was healthy.
    for (i, every) in [(0usize, 1u32), (1, 1), (2, 3), (3, 12), (4, 2)] {
        let reads: Vec<u32> = out.ticks.iter().filter(|t| t.frame.read(i)).map(|t| t.frame.seq).collect();
        for w in reads.windows(2) {
            assert_eq!(w[1] - w[0], every, "{}: read at seq {} then {}", dev::NAMES[i], w[0], w[1]);
        }
        let last = out.ticks.iter().rev().find(|t| t.frame.read(i)).expect("read at least once");
        assert!(last.frame.health & (1 << i) != 0, "{}: its last read healthy", dev::NAMES[i]);
    }
    assert!(out.check.ticks_checked >= 2000 && out.check.clean(), "{:?}", out.check.first);
}
