//! The board's EEPROM: image files (`--eeprom board.eep`) and the records
//! the firmware keeps in it (firmware/src/config_store.c, same layout).
//!
//! - at [`X_ADDR`]: the calibration matrix X of Eq. (2): magic 0x5850
//!   ("PX"), 12 × f32, CRC-16 of the floats;
//! - at [`LIDAR_ADDR`]: the LiDAR bias table: magic 0x424C ("LB"), n (u8),
//!   16 readings (f32, m), 16 biases (f32, m), CRC-16 of n and the floats.
//!
//! Everything little-endian, as the AVR stores it. An erased byte is 0xFF
//! (a new board, and simavr's EEPROM at power-up).

use std::path::{Path, PathBuf};

/// EEPROM size of the ATmega2560.
pub const SIZE: usize = poda_sim::EEPROM_SIZE;
/// Address of the X record.
pub const X_ADDR: usize = 0x000;
/// Address of the LiDAR bias record.
pub const LIDAR_ADDR: usize = 0x040;
/// Points in the LiDAR bias table.
pub const LIDAR_POINTS: usize = 16;
const X_MAGIC: u16 = 0x5850;
const LIDAR_MAGIC: u16 = 0x424C;
const X_LEN: usize = 2 + 12 * 4 + 2;
const LIDAR_LEN: usize = 2 + 1 + 2 * LIDAR_POINTS * 4 + 2;

/// Why an EEPROM image file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum EepromError {
    #[error("EEPROM image {path}: cannot read it: {source}")]
    Unreadable { path: PathBuf, source: std::io::Error },
    #[error("EEPROM image {path}: {len} bytes; an ATmega2560's EEPROM image is exactly {SIZE} bytes")]
    WrongSize { path: PathBuf, len: usize },
    #[error("EEPROM image {path}: cannot write it: {source}")]
    Unwritable { path: PathBuf, source: std::io::Error },
}

/// Reads an image file; `Ok(None)` when it does not exist yet (a new
/// board: the file is written at the end of the run).
pub fn read_file(path: &Path) -> Result<Option<Vec<u8>>, EepromError> {
    match std::fs::read(path) {
        Ok(bytes) if bytes.len() == SIZE => Ok(Some(bytes)),
        Ok(bytes) => Err(EepromError::WrongSize { path: path.to_path_buf(), len: bytes.len() }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(EepromError::Unreadable { path: path.to_path_buf(), source }),
    }
}

/// Writes an image file (the whole EEPROM).
pub fn write_file(path: &Path, image: &[u8]) -> Result<(), EepromError> {
    std::fs::write(path, image).map_err(|source| EepromError::Unwritable { path: path.to_path_buf(), source })
}

/// An erased EEPROM (every byte 0xFF), as a new board has.
pub fn erased() -> Vec<u8> {
    vec![0xFF; SIZE]
}

/// The LiDAR bias table as the firmware stores it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LidarBias {
    /// Points in use (0..=16).
    pub n: u8,
    /// Readings, m, strictly increasing over the first n.
    pub at_m: [f32; LIDAR_POINTS],
    /// Bias at each reading (reading − true range), m.
    pub bias_m: [f32; LIDAR_POINTS],
}

impl LidarBias {
    /// From (reading, bias) pairs, m; at most 16 (more are an error of the caller: None).
    pub fn from_points(points: &[(f32, f32)]) -> Option<Self> {
        if points.len() > LIDAR_POINTS {
            return None;
        }
        let mut t = LidarBias { n: points.len() as u8, at_m: [0.0; LIDAR_POINTS], bias_m: [0.0; LIDAR_POINTS] };
        for (i, (a, b)) in points.iter().enumerate() {
            t.at_m[i] = *a;
            t.bias_m[i] = *b;
        }
        Some(t)
    }

    /// The (reading, bias) pairs in use.
    pub fn points(&self) -> Vec<(f32, f32)> {
        (0..usize::from(self.n).min(LIDAR_POINTS)).map(|i| (self.at_m[i], self.bias_m[i])).collect()
    }
}

/// What the firmware's records in an image hold (None: no valid record).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stored {
    pub x: Option<[f32; 12]>,
    pub lidar_bias: Option<LidarBias>,
}

fn crc(data: &[u8]) -> u16 {
    poda_proto::crc::crc16(data)
}

fn f32s(bytes: &[u8]) -> impl Iterator<Item = f32> + '_ {
    bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
}

/// Decodes the records of an image (checking magic and CRC as the firmware does at boot).
pub fn decode(image: &[u8]) -> Stored {
    let mut out = Stored::default();
    if let Some(r) = image.get(X_ADDR..X_ADDR + X_LEN) {
        let magic = u16::from_le_bytes([r[0], r[1]]);
        let body = &r[2..2 + 48];
        let saved = u16::from_le_bytes([r[50], r[51]]);
        if magic == X_MAGIC && crc(body) == saved {
            let mut x = [0.0f32; 12];
            for (d, v) in x.iter_mut().zip(f32s(body)) {
                *d = v;
            }
            out.x = Some(x);
        }
    }
    if let Some(r) = image.get(LIDAR_ADDR..LIDAR_ADDR + LIDAR_LEN) {
        let magic = u16::from_le_bytes([r[0], r[1]]);
        let body = &r[2..LIDAR_LEN - 2];
        let saved = u16::from_le_bytes([r[LIDAR_LEN - 2], r[LIDAR_LEN - 1]]);
        if magic == LIDAR_MAGIC && crc(body) == saved && usize::from(body[0]) <= LIDAR_POINTS {
            let mut t = LidarBias { n: body[0], at_m: [0.0; LIDAR_POINTS], bias_m: [0.0; LIDAR_POINTS] };
            let floats: Vec<f32> = f32s(&body[1..]).collect();
            t.at_m.copy_from_slice(&floats[..LIDAR_POINTS]);
            t.bias_m.copy_from_slice(&floats[LIDAR_POINTS..]);
            out.lidar_bias = Some(t);
        }
    }
    out
}

