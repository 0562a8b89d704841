//! Sensor faults on a timeline: what each emulated device does wrong, and
//! when (docs/faults.md has the table).
//!
//! A device carries a list of [`Window`]s, each a [`Kind`] of fault with a
//! start and an optional end in virtual time (active on `[start, end)`;
//! no end: to the end of the run). Several windows may overlap; their
//! effects add up. The device base ([`crate::Emulated`]) does the generic
//! kinds itself:
//!
//! * on the wire: [`Kind::Nack`] (address NACKed at every START in the
//!   window, the device's state kept), [`Kind::NackData`] (address ACKed,
//!   every written byte NACKed and dropped, reads find the bus released,
//!   0xFF), [`Kind::Absent`] (unplugged: nothing answers, and the device
//!   comes back at the end in its power-on state, its configuration lost),
//!   [`Kind::Silent`] (the part stops answering from the start, a
//!   transaction under way included; back at the end with its state kept),
//!   [`Kind::Slow`] (answers late: see [`Kind::Slow`]);
//! * in the registers: [`Kind::Stuck`] (every register frozen at its last
//!   value: no physics, writes dropped, reads without side effects) and
//!   [`Kind::Dropout`] (no new samples: the physics stops, so data-ready and
//!   status stop changing and the data registers hold their stale values,
//!   while configuration writes and read side effects still act);
//! * on the physical input, before the device quantises it:
//!   [`Kind::Noise`], [`Kind::Bias`], [`Kind::Spike`], in the device's
//!   physical unit ([`crate::RegisterDevice::INPUT_UNIT`]), through the
//!   device's [`crate::RegisterDevice::input_map`].
//!
//! The device-specific kinds ([`Specific`]) are done by the device files,
//! which ask their [`crate::Chip`] whether one is active
//! ([`crate::Chip::specific`]).
//!
//! Everything is deterministic: noise and spikes come from a counter-based
//! hash of the window's seed and the time, never from a generator whose
//! state depends on how often the firmware reads, so the same faults and
//! seed give the same bytes.

use crate::{Nanos, Track};
use std::sync::Arc;

/// A fault only some devices have; the device file does it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Specific {
    /// LIDAR-Lite v3: the busy flag never clears (no measurement completes
    /// in the window; one started completes at the window's end).
    Busy,
    /// LIDAR-Lite v3: every measurement completing in the window reads
    /// 1 cm, the invalid reading (as on no return).
    Invalid,
    /// BMP280: every conversion in the window reads the pressure channel as
    /// skipped, 0x80000 (as with its oversampling off).
    Skipped,
    /// HMC5883L: every measurement in the window reads −4096 on all three
    /// axes (the data-output overflow value).
    Overflow,
    /// ADXL345: every axis reads the end of its range, with the sign of
    /// the input (a shock beyond the range).
    Saturate,
}

impl Specific {
    pub fn name(self) -> &'static str {
        match self {
            Specific::Busy => "busy",
            Specific::Invalid => "invalid",
            Specific::Skipped => "skipped",
            Specific::Overflow => "overflow",
            Specific::Saturate => "saturate",
        }
    }
}

