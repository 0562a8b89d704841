//! Float conformance: checks that the firmware toolchain's f32 arithmetic
//! (avr-gcc + avr-libc on the ATmega2560) equals host Rust f32 bit for bit,
//! the assumption the bit-exact estimator reference rests on (shared/DESIGN.md §4).
//!
//! `firmware/conformance/floatconf.c` runs each operation of [`OPS`] on
//! pseudo-random operands and sends every result on USART0. This module
//! regenerates the same operands with the same xorshift32 generator (each
//! `gen_*` and [`case`] here mirrors its C twin of the same name, statement
//! for statement, including the order of the generator calls), computes the
//! same operations in Rust f32 (separate operations, never `mul_add`), and
//! compares the two bit for bit: [`run`] simulates the program and
//! [`check`] compares a captured stream, returning a [`Report`] that lists
//! every mismatch with its operands and both results.
//!
//! Cases whose Rust result is subnormal, infinite or NaN (DESIGN §4: those
//! may legitimately differ) are not compared but counted and listed as
//! skipped; the generators keep them out, so there should be none.
//!
//! The stream format is described at the top of the C file.

use poda_runner::checker::ulp_distance;
use poda_runner::{F_CPU, MCU};
use poda_sim::{Avr, SimError, Stop};
use std::fmt;
use std::path::Path;
use std::time::{Duration, Instant};

/// First bytes of the stream.
pub const MAGIC: [u8; 4] = *b"PFC1";
/// Last bytes of the stream.
pub const END: [u8; 4] = *b"END!";

/// The operations checked; the discriminant is the op id in the stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Op {
    /// The bits of a decimal literal as each compiler rounds it.
    Literal = 1,
    Add = 2,
    Sub = 3,
    Mul = 4,
    Div = 5,
    /// `a*b + c` as two operations (two roundings: no fusing on either side).
    MulAdd = 6,
    Sqrt = 7,
    I16ToF = 8,
    U16ToF = 9,
    I32ToF = 10,
    /// Truncation toward zero, operands in range.
    FToI32 = 11,
    /// Truncation toward zero, operands in range.
    FToI16 = 12,
    Lt = 13,
    Gt = 14,
    Neg = 15,
    Fabs = 16,
}

/// What a result is, for display and for deciding what to skip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResultKind {
    F32,
    I32,
    I16,
    Bool,
}

impl Op {
    pub fn id(self) -> u8 {
        self as u8
    }

    pub fn name(self) -> &'static str {
        match self {
            Op::Literal => "literal",
            Op::Add => "a+b",
            Op::Sub => "a-b",
            Op::Mul => "a*b",
            Op::Div => "a/b",
            Op::MulAdd => "a*b+c",
            Op::Sqrt => "sqrtf(a)",
            Op::I16ToF => "(float)int16",
            Op::U16ToF => "(float)uint16",
            Op::I32ToF => "(float)int32",
            Op::FToI32 => "(int32)float",
            Op::FToI16 => "(int16)float",
            Op::Lt => "a<b",
            Op::Gt => "a>b",
            Op::Neg => "-a",
            Op::Fabs => "fabsf(a)",
        }
    }

    pub fn result_kind(self) -> ResultKind {
        match self {
            Op::FToI32 => ResultKind::I32,
            Op::FToI16 => ResultKind::I16,
            Op::Lt | Op::Gt => ResultKind::Bool,
            _ => ResultKind::F32,
        }
    }

    /// Result bytes per case in the stream.
    pub fn width(self) -> usize {
        match self.result_kind() {
            ResultKind::F32 | ResultKind::I32 => 4,
            ResultKind::I16 => 2,
            ResultKind::Bool => 1,
        }
    }
}

/// The ops the program sends, in stream order, with their case counts
/// (the C file's `OPS` table; the header must match it exactly).
pub const OPS: [(Op, u16); 16] = [
    (Op::Literal, LITERALS.len() as u16),
    (Op::Add, 8192),
    (Op::Sub, 8192),
    (Op::Mul, 8192),
    (Op::Div, 8192),
    (Op::MulAdd, 8192),
    (Op::Sqrt, 8192),
    (Op::I16ToF, 4096),
    (Op::U16ToF, 4096),
    (Op::I32ToF, 4096),
    (Op::FToI32, 4096),
    (Op::FToI16, 4096),
    (Op::Lt, 4096),
    (Op::Gt, 4096),
    (Op::Neg, 4096),
    (Op::Fabs, 4096),
];

