//! Time-stamped sample tracks, served sample-and-hold (DESIGN.md §2).

use crate::Nanos;

/// Samples in non-decreasing time order. [`Track::at`] gives the sample valid
/// at a time: the last one at or before it (the first one before the track
/// starts).
#[derive(Debug, Clone, PartialEq)]
pub struct Track<T> {
    samples: Vec<(Nanos, T)>,
}

/// Why a list of samples is not a track.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TrackError {
    #[error("a track needs at least one sample")]
    Empty,
    #[error("sample {index} at {t_ns} ns is earlier than the sample before it at {prev_ns} ns")]
    Backwards { index: usize, t_ns: Nanos, prev_ns: Nanos },
}

impl<T: Clone> Track<T> {
    /// A track from `(time, sample)` pairs, which must not go backwards in time.
    pub fn new(samples: Vec<(Nanos, T)>) -> Result<Self, TrackError> {
        if samples.is_empty() {
            return Err(TrackError::Empty);
        }
        for (index, pair) in samples.windows(2).enumerate() {
            if pair[1].0 < pair[0].0 {
                return Err(TrackError::Backwards { index: index + 1, t_ns: pair[1].0, prev_ns: pair[0].0 });
            }
        }
        Ok(Self { samples })
    }

    /// A track holding one value for all time.
    pub fn constant(value: T) -> Self {
        Self { samples: vec![(0, value)] }
    }

    /// The sample valid at `t`: the last one whose time is ≤ `t`, or the
    /// first sample when `t` is before the track starts.
    pub fn at(&self, t: Nanos) -> &T {
        let i = self.samples.partition_point(|(ts, _)| *ts <= t);
        &self.samples[i.saturating_sub(1)].1
    }

    /// Time stamp of the sample [`Track::at`] gives for `t` (the first
    /// sample's for a `t` before the track starts).
    pub fn time_at(&self, t: Nanos) -> Nanos {
        let i = self.samples.partition_point(|(ts, _)| *ts <= t);
        self.samples[i.saturating_sub(1)].0
    }

    /// Time of the first sample strictly after `t`, if there is one: the
    /// next time [`Track::at`] may change its answer.
    pub fn next_time_after(&self, t: Nanos) -> Option<Nanos> {
        let i = self.samples.partition_point(|(ts, _)| *ts <= t);
        self.samples.get(i).map(|(ts, _)| *ts)
    }

    /// Whether a sample time falls in `(after, until]`: a device that last
    /// looked at the track at `after` has a new sample at `until`.
    pub fn has_sample_in(&self, after: Nanos, until: Nanos) -> bool {
        self.next_time_after(after).is_some_and(|ts| ts <= until)
    }

    /// The same track, every sample `offset` later.
    pub fn shifted(&self, offset: Nanos) -> Self {
        Self { samples: self.samples.iter().map(|(t, v)| (t.saturating_add(offset), v.clone())).collect() }
    }

    /// All samples.
    pub fn samples(&self) -> &[(Nanos, T)] {
        &self.samples
    }

    /// Number of samples (at least one).
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Always false: a track has at least one sample.
    pub fn is_empty(&self) -> bool {
        false
    }
}

/// A sample a device served, with the virtual time at which the master
/// started reading it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Served<T> {
    pub t_ns: Nanos,
    pub sample: T,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_and_hold() {
        let t = Track::new(vec![(10, 1), (20, 2), (20, 3), (30, 4)]).expect("valid track");
        assert_eq!(*t.at(0), 1);
        assert_eq!(*t.at(10), 1);
        assert_eq!(*t.at(19), 1);
        assert_eq!(*t.at(20), 3);
        assert_eq!(*t.at(29), 3);
        assert_eq!(*t.at(1_000), 4);
    }

    #[test]
    fn next_sample_time() {
        let t = Track::new(vec![(10, 1), (20, 2), (20, 3), (30, 4)]).expect("valid track");
        assert_eq!(t.next_time_after(0), Some(10));
        assert_eq!(t.next_time_after(10), Some(20));
        assert_eq!(t.next_time_after(20), Some(30));
        assert_eq!(t.next_time_after(30), None);
        assert!(t.has_sample_in(10, 20));
        assert!(!t.has_sample_in(20, 29));
        assert!(!Track::constant(5).has_sample_in(0, u64::MAX));
    }

    #[test]
    fn rejects_backwards_and_empty() {
        assert_eq!(Track::new(vec![(10, 1), (5, 2)]), Err(TrackError::Backwards { index: 1, t_ns: 5, prev_ns: 10 }));
        assert_eq!(Track::<u8>::new(vec![]), Err(TrackError::Empty));
    }
}

/// One track per sensor of the PODA platform: what each device will serve.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracks {
    pub accel: Track<crate::AccelSample>,
    pub gyro: Track<crate::GyroSample>,
    pub mag: Track<crate::MagSample>,
    pub baro: Track<crate::BaroSample>,
    pub lidar: Track<crate::LidarSample>,
}

impl Tracks {
    /// Each track shifted later by its own offset (accel, gyro, mag, baro, lidar).
    pub fn shifted(&self, offsets: [Nanos; 5]) -> Self {
        Tracks {
            accel: self.accel.shifted(offsets[0]),
            gyro: self.gyro.shifted(offsets[1]),
            mag: self.mag.shifted(offsets[2]),
            baro: self.baro.shifted(offsets[3]),
            lidar: self.lidar.shifted(offsets[4]),
        }
    }
}