/// What goes wrong. See the module documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// The address is NACKed at every START in the window; the device keeps
    /// its state (configuration, sample clocks) and a transaction begun
    /// before the window runs to its end.
    Nack,
    /// The address is ACKed, every byte the master writes is NACKed and
    /// dropped (so a register write or a register-pointer write fails on
    /// its first data byte), and a read finds the bus released (0xFF).
    NackData,
    /// Not on the bus: nothing answers (address, bytes of a transaction
    /// under way); at the window's end the device is plugged back in and
    /// starts from its power-on state, its configuration lost.
    Absent,
    /// Every START addressed to the device loses arbitration: the master's
    /// TWI reports status 0x38 (arbitration lost, as when another master
    /// drives the bus), the device is not addressed and keeps its state.
    /// Done by the simulator's TWI adapter ([`crate::Bus::start_lost`]):
    /// simavr's TWI never reports a bus error or an arbitration loss itself.
    BusError,
    /// The part stops answering at the start, a transaction under way
    /// included (address and bytes NACKed, reads 0xFF); at the end it
    /// answers again with the state it had.
    Silent,
    /// The device answers late: the simulator's TWI cannot hold SCL low
    /// (simavr raises TWINT on its own clock, so a slave cannot stretch a
    /// byte), so lateness is modelled at the address phase: the first
    /// START of an attempt is NACKed, and every later one too until
    /// `delay_ns` has passed since it; the first START after that is
    /// ACKed and the transaction runs normally.
    Slow { delay_ns: Nanos },
    /// Every register frozen at its last value: the physics does not run,
    /// written data bytes are dropped (they are ACKed), reads have no side
    /// effects (a ready flag stays as it was).
    Stuck,
    /// No new samples: the physics does not run (data-ready and status
    /// stop changing, the data registers hold stale values); configuration
    /// writes and read side effects still act, and the device catches up
    /// at the window's end.
    Dropout,
    /// Extra white noise on the physical input: Gaussian (an Irwin–Hall
    /// sum of 12 uniforms, so bounded at ±6σ), σ = `sigma` in the
    /// device's unit, one draw per track sample per axis.
    Noise { sigma: f64, axis: Option<usize>, seed: u64 },
    /// A step `step` (device unit) added to the physical input.
    Bias { step: f64, axis: Option<usize> },
    /// Single outliers: spikes of `size` (device unit) lasting `width_ns`,
    /// at `rate_hz` a second on average (one in each 1/rate interval, at a
    /// seeded place in it).
    Spike { rate_hz: f64, size: f64, width_ns: Nanos, axis: Option<usize>, seed: u64 },
    /// A fault only some devices have.
    Specific(Specific),
}

impl Kind {
    /// The generic kinds' names, in the order docs/faults.md lists them.
    pub const GENERIC: [&'static str; 11] =
        ["nack", "nack_data", "bus_error", "absent", "silent", "slow", "stuck", "dropout", "noise", "bias", "spike"];

    pub fn name(&self) -> &'static str {
        match self {
            Kind::Nack => "nack",
            Kind::NackData => "nack_data",
            Kind::BusError => "bus_error",
            Kind::Absent => "absent",
            Kind::Silent => "silent",
            Kind::Slow { .. } => "slow",
            Kind::Stuck => "stuck",
            Kind::Dropout => "dropout",
            Kind::Noise { .. } => "noise",
            Kind::Bias { .. } => "bias",
            Kind::Spike { .. } => "spike",
            Kind::Specific(s) => s.name(),
        }
    }

    /// Whether the kind acts on the physical input (needs an input map).
    pub fn is_physical(&self) -> bool {
        matches!(self, Kind::Noise { .. } | Kind::Bias { .. } | Kind::Spike { .. })
    }
}

/// One fault on a device's timeline: active on `[start_ns, end_ns)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub kind: Kind,
    pub start_ns: Nanos,
    /// None: to the end of the run.
    pub end_ns: Option<Nanos>,
}

impl Window {
    pub fn active(&self, t: Nanos) -> bool {
        t >= self.start_ns && self.end_ns.is_none_or(|end| t < end)
    }
}

/// The old per-device fault, kept as shorthand: each is a timeline of at
/// most one window (`--detach`, `--silent-from`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Fault {
    /// The device answers normally (an empty timeline).
    #[default]
    None,
    /// Not on the bus for the whole run: [`Kind::Absent`] from 0, no end.
    Detached,
    /// Answers until this virtual time, then never again: [`Kind::Silent`]
    /// from it, no end.
    SilentFrom(Nanos),
}

impl Fault {
    /// The timeline the shorthand stands for.
    pub fn window(self) -> Option<Window> {
        match self {
            Fault::None => None,
            Fault::Detached => Some(Window { kind: Kind::Absent, start_ns: 0, end_ns: None }),
            Fault::SilentFrom(t) => Some(Window { kind: Kind::Silent, start_ns: t, end_ns: None }),
        }
    }
}