/// Estimator-style constants, written as the same decimal literals as in C.
/// Some deliberately carry more digits than an f32 holds: the literal op
/// checks that avr-gcc and rustc round decimal text to the same f32.
#[allow(clippy::excessive_precision, clippy::approx_constant)]
pub const LITERALS: [f32; 16] = [
    0.1,
    0.01,
    0.001,
    9.8066,
    9.80665,
    0.5,
    1.0,
    2.0,
    0.8,
    0.0039,
    0.02,
    1e-4,
    1e-6,
    3.14159265,
    0.0174532925,
    0.069565217,
];
/// Their source text, for reports.
pub const LITERAL_TEXT: [&str; 16] = [
    "0.1",
    "0.01",
    "0.001",
    "9.8066",
    "9.80665",
    "0.5",
    "1.0",
    "2.0",
    "0.8",
    "0.0039",
    "0.02",
    "1e-4",
    "1e-6",
    "3.14159265",
    "0.0174532925",
    "0.069565217",
];

// ---- the generator (mirrors floatconf.c) ----

/// xorshift32 (Marsaglia 13/17/5), seeded per op as in `rng_seed`.
#[derive(Debug, Clone)]
pub struct Rng(u32);

impl Rng {
    pub fn seeded(seed: u32, op_id: u8) -> Self {
        let s = seed ^ u32::from(op_id).wrapping_mul(0x9E37_79B9);
        Rng(if s == 0 { 1 } else { s })
    }

    pub fn rnd(&mut self) -> u32 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.0 = x;
        x
    }
}

fn sel(r: u32) -> u8 {
    (r >> 24) as u8
}

fn pick(s: u8, lo: u8, span: u16) -> u8 {
    (u16::from(lo) + ((u16::from(s) * span) >> 8)) as u8
}

fn make(r: u32, exponent: u8) -> f32 {
    f32::from_bits(((r & 0x0080_0000) << 8) | (u32::from(exponent) << 23) | (r & 0x007F_FFFF))
}

fn gen_wide(r: u32) -> f32 {
    make(r, pick(sel(r), 87, 81))
}

fn gen_typical(r: u32) -> f32 {
    let s = sel(r);
    if s & 7 == 0 {
        let c = LITERALS[((r >> 27) & 15) as usize];
        return if r & 0x0080_0000 != 0 { -c } else { c };
    }
    make(r, (117 + ((u16::from(s >> 3) * 24) >> 5)) as u8)
}

fn gen_near(a: f32, r: u32) -> f32 {
    let ea = (a.to_bits() >> 23) as u8;
    make(r, (i32::from(ea) + i32::from(pick(sel(r), 0, 53)) - 26) as u8)
}

fn gen_i32_range(r: u32) -> f32 {
    make(r, pick(sel(r), 123, 35))
}

fn gen_i16_range(r: u32) -> f32 {
    make(r, pick(sel(r), 123, 19))
}

// ---- the cases (mirrors case_result in floatconf.c) ----

/// One operand of a case, for reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Operand {
    F32(f32),
    Int(i32),
    /// An index into [`LITERALS`].
    Literal(usize),
}

impl fmt::Display for Operand {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Operand::F32(v) => write!(f, "{:#010x} ({v:e})", v.to_bits()),
            Operand::Int(v) => write!(f, "{v} ({:#010x})", v as u32),
            Operand::Literal(i) => write!(f, "{}f", LITERAL_TEXT[i]),
        }
    }
}

/// A case: its operands and the Rust result's bits (zero-extended to u32
/// for the narrow results).
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub operands: Vec<Operand>,
    pub result: u32,
}

fn f32_case(operands: &[f32], result: f32) -> Case {
    Case { operands: operands.iter().map(|&v| Operand::F32(v)).collect(), result: result.to_bits() }
}

/// The operands of a two-operand case (add, subtract, compare) by
/// k = i & 3, as `gen_pair` in floatconf.c draws them.
fn gen_pair(k: u16, same: bool, rng: &mut Rng) -> (f32, f32) {
    let (a, b);
    if k == 0 {
        a = gen_wide(rng.rnd());
        b = gen_wide(rng.rnd());
    } else if k == 1 {
        a = gen_typical(rng.rnd());
        b = gen_typical(rng.rnd());
    } else if k == 2 {
        a = gen_wide(rng.rnd());
        b = if same { a } else { gen_near(a, rng.rnd()) };
    } else {
        a = gen_typical(rng.rnd());
        b = gen_near(a, rng.rnd());
    }
    (a, b)
}

