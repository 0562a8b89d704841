//! Where faults come from: one spec type for the `[[faults]]` entries of a
//! scenario and for `hil run --fault`, validated in one place.
//!
//! * TOML (a scenario's `[[faults]]`, stored in a vector's metadata as
//!   JSON): a [`FaultEntry`] — `device`, `kind`, `start_s`, `end_s`
//!   (optional), and the kind's parameters (`sigma`, `step`, `rate`,
//!   `size`, `width_ms`, `axis`, `seed`, `delay_ms`).
//! * The command line: `DEVICE:KIND@START[..END][,PARAM=VALUE…]`, times in
//!   seconds, e.g. `lidar_lite_v3:busy@30..40` or
//!   `adxl345:noise@10..12,sigma=2.0` ([`FaultSpec`]'s `FromStr`; its
//!   `Display` writes the same form back).
//!
//! Both become a [`FaultSpec`] through [`FaultEntry::spec`], whose errors
//! ([`FaultSpecError`]) name the bad field and say what is wrong with it:
//! an unknown device, a kind that device does not have, a bad time, an end
//! not after the start, an unknown, missing or out-of-range parameter.
//! Times are virtual time of the run (the simulation's clock, as the tick
//! frames' times), from 0 at power-up.

use crate::fault::{Fault, Kind, Specific, Window};
use crate::{adxl345, bmp280, hmc5883l, itg3205, lidar_lite_v3, Nanos, RegisterDevice};

/// What a spec needs to know about a device: its name, the unit and axes of
/// its physical input, its own fault kinds.
#[derive(Debug, Clone, Copy)]
pub struct DeviceInfo {
    pub name: &'static str,
    pub unit: &'static str,
    pub axes: usize,
    pub specific: &'static [Specific],
}

const fn info<D: RegisterDevice>() -> DeviceInfo {
    DeviceInfo { name: D::NAME, unit: D::INPUT_UNIT, axes: D::INPUT_AXES, specific: D::SPECIFIC_FAULTS }
}

/// The five devices of the PODA platform.
pub const DEVICES: [DeviceInfo; 5] = [
    info::<adxl345::Adxl345Model>(),
    info::<itg3205::Itg3205Model>(),
    info::<hmc5883l::Hmc5883lModel>(),
    info::<bmp280::Bmp280Model>(),
    info::<lidar_lite_v3::LidarLiteV3Model>(),
];

/// The device called `name`.
pub fn device_info(name: &str) -> Option<&'static DeviceInfo> {
    DEVICES.iter().find(|d| d.name == name)
}

/// Latest start or end accepted, s (a day, as the longest scenario).
pub const MAX_TIME_S: f64 = 86_400.0;
/// Default spike width, ms.
pub const DEFAULT_SPIKE_WIDTH_MS: f64 = 10.0;
/// Default lateness of a slow device, ms.
pub const DEFAULT_SLOW_DELAY_MS: f64 = 20.0;
/// Default seed of noise and spikes.
pub const DEFAULT_SEED: u64 = 1;

/// The parameters each kind takes; `true`: required.
fn params_of(kind: &str) -> &'static [(&'static str, bool)] {
    match kind {
        "noise" => &[("sigma", true), ("axis", false), ("seed", false)],
        "bias" => &[("step", true), ("axis", false)],
        "spike" => &[("rate", true), ("size", true), ("width_ms", false), ("axis", false), ("seed", false)],
        "slow" => &[("delay_ms", false)],
        _ => &[],
    }
}

/// One fault as a scenario's `[[faults]]` entry writes it (and a vector's
/// metadata stores it). [`FaultEntry::spec`] validates it.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultEntry {
    /// adxl345, itg3205, hmc5883l, bmp280 or lidar_lite_v3.
    pub device: String,
    /// The fault kind (docs/faults.md).
    pub kind: String,
    /// Start, s of virtual time.
    pub start_s: f64,
    /// End, s (omitted: to the end of the run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_s: Option<f64>,
    /// noise: σ, in the device's unit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<f64>,
    /// bias: the step, in the device's unit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<f64>,
    /// spike: spikes per second.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<f64>,
    /// spike: the outlier's size, in the device's unit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<f64>,
    /// spike: how long each lasts, ms (default 10, below 1/rate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width_ms: Option<f64>,
    /// noise, bias, spike on a 3-axis device: x, y or z (default all three).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<String>,
    /// noise, spike: the seed (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// slow: how late the device answers, ms (default 20).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_ms: Option<f64>,
}