/// How a device turns a change of its physical input (`delta`, one value
/// per axis, in its [`crate::RegisterDevice::INPUT_UNIT`]) into the track
/// sample it serves: the sample converted to physical units, `delta`
/// added, quantised back.
pub type InputMap<S> = Arc<dyn Fn(S, [f64; 3]) -> S + Send + Sync>;

/// A device's faults, as its [`crate::Chip`] holds them.
#[derive(Clone)]
pub struct DeviceFaults<S> {
    windows: Vec<Window>,
    map: Option<InputMap<S>>,
}

impl<S> Default for DeviceFaults<S> {
    fn default() -> Self {
        Self { windows: Vec::new(), map: None }
    }
}

impl<S> std::fmt::Debug for DeviceFaults<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DeviceFaults").field("windows", &self.windows).field("input_map", &self.map.is_some()).finish()
    }
}

/// The generic faults active at one time, as the device base needs them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Active {
    pub nack: bool,
    pub nack_data: bool,
    pub absent: bool,
    pub silent: bool,
    /// The longest `delay_ns` of the slow windows active.
    pub slow: Option<Nanos>,
    pub stuck: bool,
    pub dropout: bool,
}

impl<S: Copy> DeviceFaults<S> {
    /// The timeline.
    pub fn windows(&self) -> &[Window] {
        &self.windows
    }

    pub(crate) fn set(&mut self, windows: Vec<Window>, map: Option<InputMap<S>>) {
        self.windows = windows;
        self.map = map;
    }

    /// Whether the device-specific fault `s` is active at `t`.
    pub fn specific(&self, s: Specific, t: Nanos) -> bool {
        self.windows.iter().any(|w| w.kind == Kind::Specific(s) && w.active(t))
    }

    pub(crate) fn active(&self, t: Nanos) -> Active {
        let mut a = Active::default();
        for w in self.windows.iter().filter(|w| w.active(t)) {
            match w.kind {
                Kind::Nack => a.nack = true,
                Kind::NackData => a.nack_data = true,
                Kind::Absent => a.absent = true,
                Kind::Silent => a.silent = true,
                Kind::Slow { delay_ns } => a.slow = Some(a.slow.map_or(delay_ns, |d| d.max(delay_ns))),
                Kind::Stuck => a.stuck = true,
                Kind::Dropout => a.dropout = true,
                _ => {}
            }
        }
        a
    }

    /// Whether the timeline has an absent window (the device then keeps
    /// its power-on state to come back in).
    pub(crate) fn has_absent(&self) -> bool {
        self.windows.iter().any(|w| w.kind == Kind::Absent)
    }

    /// The sample of `track` valid at `t`, with the physical-input faults
    /// active at `t` applied.
    pub fn input_at(&self, track: &Track<S>, t: Nanos) -> S {
        let base = *track.at(t);
        let Some(map) = &self.map else {
            return base;
        };
        let mut delta = [0.0f64; 3];
        let mut any = false;
        for w in self.windows.iter().filter(|w| w.active(t)) {
            let (add, axis) = match w.kind {
                Kind::Noise { sigma, axis, seed } => {
                    let key = track.time_at(t);
                    any = true;
                    for (a, d) in delta.iter_mut().enumerate() {
                        if axis.is_none_or(|x| x == a) {
                            *d += sigma * gauss(seed, key, a as u64);
                        }
                    }
                    continue;
                }
                Kind::Bias { step, axis } => (step, axis),
                Kind::Spike { rate_hz, size, width_ns, axis, seed } => {
                    if !spike_at(w.start_ns, rate_hz, width_ns, seed, t) {
                        continue;
                    }
                    (size, axis)
                }
                _ => continue,
            };
            any = true;
            for (a, d) in delta.iter_mut().enumerate() {
                if axis.is_none_or(|x| x == a) {
                    *d += add;
                }
            }
        }
        if any {
            map(base, delta)
        } else {
            base
        }
    }