/// Case `i` of `op`, drawing its operands from `rng` exactly as the C
/// program does.
pub fn case(op: Op, i: u16, rng: &mut Rng) -> Case {
    let k = i & 3;
    match op {
        Op::Literal => Case { operands: vec![Operand::Literal(i as usize)], result: LITERALS[i as usize].to_bits() },
        Op::Add | Op::Sub => {
            let (a, mut b) = gen_pair(k, false, rng);
            if k == 3 && i & 15 == 15 {
                b = if op == Op::Add { -a } else { a };
            }
            f32_case(&[a, b], if op == Op::Add { a + b } else { a - b })
        }
        Op::Mul | Op::Div => {
            let a = if k == 0 || k == 3 { gen_wide(rng.rnd()) } else { gen_typical(rng.rnd()) };
            let b = if k == 0 || k == 2 { gen_wide(rng.rnd()) } else { gen_typical(rng.rnd()) };
            f32_case(&[a, b], if op == Op::Mul { a * b } else { a / b })
        }
        Op::MulAdd => {
            let a = if k == 0 { gen_wide(rng.rnd()) } else { gen_typical(rng.rnd()) };
            let b = if k == 0 { gen_wide(rng.rnd()) } else { gen_typical(rng.rnd()) };
            let p = a * b;
            let c = if k == 1 {
                gen_typical(rng.rnd())
            } else if k == 3 {
                -p
            } else {
                gen_near(p, rng.rnd())
            };
            // Two roundings, as avr-gcc computes it: never f32::mul_add.
            let product = a * b;
            f32_case(&[a, b, c], product + c)
        }
        Op::Sqrt => {
            let a = if k == 0 || k == 3 {
                gen_wide(rng.rnd()).abs()
            } else if k == 1 {
                gen_typical(rng.rnd()).abs()
            } else {
                let b = gen_typical(rng.rnd());
                b * b
            };
            f32_case(&[a], a.sqrt())
        }
        Op::I16ToF => {
            let v = rng.rnd() as u16 as i16;
            Case { operands: vec![Operand::Int(i32::from(v))], result: f32::from(v).to_bits() }
        }
        Op::U16ToF => {
            let v = rng.rnd() as u16;
            Case { operands: vec![Operand::Int(i32::from(v))], result: f32::from(v).to_bits() }
        }
        Op::I32ToF => {
            let r = rng.rnd();
            let v = (r as i32) >> (r & 31);
            Case { operands: vec![Operand::Int(v)], result: (v as f32).to_bits() }
        }
        Op::FToI32 => {
            let a = if k & 1 != 0 { gen_typical(rng.rnd()) } else { gen_i32_range(rng.rnd()) };
            Case { operands: vec![Operand::F32(a)], result: (a as i32) as u32 }
        }
        Op::FToI16 => {
            let a = if k & 1 != 0 { gen_typical(rng.rnd()) } else { gen_i16_range(rng.rnd()) };
            Case { operands: vec![Operand::F32(a)], result: u32::from((a as i16) as u16) }
        }
        Op::Lt | Op::Gt => {
            let (a, b) = gen_pair(k, true, rng);
            let r = if op == Op::Lt { a < b } else { a > b };
            Case { operands: vec![Operand::F32(a), Operand::F32(b)], result: u32::from(r) }
        }
        Op::Neg => {
            let a = if k & 1 != 0 { gen_typical(rng.rnd()) } else { gen_wide(rng.rnd()) };
            f32_case(&[a], -a)
        }
        Op::Fabs => {
            let a = if k & 1 != 0 { gen_typical(rng.rnd()) } else { gen_wide(rng.rnd()) };
            f32_case(&[a], a.abs())
        }
    }
}

/// Whether a Rust result is outside what the comparison covers (subnormal,
/// infinite or NaN float results).
fn out_of_scope(op: Op, result: u32) -> bool {
    let v = f32::from_bits(result);
    op.result_kind() == ResultKind::F32 && (v.is_subnormal() || !v.is_finite())
}

// ---- the stream ----

/// Header bytes for the op table `ops`.
fn header_len(ops: usize) -> usize {
    4 + 4 + 1 + 4 * ops
}