/// A field of a fault that is wrong, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct FaultSpecError {
    /// The field (`device`, `kind`, `start_s`, `end_s`, a parameter) or,
    /// for the command-line form, the part of it.
    pub field: String,
    pub message: String,
}

fn err(field: &str, message: impl Into<String>) -> FaultSpecError {
    FaultSpecError { field: field.to_string(), message: message.into() }
}

/// A validated fault: the device it is on and its window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    pub device: &'static str,
    pub window: Window,
}

impl FaultEntry {
    /// The parameters given, by name.
    fn given(&self) -> Vec<&'static str> {
        let mut g = Vec::new();
        let pairs: [(&'static str, bool); 8] = [
            ("sigma", self.sigma.is_some()),
            ("step", self.step.is_some()),
            ("rate", self.rate.is_some()),
            ("size", self.size.is_some()),
            ("width_ms", self.width_ms.is_some()),
            ("axis", self.axis.is_some()),
            ("seed", self.seed.is_some()),
            ("delay_ms", self.delay_ms.is_some()),
        ];
        for (name, present) in pairs {
            if present {
                g.push(name);
            }
        }
        g
    }

    /// Sets parameter `name` from its text (the command-line form).
    fn set_param(&mut self, name: &str, value: &str) -> Result<(), FaultSpecError> {
        let number = |v: &str| v.trim().parse::<f64>().map_err(|_| err(name, format!("{v:?} is not a number")));
        match name {
            "sigma" => self.sigma = Some(number(value)?),
            "step" => self.step = Some(number(value)?),
            "rate" => self.rate = Some(number(value)?),
            "size" => self.size = Some(number(value)?),
            "width_ms" => self.width_ms = Some(number(value)?),
            "delay_ms" => self.delay_ms = Some(number(value)?),
            "axis" => self.axis = Some(value.trim().to_string()),
            "seed" => {
                self.seed = Some(
                    value
                        .trim()
                        .parse()
                        .map_err(|_| err(name, format!("{value:?} is not a whole number 0 or more")))?,
                )
            }
            _ => return Err(unknown_param(&self.kind, name)),
        }
        Ok(())
    }

    /// Validates the entry: the device and its kind, the times, the kind's
    /// parameters. Errors name the field.
    pub fn spec(&self) -> Result<FaultSpec, FaultSpecError> {
        let known = || DEVICES.iter().map(|d| d.name).collect::<Vec<_>>().join(", ");
        let dev = device_info(&self.device)
            .ok_or_else(|| err("device", format!("unknown device {:?} (known: {})", self.device, known())))?;
        let specific = dev.specific.iter().copied().find(|s| s.name() == self.kind);
        if specific.is_none() && !Kind::GENERIC.contains(&self.kind.as_str()) {
            let kinds: Vec<&str> = Kind::GENERIC.iter().copied().chain(dev.specific.iter().map(|s| s.name())).collect();
            return Err(err(
                "kind",
                format!("unknown fault kind {:?} for {} (its kinds: {})", self.kind, dev.name, kinds.join(", ")),
            ));
        }
        let (start_ns, end_ns) = self.times()?;
        self.check_params()?;
        let axis = self.axis(dev)?;
        let kind = match specific {
            Some(s) => Kind::Specific(s),
            None => self.generic_kind(dev, axis)?,
        };
        Ok(FaultSpec { device: dev.name, window: Window { kind, start_ns, end_ns } })
    }

    /// The window's start and end, ns; the end after the start.
    fn times(&self) -> Result<(Nanos, Option<Nanos>), FaultSpecError> {
        let start_ns = time_ns("start_s", self.start_s)?;
        let end_ns = match self.end_s {
            Some(e) => {
                let end = time_ns("end_s", e)?;
                if end <= start_ns {
                    return Err(err("end_s", format!("the end, {e} s, is not after the start, {} s", self.start_s)));
                }
                Some(end)
            }
            None => None,
        };
        Ok((start_ns, end_ns))
    }

