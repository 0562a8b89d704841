//! Benchmark: real-time factor of the default scenario (the firmware on a
//! 1.2 m hover under simavr, sleep fast-forwarded) at 10 Hz and 100 Hz, and
//! the estimator's cost per stage in CPU cycles (exact: counted by the
//! simulated Timer3, identical on every run and machine).
//! Run with `cargo bench -p poda-runner`.

use poda_runner::synthetic::Hover;
use poda_runner::{firmware, run, RunConfig};

fn main() {
    let seconds = 60.0;
    println!("poda-runner bench: hover at 1.2 m, {seconds} s of virtual time per run, 5 runs each");
    for hz in [10u32, 100] {
        let elf = firmware::prebuilt(hz).expect("prebuilt ELF");
        let config = RunConfig::new(elf, (seconds * 1e9) as u64);
        let source = Hover { duration_s: seconds, ..Hover::default() };
        let mut rtfs = Vec::new();
        let mut cycles_per_s = Vec::new();
        let mut step = 0u32;
        let mut last = None;
        for _ in 0..5 {
            let out = run(&config, &source).expect("run");
            let wall = out.wall.as_secs_f64();
            rtfs.push(out.virtual_ns as f64 / 1e9 / wall);
            cycles_per_s.push(out.cycles as f64 / wall);
            step = out.ticks.iter().map(|t| t.frame.step_cycles).max().unwrap_or(0);
            last = Some(out);
        }
        rtfs.sort_by(f64::total_cmp);
        cycles_per_s.sort_by(f64::total_cmp);
        println!(
            "  {hz:>3} Hz: real-time factor median {:.0}x (min {:.0}x, max {:.0}x); {:.0} M virtual cycles/s (slept cycles included); max step {} cycles ({:.1} % duty)",
            rtfs[2],
            rtfs[0],
            rtfs[4],
            cycles_per_s[2] / 1e6,
            step,
            step as f64 * hz as f64 / 16e6 * 100.0
        );
        if let Some(out) = last {
            let c = poda_runner::summary::StepCycles::of(&out.ticks);
            let line = |name: &str, s: Option<poda_runner::summary::CycleStats>| {
                if let Some(s) = s {
                    println!("        {name:<10} cycles min {:>6} mean {:>9.1} max {:>6}", s.min, s.mean, s.max);
                }
            };
            line("estimator", c.estimator);
            for (name, s) in c.stages {
                line(&name, s);
            }
            if hz == 10 {
                let max = c.estimator.map(|s| s.max).unwrap_or(0);
                println!(
                    "        estimator step max {max} cycles: {} the 30000-cycle budget ({:.2} ms at 16 MHz)",
                    if max <= 30_000 { "within" } else { "OVER" },
                    max as f64 / 16e3
                );
            }
        }
    }
}