    /// The first time after `t` at which [`DeviceFaults::input_at`] may
    /// change its answer: the track's next sample, or an edge of a
    /// physical-input fault (a window's start or end, a spike's).
    pub fn next_change_after(&self, track: &Track<S>, t: Nanos) -> Option<Nanos> {
        let mut next = track.next_time_after(t);
        let mut consider = |c: Nanos| {
            if c > t && next.is_none_or(|n| c < n) {
                next = Some(c);
            }
        };
        if self.map.is_some() {
            for w in self.windows.iter().filter(|w| w.kind.is_physical()) {
                consider(w.start_ns);
                if let Some(end) = w.end_ns {
                    consider(end);
                }
                if let Kind::Spike { rate_hz, width_ns, seed, .. } = w.kind {
                    if w.active(t) {
                        for e in spike_edges_near(w.start_ns, rate_hz, width_ns, seed, t) {
                            consider(e);
                        }
                    }
                }
            }
        }
        next
    }
}

/// A view of a track through the device's physical-input faults, for
/// device physics that walks the track (the BMP280's conversion schedule).
#[derive(Clone, Copy)]
pub struct Input<'a, S> {
    pub track: &'a Track<S>,
    pub faults: &'a DeviceFaults<S>,
}

impl<S: Copy> Input<'_, S> {
    /// [`DeviceFaults::input_at`].
    pub fn at(&self, t: Nanos) -> S {
        self.faults.input_at(self.track, t)
    }

    /// [`DeviceFaults::next_change_after`].
    pub fn next_time_after(&self, t: Nanos) -> Option<Nanos> {
        self.faults.next_change_after(self.track, t)
    }
}