    /// Every parameter given is one the kind takes, and every one it needs is given.
    fn check_params(&self) -> Result<(), FaultSpecError> {
        let takes = params_of(&self.kind);
        for p in self.given() {
            if !takes.iter().any(|(t, _)| *t == p) {
                return Err(unknown_param(&self.kind, p));
            }
        }
        for (p, required) in takes {
            if *required && !self.given().contains(p) {
                return Err(err(p, format!("a {} fault needs {p} (it takes: {})", self.kind, param_list(&self.kind))));
            }
        }
        Ok(())
    }

    /// A generic kind with its parameters checked (the name is one of [`Kind::GENERIC`]).
    fn generic_kind(&self, dev: &DeviceInfo, axis: Option<usize>) -> Result<Kind, FaultSpecError> {
        let seed = self.seed.unwrap_or(DEFAULT_SEED);
        Ok(match self.kind.as_str() {
            "nack" => Kind::Nack,
            "nack_data" => Kind::NackData,
            "bus_error" => Kind::BusError,
            "absent" => Kind::Absent,
            "silent" => Kind::Silent,
            "stuck" => Kind::Stuck,
            "dropout" => Kind::Dropout,
            "slow" => {
                let d = self.delay_ms.unwrap_or(DEFAULT_SLOW_DELAY_MS);
                positive("delay_ms", d, 10_000.0, "ms")?;
                Kind::Slow { delay_ns: (d * 1e6).round() as Nanos }
            }
            "noise" => {
                let sigma = self.sigma.unwrap_or_default();
                positive("sigma", sigma, 1e9, dev.unit)?;
                Kind::Noise { sigma, axis, seed }
            }
            "bias" => {
                let step = self.step.unwrap_or_default();
                finite("step", step, dev.unit)?;
                Kind::Bias { step, axis }
            }
            _ => self.spike(dev, axis, seed)?,
        })
    }

    /// spike, the last generic kind: rate, size and a width below 1/rate.
    fn spike(&self, dev: &DeviceInfo, axis: Option<usize>, seed: u64) -> Result<Kind, FaultSpecError> {
        let rate = self.rate.unwrap_or_default();
        positive("rate", rate, 10_000.0, "Hz")?;
        let size = self.size.unwrap_or_default();
        finite("size", size, dev.unit)?;
        let width = self.width_ms.unwrap_or(DEFAULT_SPIKE_WIDTH_MS);
        positive("width_ms", width, 1e6, "ms")?;
        if width * rate >= 1000.0 {
            return Err(err(
                "width_ms",
                format!(
                    "{width} ms spikes at {rate} Hz would overlap: the width must be below 1/rate = {} ms",
                    1000.0 / rate
                ),
            ));
        }
        Ok(Kind::Spike { rate_hz: rate, size, width_ns: (width * 1e6).round() as Nanos, axis, seed })
    }

    fn axis(&self, dev: &DeviceInfo) -> Result<Option<usize>, FaultSpecError> {
        let Some(a) = &self.axis else {
            return Ok(None);
        };
        if dev.axes < 3 {
            return Err(err("axis", format!("{}'s input ({}) has one axis: axis does not apply", dev.name, dev.unit)));
        }
        match a.as_str() {
            "x" => Ok(Some(0)),
            "y" => Ok(Some(1)),
            "z" => Ok(Some(2)),
            _ => Err(err("axis", format!("{a:?}: use x, y or z"))),
        }
    }
}

fn param_list(kind: &str) -> String {
    let p: Vec<&str> = params_of(kind).iter().map(|(n, _)| *n).collect();
    if p.is_empty() {
        "no parameters".to_string()
    } else {
        p.join(", ")
    }
}

fn unknown_param(kind: &str, name: &str) -> FaultSpecError {
    err(name, format!("unknown parameter {name:?} for a {kind} fault (it takes: {})", param_list(kind)))
}

fn time_ns(field: &str, s: f64) -> Result<Nanos, FaultSpecError> {
    if !(s.is_finite() && (0.0..=MAX_TIME_S).contains(&s)) {
        return Err(err(field, format!("{s} s: a time must be 0 to {MAX_TIME_S} s")));
    }
    Ok((s * 1e9).round() as Nanos)
}

