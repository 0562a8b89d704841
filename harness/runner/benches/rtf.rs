//! `cargo bench -p poda-runner`: the same figures as `hil bench`
//! (poda_runner::bench), printed with their targets. Exact figures (cycles,
//! sizes, stack) are the same on every machine; timed ones are medians.

fn main() {
    match poda_runner::bench::run_bench(&poda_runner::bench::BenchOptions::default()) {
        Ok(report) => print!("{}", report.human()),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    }
}
