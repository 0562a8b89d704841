//! A scenario's accuracy envelope: the `[expect]` table, bounds on the
//! metrics `hil run` computes against the truth (docs/accuracy.md).
//!
//! ```toml
//! [expect]
//! station_fused_h_rms_cm = 2.0     # at every hovering station
//! vel_abs_max_ms = 1.0             # |estimated velocity|, whole run
//! landing_zone_latency_s = 1.0     # after the truth crosses landing_m
//! landing_zone_false_alarm_ticks = 0
//! ```
//!
//! Every bound is an upper bound (the metric must be ≤ it); an omitted key
//! is not checked. Unknown keys are errors naming the key (the struct is
//! `deny_unknown_fields`). The table is part of the scenario, so it is
//! written into every vector's metadata with the rest of the scenario and
//! `hil run` finds it there. The metric each key names is computed in
//! `poda_runner::accuracy`; the list of keys is [`Expect::NAMES`].

/// Declares the `[expect]` keys once: the struct, its list of names and
/// the bounds a table sets.
macro_rules! expect_table {
    ($($(#[doc = $doc:expr])+ $name:ident,)+) => {
        /// The `[expect]` table of a scenario. See the module documentation.
        #[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
        #[serde(deny_unknown_fields)]
        pub struct Expect {
            $(
                $(#[doc = $doc])+
                #[serde(default, skip_serializing_if = "Option::is_none")]
                pub $name: Option<f64>,
            )+
        }

        impl Expect {
            /// Every key the table accepts, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$(stringify!($name)),+];

            /// The bounds this table sets, (key, bound), in declaration order.
            pub fn bounds(&self) -> Vec<(&'static str, f64)> {
                let mut out = Vec::new();
                $(
                    if let Some(b) = self.$name {
                        out.push((stringify!($name), b));
                    }
                )+
                out
            }
        }
    };
}

expect_table! {
    /// RMS of the fused height error over the whole run, cm.
    fused_h_rms_cm,
    /// Largest |fused height error| over the whole run, cm.
    fused_h_abs_max_cm,
    /// Largest fused-height RMS error at any hovering station, cm.
    station_fused_h_rms_cm,
    /// The fused-height RMS over the whole run as a ratio to the achievable
    /// limit's: a host-side f64 causal filter that knows the generator's
    /// noise model (`hil report`, docs/accuracy.md). Measured by `hil run`
    /// on a synthetic vector with a height truth.
    fused_h_limit_ratio,
    /// The largest, over the hovering stations, of the fused-height RMS at
    /// a station as a ratio to the same limit filter's RMS there (`hil run`
    /// prints both per station): a bound that holds for any seed, where an
    /// absolute one in cm fails the seeds whose noise no causal filter
    /// averages below it. Measured as `fused_h_limit_ratio` is.
    station_fused_h_limit_ratio,
    /// Largest |fused height error| while a fault is applied and for
    /// `FAULT_RECOVERY_S` after it, cm (the other metrics leave those ticks out).
    fault_fused_h_abs_max_cm,
    /// Largest |fused-height bias| at any hovering station, cm.
    station_fused_h_bias_cm,
    /// Largest variance of range_f at any hovering station, cm² (Table 1).
    station_range_f_var_cm2,
    /// Largest variance of fused_h at any hovering station, cm² (Table 1).
    station_fused_h_var_cm2,
    /// RMS of the range_f error (along the LiDAR axis), cm.
    range_f_rms_cm,
    /// Largest |range_f error|, cm.
    range_f_abs_max_cm,
    /// Largest horizontal position error (the length of the x-y error), m.
    pos_xy_abs_max_m,
    /// Largest |pos[2] error|, m.
    pos_z_abs_max_m,
    /// Largest |estimated velocity| (the length of vel), m/s.
    vel_abs_max_ms,
    /// RMS of the length of the velocity error, m/s.
    vel_err_rms_ms,
    /// Largest |roll error| or |pitch error|, degrees.
    att_abs_max_deg,
    /// Largest |yaw error| (yaw relative to the first tick), degrees.
    yaw_abs_max_deg,
    /// Largest OBSTACLE latency after the true range crosses obstacle_m, s.
    obstacle_latency_s,
    /// Largest LANDING_ZONE latency after the true height crosses landing_m, s.
    landing_zone_latency_s,
    /// Largest TOUCHDOWN latency after the true height crosses touchdown_m, s.
    touchdown_latency_s,
    /// Ticks with OBSTACLE on while the true range is ≥ obstacle_m + 10 cm.
    obstacle_false_alarm_ticks,
    /// Ticks with LANDING_ZONE on while the true height is ≥ landing_m + 10 cm.
    landing_zone_false_alarm_ticks,
    /// Ticks with TOUCHDOWN on while the true height is ≥ touchdown_m + 10 cm.
    touchdown_false_alarm_ticks,
    /// False-alarm ticks of the three flags together.
    false_alarm_ticks,
    /// OBSTACLE's false-alarm time (its false-alarm ticks' periods), s: the
    /// bound that means the same at every tick rate.
    obstacle_false_alarm_s,
    /// LANDING_ZONE's false-alarm time, s.
    landing_zone_false_alarm_s,
    /// TOUCHDOWN's false-alarm time, s.
    touchdown_false_alarm_s,
    /// Truth crossings that a flag did not follow (the three flags together).
    misses,
}

impl Expect {
    /// Whether the table sets no bound (it is then left out of the TOML and
    /// the metadata).
    pub fn is_empty(&self) -> bool {
        self.bounds().is_empty()
    }

    /// Each bound must be a finite number ≥ 0: returns the offending key
    /// (`expect.<key>`) and why.
    pub fn invalid(&self) -> Option<(String, String)> {
        self.bounds().into_iter().find_map(|(name, b)| {
            (!(b.is_finite() && b >= 0.0))
                .then(|| (format!("expect.{name}"), format!("{b} is not a bound: give a finite number ≥ 0")))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_parse_and_unknown_keys_name_the_key() {
        let e: Expect = toml::from_str("fused_h_rms_cm = 2.0\nmisses = 0").expect("parses");
        assert_eq!(e.bounds(), vec![("fused_h_rms_cm", 2.0), ("misses", 0.0)]);
        assert!(!e.is_empty());
        assert!(Expect::default().is_empty());
        let err = toml::from_str::<Expect>("fused_h_rms = 2.0").expect_err("unknown key").to_string();
        assert!(err.contains("fused_h_rms"), "{err}");
        assert_eq!(Expect::NAMES.len(), 28);
        assert!(Expect::NAMES.contains(&"landing_zone_latency_s"));
    }

    #[test]
    fn bounds_must_be_finite_and_not_negative() {
        let e = Expect { vel_abs_max_ms: Some(-1.0), ..Expect::default() };
        let (key, why) = e.invalid().expect("invalid");
        assert_eq!(key, "expect.vel_abs_max_ms");
        assert!(why.contains("-1"), "{why}");
        let e = Expect { misses: Some(f64::NAN), ..Expect::default() };
        assert_eq!(e.invalid().map(|(k, _)| k).as_deref(), Some("expect.misses"));
        assert_eq!(Expect { misses: Some(0.0), ..Expect::default() }.invalid(), None);
    }
}