/// Writes the records of `stored` into `image` (a record that is None is left as it is).
pub fn encode_into(image: &mut [u8], stored: &Stored) {
    if let Some(x) = &stored.x {
        let mut r = Vec::with_capacity(X_LEN);
        r.extend_from_slice(&X_MAGIC.to_le_bytes());
        for v in x {
            r.extend_from_slice(&v.to_le_bytes());
        }
        let c = crc(&r[2..]);
        r.extend_from_slice(&c.to_le_bytes());
        image[X_ADDR..X_ADDR + X_LEN].copy_from_slice(&r);
    }
    if let Some(t) = &stored.lidar_bias {
        let mut r = Vec::with_capacity(LIDAR_LEN);
        r.extend_from_slice(&LIDAR_MAGIC.to_le_bytes());
        r.push(t.n);
        for v in t.at_m.iter().chain(&t.bias_m) {
            r.extend_from_slice(&v.to_le_bytes());
        }
        let c = crc(&r[2..]);
        r.extend_from_slice(&c.to_le_bytes());
        image[LIDAR_ADDR..LIDAR_ADDR + LIDAR_LEN].copy_from_slice(&r);
    }
}

/// A new board's EEPROM holding `stored`.
pub fn image(stored: &Stored) -> Vec<u8> {
    let mut e = erased();
    encode_into(&mut e, stored);
    e
}

/// Puts what an EEPROM image holds (X and the LiDAR bias table) into a
/// configuration the host sends, so a SetConfig does not uncalibrate the
/// board it goes to.
pub fn apply_stored(c: &mut poda_proto::Config, image: Option<&[u8]>) {
    let stored = image.map(decode).unwrap_or_default();
    if let Some(x) = stored.x {
        c.x = x;
    }
    if let Some(t) = stored.lidar_bias {
        c.lidar_bias_n = t.n;
        c.lidar_bias_at_m = t.at_m;
        c.lidar_bias_m = t.bias_m;
    }
}

/// A new board's EEPROM holding a vector's calibration (X and the LiDAR
/// table), as `hil calibrate` would have left it: what `hil run` boots a
/// vector's board with.
pub fn calibration_image(c: &poda_vectors::calibration::Calibration) -> Vec<u8> {
    let points: Vec<(f32, f32)> = c.lidar_bias.iter().map(|p| (p[0], p[1])).collect();
    image(&Stored { x: Some(c.x), lidar_bias: LidarBias::from_points(&points) })
}

/// The calibration an EEPROM image holds (None if it holds neither record;
/// a missing X is the default one), e.g. to record with a run.
pub fn calibration_of_image(image: &[u8], how: &str) -> Option<poda_vectors::calibration::Calibration> {
    let s = decode(image);
    if s.x.is_none() && s.lidar_bias.is_none() {
        return None;
    }
    Some(poda_vectors::calibration::Calibration {
        x: s.x.unwrap_or_else(poda_reference::calib::calib_default),
        lidar_bias: s.lidar_bias.map(|t| t.points().into_iter().map(|(a, b)| [a, b]).collect()).unwrap_or_default(),
        how: how.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_round_trip_and_damage_is_ignored() {
        let x = [1.5f32, -2.0, 3.25, 0.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, -11.0];
        let t = LidarBias::from_points(&[(0.3, 0.085), (1.2, 0.025), (1.8, 0.01)]).expect("3 points");
        let img = image(&Stored { x: Some(x), lidar_bias: Some(t) });
        assert_eq!(img.len(), SIZE);
        assert_eq!(decode(&img), Stored { x: Some(x), lidar_bias: Some(t) });
        assert_eq!(decode(&erased()), Stored::default());
        let mut bad = img.clone();
        bad[X_ADDR + 7] ^= 1;
        assert_eq!(decode(&bad).x, None);
        assert_eq!(decode(&bad).lidar_bias, Some(t));
        let mut bad = img;
        bad[LIDAR_ADDR + 20] ^= 0x40;
        assert_eq!(decode(&bad).lidar_bias, None);
        assert_eq!(decode(&bad).x, Some(x));
        assert!(LidarBias::from_points(&[(0.0, 0.0); 17]).is_none());
    }

    #[test]
    fn image_files_name_the_problem() {
        let dir = std::env::temp_dir().join(format!("poda-eeprom-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let missing = dir.join("new.eep");
        assert!(matches!(read_file(&missing), Ok(None)));
        let short = dir.join("short.eep");
        std::fs::write(&short, [0u8; 100]).expect("write");
        let e = read_file(&short).expect_err("wrong size").to_string();
        assert!(e.contains("short.eep") && e.contains("100 bytes") && e.contains("4096"), "{e}");
        let e = read_file(&dir).expect_err("a directory").to_string();
        assert!(e.contains("cannot read"), "{e}");
        write_file(&missing, &erased()).expect("write");
        assert_eq!(read_file(&missing).expect("read"), Some(erased()));
        std::fs::remove_dir_all(&dir).ok();
    }
}