fn payload_len(ops: &[(Op, u16)]) -> usize {
    ops.iter().map(|&(op, n)| op.width() * usize::from(n)).sum()
}

/// Total stream length for [`OPS`].
pub fn stream_len() -> usize {
    header_len(OPS.len()) + payload_len(&OPS) + 8
}

/// The wrapping Fletcher sums (s1, s2) the program sends in its trailer.
pub fn fletcher(bytes: &[u8]) -> (u16, u16) {
    bytes.iter().fold((0u16, 0u16), |(s1, s2), &b| {
        let s1 = s1.wrapping_add(u16::from(b));
        (s1, s2.wrapping_add(s1))
    })
}

/// Rewrites the trailer of `stream` to match its contents.
pub fn seal(stream: &mut [u8]) {
    let body = stream.len() - 8;
    let (s1, s2) = fletcher(&stream[..body]);
    stream[body..body + 2].copy_from_slice(&s1.to_le_bytes());
    stream[body + 2..body + 4].copy_from_slice(&s2.to_le_bytes());
    stream[body + 4..].copy_from_slice(&END);
}

/// The stream a conforming program with this seed sends: the Rust results
/// in the program's format.
pub fn expected_stream(seed: u32) -> Vec<u8> {
    let mut out = Vec::with_capacity(stream_len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&seed.to_le_bytes());
    out.push(OPS.len() as u8);
    for &(op, n) in &OPS {
        out.extend_from_slice(&[op.id(), op.width() as u8]);
        out.extend_from_slice(&n.to_le_bytes());
    }
    for &(op, n) in &OPS {
        let mut rng = Rng::seeded(seed, op.id());
        for i in 0..n {
            out.extend_from_slice(&case(op, i, &mut rng).result.to_le_bytes()[..op.width()]);
        }
    }
    out.extend_from_slice(&[0; 8]);
    seal(&mut out);
    out
}

/// Offset in the stream of the result of case `i` of the `index`-th op.
pub fn result_offset(index: usize, i: u16) -> usize {
    header_len(OPS.len()) + payload_len(&OPS[..index]) + OPS[index].0.width() * usize::from(i)
}

/// Why a stream could not be compared at all.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProtocolError {
    #[error("the stream does not start with \"PFC1\" (first bytes {0:02x?})")]
    BadMagic(Vec<u8>),
    #[error("the stream is {got} bytes, {expected} expected")]
    Length { expected: usize, got: usize },
    #[error("the program's op table differs from the host's at entry {index}: program (id, width, count) {program:?}, host {host:?}")]
    OpTable { index: usize, program: Option<(u8, u8, u16)>, host: Option<(u8, u8, u16)> },
    #[error("checksum mismatch: trailer says {sent:04x?}, the bytes sum to {computed:04x?}")]
    Checksum { sent: (u16, u16), computed: (u16, u16) },
    #[error("the stream does not end with \"END!\" (last bytes {0:02x?})")]
    BadEnd(Vec<u8>),
}

/// A case whose AVR result differs from the Rust result.
#[derive(Debug, Clone, PartialEq)]
pub struct Mismatch {
    pub op: Op,
    pub case: u16,
    pub operands: Vec<Operand>,
    pub avr: u32,
    pub rust: u32,
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} case {}:", self.op.name(), self.case)?;
        for (name, v) in ["a", "b", "c"].iter().zip(&self.operands) {
            write!(f, " {name}={v}")?;
        }
        write!(f, " -> avr {} rust {}", show(self.op, self.avr), show(self.op, self.rust))?;
        if self.op.result_kind() == ResultKind::F32 {
            write!(f, " ({:+} ulp)", ulp_diff(self.avr, self.rust))?;
        }
        Ok(())
    }
}

/// A case not compared because the Rust result is subnormal, inf or NaN.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    pub op: Op,
    pub case: u16,
    pub operands: Vec<Operand>,
    pub avr: u32,
    pub rust: u32,
}

fn show(op: Op, bits: u32) -> String {
    match op.result_kind() {
        ResultKind::F32 => format!("{bits:#010x} ({:e})", f32::from_bits(bits)),
        ResultKind::I32 => format!("{} ({bits:#010x})", bits as i32),
        ResultKind::I16 => format!("{} ({bits:#06x})", bits as u16 as i16),
        ResultKind::Bool => format!("{bits}"),
    }
}