fn positive(field: &str, v: f64, max: f64, unit: &str) -> Result<(), FaultSpecError> {
    if !(v.is_finite() && v > 0.0 && v <= max) {
        return Err(err(field, format!("{v} {unit}: must be above 0 and at most {max}")));
    }
    Ok(())
}

fn finite(field: &str, v: f64, unit: &str) -> Result<(), FaultSpecError> {
    if !(v.is_finite() && v.abs() <= 1e9) {
        return Err(err(field, format!("{v} {unit}: must be a finite number")));
    }
    Ok(())
}

/// Seconds of virtual time as the shortest decimal.
fn seconds(ns: Nanos) -> f64 {
    ns as f64 / 1e9
}

impl From<FaultSpec> for FaultEntry {
    fn from(f: FaultSpec) -> Self {
        entry(f.device, f.window)
    }
}

/// The entry that writes `window` on `device`.
fn entry(device: &str, w: Window) -> FaultEntry {
    {
        let mut e = FaultEntry {
            device: device.to_string(),
            kind: w.kind.name().to_string(),
            start_s: seconds(w.start_ns),
            end_s: w.end_ns.map(seconds),
            ..FaultEntry::default()
        };
        let axis = |a: Option<usize>| a.map(|i| ["x", "y", "z"][i.min(2)].to_string());
        match w.kind {
            Kind::Slow { delay_ns } => e.delay_ms = Some(delay_ns as f64 / 1e6),
            Kind::Noise { sigma, axis: a, seed } => {
                e.sigma = Some(sigma);
                e.axis = axis(a);
                e.seed = Some(seed);
            }
            Kind::Bias { step, axis: a } => {
                e.step = Some(step);
                e.axis = axis(a);
            }
            Kind::Spike { rate_hz, size, width_ns, axis: a, seed } => {
                e.rate = Some(rate_hz);
                e.size = Some(size);
                e.width_ms = Some(width_ns as f64 / 1e6);
                e.axis = axis(a);
                e.seed = Some(seed);
            }
            _ => {}
        }
        e
    }
}

impl serde::Serialize for FaultSpec {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        FaultEntry::from(*self).serialize(s)
    }
}

/// `DEVICE:KIND@START[..END][,PARAM=VALUE…]`.
impl std::fmt::Display for FaultSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let e = FaultEntry::from(*self);
        write!(f, "{}:{}@{}", e.device, e.kind, e.start_s)?;
        if let Some(end) = e.end_s {
            write!(f, "..{end}")?;
        }
        let numbers =
            [("sigma", e.sigma), ("step", e.step), ("rate", e.rate), ("size", e.size), ("width_ms", e.width_ms)];
        for (name, v) in numbers {
            if let Some(v) = v {
                write!(f, ",{name}={v}")?;
            }
        }
        if let Some(a) = &e.axis {
            write!(f, ",axis={a}")?;
        }
        if let Some(s) = e.seed {
            write!(f, ",seed={s}")?;
        }
        if let Some(d) = e.delay_ms {
            write!(f, ",delay_ms={d}")?;
        }
        Ok(())
    }
}

const FORM: &str = "expected DEVICE:KIND@START[..END][,PARAM=VALUE...], e.g. lidar_lite_v3:busy@30..40";

/// The command-line form; errors name the bad part.
impl std::str::FromStr for FaultSpec {
    type Err = FaultSpecError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let mut parts = text.split(',');
        let head = parts.next().unwrap_or_default();
        let (device, rest) =
            head.split_once(':').ok_or_else(|| err("spec", format!("no ':' after the device: {FORM}")))?;
        let (kind, times) =
            rest.split_once('@').ok_or_else(|| err("spec", format!("no '@START' after the kind: {FORM}")))?;
        let parse_time = |what: &str, t: &str| {
            t.trim().parse::<f64>().map_err(|_| err(what, format!("{t:?} is not a number of seconds ({FORM})")))
        };
        let (start, end) = match times.split_once("..") {
            Some((s, e)) => (parse_time("start", s)?, Some(parse_time("end", e)?)),
            None => (parse_time("start", times)?, None),
        };
        let mut e = FaultEntry {
            device: device.trim().to_string(),
            kind: kind.trim().to_string(),
            start_s: start,
            end_s: end,
            ..FaultEntry::default()
        };
        for p in parts {
            let (name, value) =
                p.split_once('=').ok_or_else(|| err(p, format!("parameter {p:?} is not PARAM=VALUE")))?;
            e.set_param(name.trim(), value)?;
        }
        // The times are the spec's START and END here, not TOML fields.
        e.spec().map_err(|x| match x.field.as_str() {
            "start_s" => FaultSpecError { field: "start".into(), ..x },
            "end_s" => FaultSpecError { field: "end".into(), ..x },
            _ => x,
        })
    }
}

