//! The human form of an [`Accuracy`] and an [`EnvelopeVerdict`], for the
//! `hil run` summary.

use super::{Accuracy, EnvelopeVerdict, ErrorStats, PosZ};
use std::fmt::Write;

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{x:.digits$}"))
}

fn line(s: &mut String, name: &str, e: Option<ErrorStats>, scale: f64, unit: &str) {
    let _ = match e {
        Some(e) => writeln!(
            s,
            "    {name:<12} rms {:>8.3} {unit:<4} bias {:>+9.3} {unit:<4} max {:>8.3} {unit:<4} (at {:.1} s)",
            e.rms * scale,
            e.bias * scale,
            e.max_abs * scale,
            e.max_at_s
        ),
        None => writeln!(s, "    {name:<12} -"),
    };
}

impl Accuracy {
    /// Lines for the run summary.
    pub fn human(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "  accuracy against the truth ({} of {} ticks compared; error = estimate - truth):",
            self.ticks_compared, self.ticks_total
        );
        if self.ticks_compared == 0 {
            // Every tick was inside a fault window (or its recovery), or
            // none had a truth sample: no error to show, no threshold known.
            let _ = writeln!(s, "    nothing to compare: no tick outside the faults had a truth sample");
            self.during_faults_line(&mut s);
            return s;
        }
        line(&mut s, "fused_h", self.fused_h, 100.0, "cm");
        line(&mut s, "range_f", self.range_f, 100.0, "cm");
        line(&mut s, "pos.x", self.pos.x, 1.0, "m");
        line(&mut s, "pos.y", self.pos.y, 1.0, "m");
        let z = match self.pos_z {
            PosZ::Displacement => "pos.z (disp)",
            PosZ::Height => "pos.z (h)",
        };
        line(&mut s, z, self.pos.z, 1.0, "m");
        line(&mut s, "vel.x", self.vel.x, 1.0, "m/s");
        line(&mut s, "vel.y", self.vel.y, 1.0, "m/s");
        line(&mut s, "vel.z", self.vel.z, 1.0, "m/s");
        let deg = 180.0 / std::f64::consts::PI;
        line(&mut s, "roll", self.att.roll, deg, "deg");
        line(&mut s, "pitch", self.att.pitch, deg, "deg");
        line(&mut s, "yaw", self.att.yaw, deg, "deg");
        let _ = writeln!(
            s,
            "    |vel| max {:.3} m/s (true speed max {:.3} m/s); horizontal error max {:.3} m",
            self.vel_abs_max_ms, self.truth_speed_max_ms, self.pos_xy_abs_max_m
        );
        self.during_faults_line(&mut s);
        if !self.stations.is_empty() {
            let _ = writeln!(
                s,
                "    stations (Table 1; variances in cm^2 and m^2/s^4; errors in cm):\n      {:>13} {:>7} {:>5} {:>8} {:>8} {:>8} {:>13} {:>13} {:>8} {:>8}",
                "window s", "h m", "ticks", "L,raw", "L,f", "fused", "a,raw x/y", "a,f x/y", "h rms", "h bias"
            );
            for st in &self.stations {
                let _ = writeln!(
                    s,
                    "      {:>6.1}-{:<6.1} {:>7} {:>5} {:>8} {:>8} {:>8} {:>6}/{:<6} {:>6}/{:<6} {:>8} {:>8}",
                    st.from_s,
                    st.to_s,
                    opt(st.height_m, 3),
                    st.ticks,
                    opt(st.lidar_raw_var_cm2, 3),
                    opt(st.range_f_var_cm2, 3),
                    opt(st.fused_h_var_cm2, 3),
                    opt(st.acc_raw_var_ms4[0], 3),
                    opt(st.acc_raw_var_ms4[1], 3),
                    opt(st.acc_f_var_ms4[0], 3),
                    opt(st.acc_f_var_ms4[1], 3),
                    opt(st.fused_h_rms_cm, 2),
                    opt(st.fused_h_bias_cm, 2),
                );
            }
        }
        for f in &self.flags {
            let first = f.false_alarm_first_s.map_or(String::new(), |t| format!(", the first at {t:.1} s"));
            let _ = writeln!(
                s,
                "    {:<12} ({} < {:.2} m): {} crossings, latency max {} s, {} missed, {} false-alarm ticks ({:.2} s{first}), on in {} ticks",
                f.flag,
                f.truth,
                f.threshold_m,
                f.crossings,
                opt(f.latency_max_s, 2),
                f.misses,
                f.false_alarm_ticks,
                f.false_alarm_s,
                f.on_ticks
            );
        }
        s
    }

    /// The line on the ticks left out for faults, if any were.
    fn during_faults_line(&self, s: &mut String) {
        if let Some(d) = &self.during_faults {
            let spans: Vec<String> = d
                .windows_s
                .iter()
                .map(|(a, b)| match b {
                    Some(b) => format!("{a:.1}-{b:.1} s"),
                    None => format!("{a:.1} s-end"),
                })
                .collect();
            let _ = match d.fused_h {
                Some(e) => writeln!(
                    s,
                    "    during the faults ({}; with {} s of recovery; left out of everything above and below): {} ticks, fused_h rms {:.2} cm, max {:.2} cm",
                    spans.join(", "),
                    super::FAULT_RECOVERY_S,
                    d.ticks,
                    e.rms * 100.0,
                    e.max_abs * 100.0
                ),
                None => writeln!(s, "    during the faults ({}): no truth height there", spans.join(", ")),
            };
        }
    }
}

impl EnvelopeVerdict {
    /// Lines for the run summary.
    pub fn human(&self) -> String {
        let mut s = String::new();
        let n = self.bounds.bounds().len();
        if self.met() && self.not_measured.len() == n {
            // Every tick inside a fault window, say: the bit-exact check
            // still ran, the accuracy one had nothing to judge.
            let _ = writeln!(
                s,
                "  envelope: NOT CHECKED, none of its {n} bounds measurable in this run ({})",
                self.not_measured.join(", ")
            );
            return s;
        } else if self.met() {
            let _ = write!(s, "  envelope: all {} bounds met", n - self.not_measured.len());
        } else {
            let _ = write!(s, "  envelope: {} of {} bounds EXCEEDED", self.exceeded.len(), n);
        }
        if !self.not_measured.is_empty() {
            let _ =
                write!(s, " ({} not measured in this run: {})", self.not_measured.len(), self.not_measured.join(", "));
        }
        s.push('\n');
        for e in &self.exceeded {
            let _ = writeln!(s, "    {e}");
        }
        s
    }
}