/// Signed distance in ulps from the Rust result to the AVR result (the
/// checker's [`ulp_distance`], negative when the AVR's is the smaller).
pub fn ulp_diff(avr: u32, rust: u32) -> i64 {
    let (a, r) = (f32::from_bits(avr), f32::from_bits(rust));
    let d = i64::try_from(ulp_distance(a, r)).unwrap_or(i64::MAX);
    if a < r {
        -d
    } else {
        d
    }
}

/// Per-op counts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OpStats {
    pub op: Op,
    pub cases: u32,
    pub compared: u32,
    pub skipped: u32,
    pub mismatches: u32,
    /// Simulated cycles the op's block took (generator, op and UART wait),
    /// when the stream came from a simulation.
    pub cycles: Option<u64>,
}

/// The outcome of a comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub seed: u32,
    pub ops: Vec<OpStats>,
    /// Every mismatch, in stream order.
    pub mismatches: Vec<Mismatch>,
    /// Every skipped case, in stream order.
    pub skipped: Vec<Skipped>,
}

impl Report {
    pub fn cases(&self) -> u32 {
        self.ops.iter().map(|s| s.cases).sum()
    }

    /// The first `n` mismatches, one a line.
    pub fn listing(&self, n: usize) -> String {
        let mut s = String::new();
        for m in self.mismatches.iter().take(n) {
            s.push_str(&format!("  {m}\n"));
        }
        if self.mismatches.len() > n {
            s.push_str(&format!("  ... and {} more\n", self.mismatches.len() - n));
        }
        s
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "float conformance, seed {:#010x}: {} cases, {} mismatches",
            self.seed,
            self.cases(),
            self.mismatches.len()
        )?;
        writeln!(
            f,
            "  {:<14} {:>6} {:>8} {:>7} {:>10} {:>12}",
            "op", "cases", "compared", "skipped", "mismatches", "cycles/case"
        )?;
        for s in &self.ops {
            let per_case = match s.cycles {
                Some(c) if s.cases > 0 => format!("{:.0}", c as f64 / f64::from(s.cases)),
                _ => "-".to_string(),
            };
            writeln!(
                f,
                "  {:<14} {:>6} {:>8} {:>7} {:>10} {:>12}",
                s.op.name(),
                s.cases,
                s.compared,
                s.skipped,
                s.mismatches,
                per_case
            )?;
        }
        if !self.mismatches.is_empty() {
            writeln!(f, "mismatches:")?;
            f.write_str(&self.listing(20))?;
        }
        for s in self.skipped.iter().take(20) {
            writeln!(
                f,
                "  skipped {} case {}: rust {}, avr {}",
                s.op.name(),
                s.case,
                show(s.op, s.rust),
                show(s.op, s.avr)
            )?;
        }
        Ok(())
    }
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

/// Compares a stream from the program with the Rust results.
pub fn check(stream: &[u8]) -> Result<Report, ProtocolError> {
    let head = header_len(OPS.len());
    if stream.len() < 9 || stream[..4] != MAGIC {
        return Err(ProtocolError::BadMagic(stream[..stream.len().min(8)].to_vec()));
    }
    let seed = u32::from_le_bytes([stream[4], stream[5], stream[6], stream[7]]);
    let n = usize::from(stream[8]);
    for index in 0..n.max(OPS.len()) {
        let at = 9 + 4 * index;
        let program =
            (index < n && at + 4 <= stream.len()).then(|| (stream[at], stream[at + 1], u16_at(stream, at + 2)));
        let host = OPS.get(index).map(|&(op, count)| (op.id(), op.width() as u8, count));
        if program.is_none() && index < n {
            return Err(ProtocolError::Length { expected: stream_len(), got: stream.len() });
        }
        if program != host {
            return Err(ProtocolError::OpTable { index, program, host });
        }
    }
    if stream.len() != stream_len() {
        return Err(ProtocolError::Length { expected: stream_len(), got: stream.len() });
    }
    let body = stream.len() - 8;
    let computed = fletcher(&stream[..body]);
    let sent = (u16_at(stream, body), u16_at(stream, body + 2));
    if sent != computed {
        return Err(ProtocolError::Checksum { sent, computed });
    }
    if stream[body + 4..] != END {
        return Err(ProtocolError::BadEnd(stream[body + 4..].to_vec()));
    }

    let mut report = Report { seed, ops: Vec::new(), mismatches: Vec::new(), skipped: Vec::new() };
    let mut at = head;
    for &(op, count) in &OPS {
        let w = op.width();
        let mut stats = OpStats { op, cases: 0, compared: 0, skipped: 0, mismatches: 0, cycles: None };
        let mut rng = Rng::seeded(seed, op.id());
        for i in 0..count {
            let c = case(op, i, &mut rng);
            let mut word = [0u8; 4];
            word[..w].copy_from_slice(&stream[at..at + w]);
            at += w;
            let avr = u32::from_le_bytes(word);
            stats.cases += 1;
            if out_of_scope(op, c.result) {
                stats.skipped += 1;
                report.skipped.push(Skipped { op, case: i, operands: c.operands, avr, rust: c.result });
            } else {
                stats.compared += 1;
                if avr != c.result {
                    stats.mismatches += 1;
                    report.mismatches.push(Mismatch { op, case: i, operands: c.operands, avr, rust: c.result });
                }
            }
        }
        report.ops.push(stats);
    }
    Ok(report)
}