/// What can go into a [`Faults`] list: a spec, or the old shorthand of a
/// device name and a [`Fault`] (`Fault::None` adds nothing).
pub trait IntoFaultSpec {
    fn into_fault_spec(self) -> Option<FaultSpecOrName>;
}

/// A fault spec, or one whose device name is not (yet) known to be one of
/// the platform's: the bus reports an unknown device when it is applied.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultSpecOrName {
    pub device: String,
    pub window: Window,
}

impl FaultSpecOrName {
    /// The fault as a `[[faults]]` entry.
    pub fn entry(&self) -> FaultEntry {
        entry(&self.device, self.window)
    }
}

impl IntoFaultSpec for FaultSpec {
    fn into_fault_spec(self) -> Option<FaultSpecOrName> {
        Some(FaultSpecOrName { device: self.device.to_string(), window: self.window })
    }
}

impl IntoFaultSpec for (String, Fault) {
    fn into_fault_spec(self) -> Option<FaultSpecOrName> {
        self.1.window().map(|window| FaultSpecOrName { device: self.0, window })
    }
}

impl IntoFaultSpec for (&str, Fault) {
    fn into_fault_spec(self) -> Option<FaultSpecOrName> {
        (self.0.to_string(), self.1).into_fault_spec()
    }
}

/// The faults of a run, in the order given (a vector's, then the command
/// line's).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults(Vec<FaultSpecOrName>);

impl Faults {
    pub fn push(&mut self, f: impl IntoFaultSpec) {
        self.0.extend(f.into_fault_spec());
    }

    pub fn iter(&self) -> std::slice::Iter<'_, FaultSpecOrName> {
        self.0.iter()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }
}

impl<T: IntoFaultSpec> FromIterator<T> for Faults {
    fn from_iter<I: IntoIterator<Item = T>>(iter: I) -> Self {
        let mut f = Faults::default();
        f.extend(iter);
        f
    }
}

impl<T: IntoFaultSpec> Extend<T> for Faults {
    fn extend<I: IntoIterator<Item = T>>(&mut self, iter: I) {
        for t in iter {
            self.push(t);
        }
    }
}