/// SplitMix64's finaliser: a well-mixed 64-bit hash of `z`.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform value in [0, 1) from (`seed`, `key`, `i`), exact in f64.
fn uniform(seed: u64, key: u64, i: u64) -> f64 {
    let h = mix(mix(seed ^ mix(key)) ^ i);
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// A standard normal draw from (`seed`, `key`, `axis`): the sum of 12
/// uniforms less 6 (variance 1, bounded at ±6), with no transcendental
/// functions, so bit-identical everywhere.
pub fn gauss(seed: u64, key: u64, axis: u64) -> f64 {
    let mut sum = 0.0;
    for i in 0..12 {
        sum += uniform(seed, key, axis * 16 + i);
    }
    sum - 6.0
}

/// Start of spike `k` of a window starting at `start`: one spike in each
/// 1/rate interval, at a seeded place in it.
fn spike_start(start: Nanos, rate_hz: f64, seed: u64, k: u64) -> Nanos {
    let offset_s = (k as f64 + uniform(seed, k, 0xC0FFEE)) / rate_hz;
    start.saturating_add((offset_s * 1e9) as Nanos)
}

/// The spike intervals that can cover `t` (the one `t` falls in, and its
/// neighbours): `width_ns` is validated below 1/rate, so no others can.
fn spikes_near(start: Nanos, rate_hz: f64, seed: u64, t: Nanos) -> impl Iterator<Item = Nanos> {
    let k = ((t.saturating_sub(start)) as f64 * rate_hz / 1e9) as u64;
    (k.saturating_sub(1)..=k + 1).map(move |k| spike_start(start, rate_hz, seed, k))
}

fn spike_at(start: Nanos, rate_hz: f64, width_ns: Nanos, seed: u64, t: Nanos) -> bool {
    spikes_near(start, rate_hz, seed, t).any(|s| t >= s && t < s.saturating_add(width_ns))
}

fn spike_edges_near(start: Nanos, rate_hz: f64, width_ns: Nanos, seed: u64, t: Nanos) -> Vec<Nanos> {
    spikes_near(start, rate_hz, seed, t).flat_map(|s| [s, s.saturating_add(width_ns)]).collect()
}

/// Rounds `counts + delta · per_unit` to the nearest i16 (saturating): a
/// physical-unit change applied to a count.
pub fn add_counts(counts: i16, delta: f64, per_unit: f64) -> i16 {
    (f64::from(counts) + delta * per_unit).round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

#[cfg(test)]
mod tests {
    use super::*;

    fn faults(windows: Vec<Window>) -> DeviceFaults<i16> {
        let mut f = DeviceFaults::default();
        let map: InputMap<i16> = Arc::new(|s, d| add_counts(s, d[0], 10.0));
        f.set(windows, Some(map));
        f
    }

    #[test]
    fn windows_are_half_open() {
        let w = Window { kind: Kind::Nack, start_ns: 10, end_ns: Some(20) };
        assert!(!w.active(9) && w.active(10) && w.active(19) && !w.active(20));
        let open = Window { kind: Kind::Nack, start_ns: 10, end_ns: None };
        assert!(open.active(u64::MAX));
    }

    #[test]
    fn gauss_is_deterministic_and_standard() {
        assert_eq!(gauss(7, 1234, 0).to_bits(), gauss(7, 1234, 0).to_bits());
        assert_ne!(gauss(7, 1234, 0), gauss(8, 1234, 0));
        let n = 20_000u64;
        let xs: Vec<f64> = (0..n).map(|k| gauss(1, k, 0)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "variance {var}");
        assert!(xs.iter().all(|x| x.abs() <= 6.0));
    }

    #[test]
    fn bias_and_noise_act_only_inside_their_window() {
        let track = Track::new((0..100).map(|i| (i * 10, 100i16)).collect()).expect("valid track");
        let f = faults(vec![
            Window { kind: Kind::Bias { step: 2.0, axis: None }, start_ns: 200, end_ns: Some(400) },
            Window { kind: Kind::Noise { sigma: 1.0, axis: None, seed: 3 }, start_ns: 600, end_ns: Some(800) },
        ]);
        assert_eq!(f.input_at(&track, 199), 100);
        assert_eq!(f.input_at(&track, 200), 120);
        assert_eq!(f.input_at(&track, 399), 120);
        assert_eq!(f.input_at(&track, 400), 100);
        let noisy: Vec<i16> = (600..800).step_by(10).map(|t| f.input_at(&track, t)).collect();
        assert!(noisy.iter().any(|&v| v != 100), "{noisy:?}");
        // One draw per track sample: the same inside one sample's hold.
        assert_eq!(f.input_at(&track, 600), f.input_at(&track, 609));
        assert_eq!(f.input_at(&track, 800), 100);
        // The window's edges are changes of the input.
        assert_eq!(f.next_change_after(&track, 195), Some(200));
        assert_eq!(f.next_change_after(&track, 200), Some(210));
    }

    #[test]
    fn spikes_come_at_their_rate_and_width() {
        let track = Track::constant(0i16);
        let w = Window {
            kind: Kind::Spike { rate_hz: 10.0, size: 5.0, width_ns: 1_000_000, axis: None, seed: 9 },
            start_ns: 1_000_000_000,
            end_ns: Some(11_000_000_000),
        };
        let f = faults(vec![w]);
        // Sample every 0.1 ms for 12 s: count the spikes (rising edges).
        let mut spikes = 0;
        let mut prev = 0;
        let mut high = 0u64;
        for i in 0..120_000u64 {
            let t = i * 100_000;
            let v = f.input_at(&track, t);
            assert!(v == 0 || v == 50);
            if v == 50 {
                high += 1;
                assert!(w.active(t));
            }
            if v == 50 && prev == 0 {
                spikes += 1;
            }
            prev = v;
        }
        assert_eq!(spikes, 100, "10 Hz for 10 s");
        assert_eq!(high, 100 * 10, "each 1 ms wide");
        let t = spike_start(w.start_ns, 10.0, 9, 5);
        assert_eq!(f.next_change_after(&track, t - 1), Some(t));
        assert_eq!(f.next_change_after(&track, t), Some(t + 1_000_000));
    }

    #[test]
    fn legacy_faults_are_windows() {
        assert_eq!(Fault::None.window(), None);
        assert_eq!(Fault::Detached.window(), Some(Window { kind: Kind::Absent, start_ns: 0, end_ns: None }));
        assert_eq!(Fault::SilentFrom(5).window(), Some(Window { kind: Kind::Silent, start_ns: 5, end_ns: None }));
    }
}