// ---- the simulation ----

/// Why a conformance run did not produce a report.
#[derive(Debug, thiserror::Error)]
pub enum ConformanceError {
    #[error("simulating the conformance program ({received} of {expected} bytes received): {error}")]
    Sim { error: SimError, received: usize, expected: usize },
    #[error("the conformance program sent more than the {expected} bytes of its stream")]
    ExtraBytes { expected: usize },
    #[error("the conformance program did not halt after its trailer (PC {pc:#07x})")]
    NoHalt { pc: u32 },
    #[error("the conformance stream is malformed: {0}")]
    Protocol(#[from] ProtocolError),
}

/// What the simulated program sent.
#[derive(Debug, Clone)]
pub struct Capture {
    pub bytes: Vec<u8>,
    /// Cycles from reset to the last byte.
    pub cycles: u64,
    /// Cycles each op's block took, in [`OPS`] order.
    pub op_cycles: Vec<u64>,
    pub wall: Duration,
}

/// Virtual time allowed for the whole stream (it takes about 9 s of virtual
/// time, about 150 M cycles: the 32-bit shifts of the generator cost more
/// than most of the operations under test).
pub const BUDGET_NS: u64 = 30_000_000_000;

/// Runs the conformance program in `elf` under simavr until its whole
/// stream has arrived, then checks that it halts without sending more.
pub fn capture(elf: &Path) -> Result<Capture, ConformanceError> {
    let expected = stream_len();
    let sim_err = |error, received| ConformanceError::Sim { error, received, expected };
    let start = Instant::now();
    let mut avr = Avr::load(MCU, F_CPU, elf).map_err(|e| sim_err(e, 0))?;

    // Where each op's block ends, and the cycle at which it did.
    let mut ends = Vec::with_capacity(OPS.len() + 1);
    let mut end = header_len(OPS.len());
    ends.push(end);
    for &(op, n) in &OPS {
        end += op.width() * usize::from(n);
        ends.push(end);
    }
    let mut at_end = Vec::with_capacity(ends.len());
    let result = avr.run_until(BUDGET_NS, "the conformance stream", |avr| {
        let len = avr.uart_output().len();
        while at_end.len() < ends.len() && len >= ends[at_end.len()] {
            at_end.push(avr.cycle());
        }
        len >= expected
    });
    if let Err(e) = result {
        return Err(sim_err(e, avr.uart_output().len()));
    }
    let cycles = avr.cycle();
    // The program ends with cli; sleep, which simavr reports as a halt.
    match avr.run_for(100_000, |_| true) {
        Err(SimError::Halted { .. }) => {}
        Ok(Stop::Condition) => return Err(ConformanceError::ExtraBytes { expected }),
        Ok(Stop::Deadline) => return Err(ConformanceError::NoHalt { pc: avr.pc() }),
        Err(e) => return Err(sim_err(e, avr.uart_output().len())),
    }
    let op_cycles = at_end.windows(2).map(|w| w[1] - w[0]).collect();
    Ok(Capture { bytes: avr.take_uart_output(), cycles, op_cycles, wall: start.elapsed() })
}

/// Simulates the program in `elf` and compares its results with Rust's.
pub fn run(elf: &Path) -> Result<(Capture, Report), ConformanceError> {
    let cap = capture(elf)?;
    let mut report = check(&cap.bytes)?;
    for (stats, &c) in report.ops.iter_mut().zip(&cap.op_cycles) {
        stats.cycles = Some(c);
    }
    Ok((cap, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SEED: u32 = 0x5EED_F10A;

    #[test]
    fn xorshift32_matches_the_reference_sequence() {
        let mut r = Rng(1);
        assert_eq!([r.rnd(), r.rnd(), r.rnd()], [270_369, 67_634_689, 2_647_435_461]);
        assert_eq!(Rng::seeded(0, 0).0, 1, "a zero state is replaced by 1");
    }

    #[test]
    fn generators_stay_in_their_ranges() {
        let mut rng = Rng(12345);
        for _ in 0..100_000 {
            let r = rng.rnd();
            let e = |v: f32| (v.to_bits() >> 23) & 0xFF;
            assert!((87..=167).contains(&e(gen_wide(r))));
            let t = gen_typical(r).abs();
            assert!(LITERALS.contains(&t) || (2f32.powi(-10)..2f32.powi(14)).contains(&t), "{t}");
            assert!(gen_i32_range(r).abs() < 2_147_483_648.0);
            assert!(gen_i16_range(r).abs() < 32_768.0);
            let n = gen_near(gen_wide(r), rng.rnd());
            assert!(n.is_normal());
        }
    }

    #[test]
    fn the_expected_stream_checks_clean() {
        let stream = expected_stream(SEED);
        assert_eq!(stream.len(), stream_len());
        let report = check(&stream).unwrap();
        assert_eq!(report.mismatches, vec![]);
        assert_eq!(report.seed, SEED);
        assert_eq!(report.cases(), OPS.iter().map(|&(_, n)| u32::from(n)).sum::<u32>());
        // The generators keep every result in scope.
        assert_eq!(report.skipped, vec![]);
    }

    #[test]
    fn a_result_one_ulp_off_is_reported() {
        let mut stream = expected_stream(SEED);
        let index = OPS.iter().position(|&(op, _)| op == Op::Mul).unwrap();
        let at = result_offset(index, 7);
        let rust = u32::from_le_bytes(stream[at..at + 4].try_into().unwrap());
        stream[at..at + 4].copy_from_slice(&(rust + 1).to_le_bytes());
        seal(&mut stream);

        let report = check(&stream).unwrap();
        assert_eq!(report.mismatches.len(), 1, "{report}");
        let m = &report.mismatches[0];
        assert_eq!((m.op, m.case, m.avr, m.rust), (Op::Mul, 7, rust + 1, rust));
        assert_eq!(m.operands.len(), 2);
        assert_eq!(ulp_diff(m.avr, m.rust), if rust & 0x8000_0000 != 0 { -1 } else { 1 });
        let stats = report.ops.iter().find(|s| s.op == Op::Mul).unwrap();
        assert_eq!(stats.mismatches, 1);
        let text = m.to_string();
        assert!(text.starts_with("a*b case 7: a=0x"), "{text}");
    }

    #[test]
    fn a_comparison_flipped_is_reported() {
        let mut stream = expected_stream(SEED);
        let index = OPS.iter().position(|&(op, _)| op == Op::Lt).unwrap();
        let at = result_offset(index, 2);
        stream[at] ^= 1;
        seal(&mut stream);
        let report = check(&stream).unwrap();
        assert_eq!(report.mismatches.len(), 1);
        assert_eq!((report.mismatches[0].op, report.mismatches[0].case), (Op::Lt, 2));
    }

    #[test]
    fn damaged_streams_are_protocol_errors() {
        let good = expected_stream(SEED);
        let mut flipped = good.clone();
        flipped[result_offset(3, 0)] ^= 0x40;
        assert!(matches!(check(&flipped), Err(ProtocolError::Checksum { .. })));
        assert!(matches!(check(&good[..good.len() - 1]), Err(ProtocolError::Length { .. })));
        assert!(matches!(check(b"hello"), Err(ProtocolError::BadMagic(_))));
        let mut table = good.clone();
        table[9 + 4 * 2 + 2] ^= 1; // a count
        assert!(matches!(check(&table), Err(ProtocolError::OpTable { index: 2, .. })));
    }

    #[test]
    fn zero_and_nonnormal_results_are_classified() {
        assert!(!out_of_scope(Op::Add, 0));
        assert!(out_of_scope(Op::Div, 1)); // subnormal
        assert!(out_of_scope(Op::Mul, f32::INFINITY.to_bits()));
        assert!(out_of_scope(Op::Sqrt, f32::NAN.to_bits()));
        assert!(!out_of_scope(Op::FToI32, 1));
    }
}