/// The entries of a scenario's `[[faults]]`, validated; an error names the
/// entry's index and field, as `faults[INDEX].FIELD`.
pub fn specs_of(entries: &[FaultEntry]) -> Result<Vec<FaultSpec>, FaultSpecError> {
    entries
        .iter()
        .enumerate()
        .map(|(i, e)| e.spec().map_err(|x| FaultSpecError { field: format!("faults[{i}].{}", x.field), ..x }))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<FaultSpec, FaultSpecError> {
        s.parse()
    }

    #[test]
    fn the_command_line_form() {
        let f = parse("lidar_lite_v3:busy@30..40").expect("valid");
        assert_eq!(f.device, "lidar_lite_v3");
        assert_eq!(
            f.window,
            Window { kind: Kind::Specific(Specific::Busy), start_ns: 30_000_000_000, end_ns: Some(40_000_000_000) }
        );
        assert_eq!(f.to_string(), "lidar_lite_v3:busy@30..40");
        let n = parse("adxl345:noise@10..12,sigma=2.0").expect("valid");
        assert_eq!(n.window.kind, Kind::Noise { sigma: 2.0, axis: None, seed: 1 });
        assert_eq!(n.to_string(), "adxl345:noise@10..12,sigma=2,seed=1");
        assert_eq!(parse(&n.to_string()), Ok(n), "Display parses back");
        let open = parse("bmp280:silent@5").expect("valid");
        assert_eq!(open.window.end_ns, None);
        let s = parse("itg3205:spike@1.5..9,rate=2,size=-30,axis=z,width_ms=5,seed=7").expect("valid");
        assert_eq!(
            s.window.kind,
            Kind::Spike { rate_hz: 2.0, size: -30.0, width_ns: 5_000_000, axis: Some(2), seed: 7 }
        );
        assert_eq!(parse(&s.to_string()), Ok(s));
        assert_eq!(parse("hmc5883l:slow@1..2").expect("valid").window.kind, Kind::Slow { delay_ns: 20_000_000 });
    }

    fn bad(s: &str, field: &str, says: &str) {
        match parse(s) {
            Ok(f) => panic!("{s:?} parsed as {f:?}"),
            Err(e) => {
                assert_eq!(e.field, field, "{s:?}: {e}");
                assert!(e.message.contains(says), "{s:?}: {e}");
            }
        }
    }

    #[test]
    fn errors_name_the_bad_part() {
        bad("lidar:busy@30..40", "device", "unknown device \"lidar\"");
        bad("adxl345:busy@30..40", "kind", "unknown fault kind \"busy\" for adxl345");
        bad("adxl345:busy@30..40", "kind", "saturate");
        bad("lidar_lite_v3:busy@3x..40", "start", "\"3x\" is not a number of seconds");
        bad("lidar_lite_v3:busy@30..4o", "end", "\"4o\"");
        bad("lidar_lite_v3:busy@40..30", "end", "the end, 30 s, is not after the start, 40 s");
        bad("lidar_lite_v3:busy@30..30", "end", "not after");
        bad("lidar_lite_v3:busy@-1", "start", "-1 s");
        bad("lidar_lite_v3:busy@inf", "start", "inf s");
        bad("adxl345:noise@10..12", "sigma", "a noise fault needs sigma");
        bad("adxl345:noise@10..12,sigma=0", "sigma", "above 0");
        bad("adxl345:noise@10..12,sigma=x", "sigma", "\"x\" is not a number");
        bad("adxl345:noise@10..12,sigma=1,sigmaa=2", "sigmaa", "unknown parameter \"sigmaa\" for a noise fault");
        bad("adxl345:bias@1,sigma=1", "sigma", "(it takes: step, axis)");
        bad("lidar_lite_v3:busy@1,step=1", "step", "it takes: no parameters");
        bad("lidar_lite_v3:bias@1,step=1,axis=x", "axis", "one axis");
        bad("adxl345:bias@1,step=1,axis=w", "axis", "x, y or z");
        bad("adxl345:spike@1,rate=200,size=1", "width_ms", "overlap");
        bad("adxl345:spike@1,rate=2", "size", "needs size");
        bad("adxl345:spike@1,rate=2,size=1,seed=-3", "seed", "whole number");
        bad("adxl345:bias@1,step", "step", "not PARAM=VALUE");
        bad("adxl345", "spec", "no ':'");
        bad("adxl345:bias", "spec", "no '@START'");
    }

    #[test]
    fn toml_entries_name_their_index() {
        let ok = FaultEntry {
            device: "bmp280".into(),
            kind: "skipped".into(),
            start_s: 1.0,
            end_s: Some(2.0),
            ..FaultEntry::default()
        };
        let bad = FaultEntry { end_s: Some(0.5), ..ok.clone() };
        assert_eq!(specs_of(std::slice::from_ref(&ok)).map(|v| v.len()), Ok(1));
        let e = specs_of(&[ok.clone(), bad]).expect_err("end before start");
        assert_eq!(e.field, "faults[1].end_s");
        assert_eq!(FaultEntry::from(ok.spec().expect("valid")), ok);
    }

    #[test]
    fn legacy_shorthand_goes_into_the_list() {
        let mut f = Faults::default();
        f.push(("itg3205".to_string(), Fault::Detached));
        f.push(("bmp280", Fault::None));
        f.push(parse("bmp280:nack@1..2").expect("valid"));
        assert_eq!(f.len(), 2);
        let all: Faults = [("a", Fault::SilentFrom(3))].into_iter().collect();
        assert_eq!(all.iter().next().map(|s| s.window.kind), Some(Kind::Silent));
    }
}
