//! Mirrors `firmware/src/estimator/calib.c`: accelerometer calibration,
//! Section 2.3, Eqs. (1)–(3).

/// ADXL345 full resolution: 3.9 mg per count.
pub const ADXL_G_PER_COUNT: f32 = 3.9e-3;
const CAL6_MIN_DOMINANT: i16 = 200;
const CAL6_MAX_OTHER: i16 = 77;
pub const CAL6_POSITIONS: usize = 6;

/// `calib_default`: nominal scale, no misalignment, no offsets.
pub fn calib_default() -> [f32; 12] {
    let mut x = [0.0f32; 12];
    x[0] = ADXL_G_PER_COUNT;
    x[5] = ADXL_G_PER_COUNT;
    x[10] = ADXL_G_PER_COUNT;
    x
}

/// `calib_apply`, Eq. (2) in m/s²: a_c = (g X) [a_x a_y a_z 1]ᵀ, `xg` = g X
/// ([`EstConfig::derive`](crate::EstConfig::derive)).
pub fn calib_apply(xg: &[f32; 12], raw: [i16; 3], out: &mut [f32; 3]) {
    let (ax, ay, az) = (raw[0] as f32, raw[1] as f32, raw[2] as f32);
    for i in 0..3 {
        let row = &xg[4 * i..4 * i + 4];
        out[i] = row[0] * ax + row[1] * ay + row[2] * az + row[3];
    }
}

/// `calib6_t`: the six-position procedure's accumulators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Calib6 {
    pub sum: [[i32; 3]; CAL6_POSITIONS],
    pub count: [u16; CAL6_POSITIONS],
    pub n: u16,
    pub settle: u16,
    pub stable: u16,
    pub last_pos: u8,
    pub active: bool,
}

impl Calib6 {
    /// `calib6_start`.
    pub fn start(n: u16, settle: u16) -> Self {
        Self { n, settle, last_pos: 0xFF, active: true, ..Default::default() }
    }

    /// `calib6_add`: returns true when all six positions are complete.
    pub fn add(&mut self, raw: [i16; 3]) -> bool {
        let pos = classify(raw);
        if pos == 0xFF || pos != self.last_pos {
            self.last_pos = pos;
            self.stable = 0;
        } else if self.stable < self.settle {
            self.stable += 1;
        } else if self.count[pos as usize] < self.n {
            for (s, r) in self.sum[pos as usize].iter_mut().zip(raw) {
                *s = s.wrapping_add(r as i32);
            }
            self.count[pos as usize] += 1;
        }
        self.count.iter().all(|&c| c >= self.n)
    }

    /// `calib6_solve`, Eq. (3): X = A Uᵀ (U Uᵀ)⁻¹ by Gauss–Jordan with
    /// partial pivoting. None if singular.
    pub fn solve(&self) -> Option<[f32; 12]> {
        let mut u = [[0.0f32; 4]; CAL6_POSITIONS];
        for p in 0..CAL6_POSITIONS {
            let n = self.count[p] as f32;
            for j in 0..3 {
                u[p][j] = self.sum[p][j] as f32 / n;
            }
            u[p][3] = 1.0;
        }
        let mut m = [[0.0f32; 8]; 4];
        let mut b = [[0.0f32; 4]; 3];
        for j in 0..4 {
            for k in 0..4 {
                let mut s = 0.0f32;
                for up in &u {
                    s = s + up[j] * up[k];
                }
                m[j][k] = s;
                m[j][4 + k] = if j == k { 1.0 } else { 0.0 };
            }
        }
        for i in 0..3 {
            for k in 0..4 {
                b[i][k] = u[2 * i][k] - u[2 * i + 1][k];
            }
        }
        for col in 0..4 {
            let mut piv = col;
            let mut best = if m[col][col] < 0.0 { -m[col][col] } else { m[col][col] };
            for (r, row) in m.iter().enumerate().skip(col + 1) {
                let v = if row[col] < 0.0 { -row[col] } else { row[col] };
                if v > best {
                    best = v;
                    piv = r;
                }
            }
            if !(best > 1e-20f32) {
                return None;
            }
            if piv != col {
                m.swap(col, piv);
            }
            let d = m[col][col];
            for k in 0..8 {
                m[col][k] = m[col][k] / d;
            }
            for r in 0..4 {
                if r == col {
                    continue;
                }
                let f = m[r][col];
                for k in 0..8 {
                    m[r][k] = m[r][k] - f * m[col][k];
                }
            }
        }
        let mut x = [0.0f32; 12];
        for i in 0..3 {
            for k in 0..4 {
                let mut s = 0.0f32;
                for j in 0..4 {
                    s = s + b[i][j] * m[j][4 + k];
                }
                x[4 * i + k] = s;
            }
        }
        Some(x)
    }
}

/// `calib6_classify`: 2·axis + (1 if gravity is along −axis), or 0xFF.
pub fn classify(raw: [i16; 3]) -> u8 {
    for a in 0..3 {
        let (b, c) = (raw[(a + 1) % 3], raw[(a + 2) % 3]);
        if raw[a].wrapping_abs() >= CAL6_MIN_DOMINANT
            && b.wrapping_abs() <= CAL6_MAX_OTHER
            && c.wrapping_abs() <= CAL6_MAX_OTHER
        {
            return (2 * a + usize::from(raw[a] < 0)) as u8;
        }
    }
    0xFF
}
