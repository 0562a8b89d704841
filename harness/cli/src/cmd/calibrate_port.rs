//! `hil calibrate accel|lidar --port DEVICE`: the bench procedures on a
//! real board (or a virtual one, `hil sim --pty`) over its serial line.
//! The board's firmware stores the result in its own EEPROM.

use super::calibrate::{print_lidar, print_x, residuals_mg, table_of, with_table, Board, StationEntry, POSITION_NAMES};
use anyhow::{bail, Context, Result};
use poda_proto::{dev, CalResult, Config, Decoder, Event, Frame, Hello, StartCalibration, Tick};
use poda_reference::calib::Calib6;
use poda_vectors::calibration as cal;
use serialport::SerialPort;
use std::io::{BufRead, Write};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// A board on a serial line: frames in, commands out.
struct Link {
    port: Box<dyn SerialPort>,
    name: String,
    decoder: Decoder,
    bytes: u64,
}

impl Link {
    fn open(name: &str, baud: u32) -> Result<Self> {
        let port = serialport::new(name, baud)
            .timeout(Duration::from_millis(50))
            .open()
            .with_context(|| format!("opening serial port {name} at {baud} baud"))?;
        Ok(Self { port, name: name.into(), decoder: Decoder::new(), bytes: 0 })
    }

    /// The next frame, or None when `deadline` passes first.
    fn next(&mut self, deadline: Instant) -> Result<Option<Frame>> {
        let mut buf = [0u8; 512];
        loop {
            while let Some(e) = self.decoder.next_event() {
                match e {
                    Event::Frame(f) => return Ok(Some(f)),
                    Event::Corrupt { error: e @ poda_proto::FrameError::Version { .. }, .. } => {
                        bail!("{}: {e}", self.name)
                    }
                    Event::Corrupt { .. } => {}
                }
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            match self.port.read(&mut buf) {
                Ok(0) => bail!("{}: the port closed", self.name),
                Ok(n) => {
                    self.bytes += n as u64;
                    self.decoder.push(&buf[..n]);
                }
                Err(e) if matches!(e.kind(), std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock) => {}
                Err(e) => return Err(e).with_context(|| format!("reading {}", self.name)),
            }
        }
    }

    fn send(&mut self, f: &Frame) -> Result<()> {
        self.port
            .write_all(&f.to_wire())
            .and_then(|_| self.port.flush())
            .with_context(|| format!("writing {}", self.name))
    }

    /// Waits for the board's hello (sending a reset if none comes within
    /// 1.5 s) and the configuration frame after it.
    fn hello(&mut self) -> Result<(Hello, Config)> {
        let start = Instant::now();
        let mut reset_sent = false;
        let mut hello = None;
        loop {
            let limit =
                if reset_sent { start + Duration::from_secs(6) } else { start + poda_runner::live::RESET_AFTER };
            match self.next(limit)? {
                Some(Frame::Hello(h)) => hello = Some(h),
                Some(Frame::Config(c)) if hello.is_some() => return Ok((hello.unwrap_or_else(|| unreachable!()), c)),
                Some(_) => {}
                None if !reset_sent => {
                    self.send(&Frame::Reset(poda_proto::Reset { magic: poda_proto::RESET_MAGIC }))?;
                    reset_sent = true;
                }
                None => bail!(
                    "{}: no hello from the board in {:.1} s ({} bytes received; is it flashed with the PODA firmware, and the baud rate right?)",
                    self.name,
                    start.elapsed().as_secs_f64(),
                    self.bytes
                ),
            }
        }
    }

    /// Empties what arrived so far (readings from before the user was ready).
    fn drain(&mut self) {
        let _ = self.port.clear(serialport::ClearBuffer::Input);
        self.decoder = Decoder::new();
    }
}

fn check_version(h: &Hello, name: &str) -> Result<()> {
    if h.proto_version != poda_proto::PROTO_VERSION {
        bail!(
            "{name}: the board speaks protocol {}, this hil {}: flash it (hil flash)",
            h.proto_version,
            poda_proto::PROTO_VERSION
        );
    }
    Ok(())
}

pub fn accel(port: &str, board: &Board, n: u16, settle: u16) -> Result<ExitCode> {
    let mut link = Link::open(port, board.baud())?;
    let (hello, _) = link.hello()?;
    check_version(&hello, port)?;
    link.send(&Frame::StartCalibration(StartCalibration { n, settle }))?;
    let hold_s = f64::from(n + settle + 5) / f64::from(hello.tick_hz.max(1));
    eprintln!(
        "six-position calibration started: hold the board still with each axis up, then down (+x, -x, +y, -y, +z, -z, any order), {hold_s:.0} s or more each"
    );
    // Progress from the reference's calib6 on the same raw counts.
    let mut progress = Calib6::start(n, settle);
    let mut shown = [0u16; 6];
    let deadline = Instant::now() + Duration::from_secs(900);
    let r: CalResult = loop {
        match link.next(deadline)? {
            Some(Frame::CalResult(r)) => break r,
            Some(Frame::Tick(t)) => {
                if t.health & dev::ACCEL != 0 && t.est_flags & poda_proto::est::CALIBRATING != 0 {
                    progress.add(t.accel);
                }
                if progress.count != shown {
                    shown = progress.count;
                    let parts: Vec<String> =
                        POSITION_NAMES.iter().zip(shown).map(|(p, c)| format!("{p} {c}/{n}")).collect();
                    eprint!("\r  {}   ", parts.join("  "));
                }
            }
            Some(Frame::Hello(_)) => bail!("{port}: the board reset during the calibration"),
            Some(_) => {}
            None => bail!("{port}: no calibration result within 15 minutes (positions so far: {shown:?} of {n})"),
        }
    };
    eprintln!();
    if r.ok != 1 {
        bail!("{port}: the board found Eq. (3) singular (the six positions were not distinct)");
    }
    let res = residuals_mg(&r);
    if board.json() {
        let v =
            serde_json::json!({ "x": r.x, "n": r.n, "positions": POSITION_NAMES, "residual_mg": res, "port": port });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("six-position calibration on the board at {port}");
        print_x(&r.x);
        println!("  |X u| - 1 g at each position (mg):");
        for (name, e) in POSITION_NAMES.iter().zip(res) {
            println!("    {name} up: {e:+.2}");
        }
        println!("  the board uses X and stored it in its EEPROM");
    }
    Ok(ExitCode::SUCCESS)
}

pub fn lidar(port: &str, board: &Board, stations: &[StationEntry], dwell_s: f64) -> Result<ExitCode> {
    if !(dwell_s > 0.0 && dwell_s.is_finite()) {
        bail!("--dwell must be a positive number of seconds, got {dwell_s}");
    }
    let mut link = Link::open(port, board.baud())?;
    let (hello, config) = link.hello()?;
    check_version(&hello, port)?;
    let stdin = std::io::stdin();
    let mut rows = Vec::new();
    for (k, s) in stations.iter().enumerate() {
        let d = s.distance();
        eprint!(
            "station {}/{}: put the LiDAR {:.1} cm from the floor (by tape), keep it still, press Enter ",
            k + 1,
            stations.len(),
            d * 100.0
        );
        std::io::stderr().flush().ok();
        let mut line = String::new();
        if stdin.lock().read_line(&mut line).context("reading the terminal")? == 0 {
            bail!("stdin closed before station {}", k + 1);
        }
        link.drain();
        let start = Instant::now();
        let (settle, end) = (
            start + Duration::from_secs_f64(cal::STATION_SETTLE_S),
            start + Duration::from_secs_f64(cal::STATION_SETTLE_S + dwell_s),
        );
        let mut v = Vec::new();
        while let Some(f) = link.next(end)? {
            if let Frame::Tick(t) = f {
                if Instant::now() >= settle && reading(&t).is_some() {
                    v.push(f64::from(t.lidar_cm) / 100.0);
                }
            } else if let Frame::Hello(_) = f {
                bail!("{port}: the board reset during station {}", k + 1);
            }
        }
        if v.len() < 5 {
            bail!("{port}: station {}: {} valid LiDAR readings in {dwell_s} s, 5 or more needed", k + 1, v.len());
        }
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        eprintln!("  mean reading {:.2} cm over {} readings", mean * 100.0, v.len());
        rows.push((d, mean, v.len()));
    }
    let pairs: Vec<(f64, f64)> = rows.iter().map(|(d, m, _)| (*m, *d)).collect();
    let table = cal::lidar_table(&pairs)?;
    let set = with_table(&config, &table);
    link.send(&Frame::SetConfig(set))?;
    let deadline = Instant::now() + Duration::from_secs(3);
    let echoed = loop {
        match link.next(deadline)? {
            Some(Frame::Config(c)) => break c,
            Some(Frame::Tick(t)) if t.status & poda_proto::status::CMD_REJECTED != 0 => {
                bail!("{port}: the board rejected the configuration with the table")
            }
            Some(_) => {}
            None => bail!("{port}: the board did not confirm the new configuration within 3 s"),
        }
    };
    let bits = |t: &[[f32; 2]]| t.iter().map(|p| p.map(f32::to_bits)).collect::<Vec<_>>();
    if bits(&table_of(&echoed)) != bits(&table) {
        bail!("{port}: the board's configuration does not hold the table sent");
    }
    if board.json() {
        let v = serde_json::json!({
            "stations": rows.iter().map(|(d, m, n)| serde_json::json!({"distance_m": d, "mean_reading_m": m, "bias_m": m - d, "readings": n})).collect::<Vec<_>>(),
            "lidar_bias": table, "port": port,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("LiDAR bias calibration on the board at {port} ({} stations)", rows.len());
        print_lidar(&rows, &table);
        println!("  the board uses the table and stored it in its EEPROM");
    }
    Ok(ExitCode::SUCCESS)
}

fn reading(t: &Tick) -> Option<u16> {
    (t.health & dev::LIDAR != 0 && t.lidar_cm != cal::LIDAR_INVALID_CM).then_some(t.lidar_cm)
}
