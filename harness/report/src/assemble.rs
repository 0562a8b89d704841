//! From runs to the report: which figures each run gets (by its mission),
//! the limit, the maps, then the two documents.
//!
//! - A landing with stations (landing-2min): Fig. 10a (LiDAR raw and
//!   filtered), 10b (attitude), 11a/b (a_x, a_y raw and filtered), 12 (the
//!   path: truth, raw double integration, estimate) and Table 1.
//! - A take-off and climb: Fig. 13; a random flight: Fig. 14; a landing
//!   without stations: Fig. 15 (height: raw LiDAR, estimate, truth; and
//!   x, y, z against the truth).
//! - A GVI flight: the height map from each position source (Fig. 16's
//!   field mapping).
//! - Every run with a LIDAR and a noise model: its height against the
//!   truth and the limit filter and smoother.

use crate::document::{self, RunReport};
use crate::figures::{self, Content, Figure, Line, MapPanel, Panel};
use crate::limit::LimitRun;
use crate::mapping::{self, Source};
use crate::series::{RunData, Series};
use crate::ReportError;
use poda_proto::Tick;
use poda_vectors::TruthSample;
use std::path::Path;

fn xy<F: Fn(usize, &Tick) -> Option<f64>>(run: &RunData, t: &[f64], f: F) -> Vec<(f64, f64)> {
    run.ticks.iter().enumerate().filter_map(|(k, (_, tk))| f(k, tk).map(|v| (t[k], v))).collect()
}

fn lidar_m(tk: &Tick) -> Option<f64> {
    (tk.health & poda_proto::dev::LIDAR != 0 && tk.lidar_cm > 1).then(|| f64::from(tk.lidar_cm) / 100.0)
}

/// Double integration of the calibrated acceleration on one axis (the
/// paper's "raw data" path), m, from rest at the first tick.
fn double_integrated(run: &RunData, axis: usize) -> Vec<f64> {
    let dt = 1.0 / run.tick_hz;
    let (mut v, mut p) = (0.0, 0.0);
    run.ticks
        .iter()
        .map(|(_, tk)| {
            let a = f64::from(tk.acc_cal[axis]);
            p += v * dt + 0.5 * a * dt * dt;
            v += a * dt;
            p
        })
        .collect()
}

/// The figures of one run.
pub fn figures_for(run: &RunData, limit: Option<&LimitRun>) -> Vec<Figure> {
    let c = Common::new(run);
    let mut out = Vec::new();
    // Every run with a LIDAR: the height against the truth and the limit.
    if let Some(l) = limit {
        out.push(c.height_figure(l));
    }
    if run.has_stations() {
        out.push(c.fig10a());
        out.push(c.fig10b());
        out.extend(c.fig11());
        out.push(c.fig12());
    }
    out.extend(c.flight_figure());
    out
}

/// What the figures of one run share: its time axis, its truth and the
/// firmware's height.
struct Common<'a> {
    run: &'a RunData,
    s: Series,
    name: &'a str,
    truth0: Option<TruthSample>,
    truth_h: Vec<(f64, f64)>,
    fused: Vec<(f64, f64)>,
    raw_lidar: Vec<(f64, f64)>,
}

/// Degrees per radian.
const DEG: f64 = 180.0 / std::f64::consts::PI;

impl<'a> Common<'a> {
    fn new(run: &'a RunData) -> Self {
        let s = run.series();
        let truth0 = s.truth.iter().flatten().next().copied();
        let truth_h = s.truth_h.iter().enumerate().filter_map(|(k, v)| v.map(|v| (s.t[k], v))).collect();
        let fused = xy(run, &s.t, |_, tk| Some(f64::from(tk.fused_h)));
        let raw_lidar = xy(run, &s.t, |_, tk| lidar_m(tk));
        Common { run, s, name: &run.label, truth0, truth_h, fused, raw_lidar }
    }

    /// A tick field against time.
    fn xy<F: Fn(usize, &Tick) -> Option<f64>>(&self, f: F) -> Vec<(f64, f64)> {
        xy(self.run, &self.s.t, f)
    }

    /// The true position on one axis, from the first truth sample.
    fn truth_rel(&self, axis: usize) -> Vec<(f64, f64)> {
        let t = &self.s.t;
        self.s
            .truth
            .iter()
            .enumerate()
            .filter_map(|(k, v)| v.zip(self.truth0).map(|(v, o)| (t[k], v.pos[axis] - o.pos[axis])))
            .collect()
    }

    /// The height: truth, raw LiDAR and the firmware's fused_h.
    fn height_panel(&self, title: &str) -> Panel {
        Panel::new(
            title,
            "t (s)",
            "height (m)",
            vec![
                Line::new("truth", self.truth_h.clone()),
                Line::dots("raw LiDAR", self.raw_lidar.clone()),
                Line::new("estimate (fused_h)", self.fused.clone()),
            ],
        )
    }

    /// The height against the truth and the achievable limit.
    fn height_figure(&self, l: &LimitRun) -> Figure {
        let (s, t, name) = (&self.s, &self.s.t, self.name);
        let mut lines = vec![
            Line::new("truth", self.truth_h.clone()),
            Line::dots("raw LiDAR", self.raw_lidar.clone()),
            Line::new("firmware fused_h", self.fused.clone()),
            Line::new("limit filter", t.iter().copied().zip(l.filtered_h.iter().copied()).collect()),
            Line::new("limit smoother", t.iter().copied().zip(l.smoothed_h.iter().copied()).collect()),
        ];
        lines.retain(|l| !l.points.is_empty());
        let err = |v: &[f64]| -> Vec<(f64, f64)> {
            v.iter().zip(&s.truth_h).enumerate().filter_map(|(k, (e, h))| h.map(|h| (t[k], (e - h) * 100.0))).collect()
        };
        let fw: Vec<f64> = self.run.ticks.iter().map(|(_, tk)| f64::from(tk.fused_h)).collect();
        Figure {
            stem: format!("height-{name}"),
            caption: format!("{name}: height above the surface below, firmware against the achievable limit"),
            content: Content::Charts(vec![
                Panel::new(format!("{name}: height"), "t (s)", "height (m)", lines),
                Panel::new(
                    "error against the truth",
                    "t (s)",
                    "error (cm)",
                    vec![
                        Line::new("firmware fused_h", err(&fw)),
                        Line::new("limit filter", err(&l.filtered_h)),
                        Line::new("limit smoother", err(&l.smoothed_h)),
                    ],
                ),
            ]),
        }
    }

    /// Fig. 10a: raw and filtered LiDAR distances.
    fn fig10a(&self) -> Figure {
        let (t, name) = (&self.s.t, self.name);
        let truth_range: Vec<(f64, f64)> =
            self.s.truth.iter().enumerate().filter_map(|(k, v)| v.and_then(|v| v.range_m).map(|r| (t[k], r))).collect();
        Figure {
            stem: format!("fig10a-{name}"),
            caption: format!("Fig. 10a ({name}): landing with hovering stations, raw and filtered LiDAR distances"),
            content: Content::Charts(vec![Panel::new(
                "LiDAR distance from the ground",
                "t (s)",
                "range (m)",
                vec![
                    Line::new("true range", truth_range),
                    Line::dots("raw", self.raw_lidar.clone()),
                    Line::new("filtered (range_f)", self.xy(|_, tk| Some(f64::from(tk.range_f)))),
                ],
            )]),
        }
    }

    /// Fig. 10b: roll and pitch, truth and firmware.
    fn fig10b(&self) -> Figure {
        let (t, name) = (&self.s.t, self.name);
        let att = |i: usize| self.xy(move |_, tk| Some(f64::from(tk.att[i]) * DEG));
        let tatt = |i: usize| -> Vec<(f64, f64)> {
            self.s.truth.iter().enumerate().filter_map(|(k, v)| v.map(|v| (t[k], v.att[i] * DEG))).collect()
        };
        let panel = |i: usize, label: &str| {
            Panel::new(
                label,
                "t (s)",
                &format!("{label} (deg)"),
                vec![Line::new("truth", tatt(i)), Line::new("firmware", att(i))],
            )
        };
        Figure {
            stem: format!("fig10b-{name}"),
            caption: format!("Fig. 10b ({name}): attitude (pitch and roll) from the calibrated gyro"),
            content: Content::Charts(vec![panel(0, "roll"), panel(1, "pitch")]),
        }
    }

    /// Fig. 11a/b: raw and filtered a_x, a_y.
    fn fig11(&self) -> Vec<Figure> {
        let name = self.name;
        [(0, "x", "11a"), (1, "y", "11b")]
            .into_iter()
            .map(|(axis, letter, fig)| Figure {
                stem: format!("fig{fig}-{name}"),
                caption: format!("Fig. {fig} ({name}): raw and filtered {letter}-component of the acceleration"),
                content: Content::Charts(vec![Panel::new(
                    format!("a_{letter}"),
                    "t (s)",
                    "m/s²",
                    vec![
                        Line::new("raw (acc_cal)", self.xy(|_, tk| Some(f64::from(tk.acc_cal[axis])))),
                        Line::new("filtered (acc_f)", self.xy(|_, tk| Some(f64::from(tk.acc_f[axis])))),
                    ],
                )]),
            })
            .collect()
    }

    /// Fig. 12: the landing path, truth / raw double integration / estimate.
    fn fig12(&self) -> Figure {
        let (run, t, name) = (self.run, &self.s.t, self.name);
        let raw_x = double_integrated(run, 0);
        let raw_y = double_integrated(run, 1);
        let path = |label: &str, x: Vec<f64>, y: Vec<f64>| Line::new(label, x.into_iter().zip(y).collect());
        let runaway = |label: &str, x: Vec<f64>, y: Vec<f64>| Line::runaway(label, x.into_iter().zip(y).collect());
        let est = |axis: usize| -> Vec<f64> { run.ticks.iter().map(|(_, tk)| f64::from(tk.pos[axis])).collect() };
        let tr = |axis: usize| -> Vec<f64> { self.truth_rel(axis).into_iter().map(|p| p.1).collect() };
        let mut plan = Panel::new(
            "landing path, plan view (from the first tick)",
            "x (m)",
            "y (m)",
            vec![
                path("truth", tr(0), tr(1)),
                runaway("raw double integration", raw_x.clone(), raw_y.clone()),
                path("estimate (KF)", est(0), est(1)),
            ],
        );
        plan.equal_axes = false;
        Figure {
            stem: format!("fig12-{name}"),
            caption: format!(
                "Fig. 12 ({name}): landing path, truth / raw data (double integration, raw LiDAR) / estimate"
            ),
            content: Content::Charts(vec![
                plan,
                Panel::new(
                    "x",
                    "t (s)",
                    "x (m)",
                    vec![
                        Line::new("truth", self.truth_rel(0)),
                        Line::runaway("raw double integration", t.iter().copied().zip(raw_x).collect()),
                        Line::new("estimate (KF)", self.xy(|_, tk| Some(f64::from(tk.pos[0])))),
                    ],
                ),
                self.height_panel("z"),
            ]),
        }
    }

    /// Figs. 13-15 by the mission: height, x and y against the truth.
    fn flight_figure(&self) -> Option<Figure> {
        let name = self.name;
        let (fig, what) = match self.run.mission_kind().unwrap_or("") {
            "take_off" => ("13", "take-off and climb to 150 cm: raw data and KF-based position estimate"),
            "random_flight" => ("14", "a 3-min flight with random manoeuvres"),
            "landing" if !self.run.has_stations() => ("15", "landing from 150 cm to the ground"),
            _ => return None,
        };
        let panel = |axis: usize, label: &str| {
            Panel::new(
                label,
                "t (s)",
                &format!("{label} (m)"),
                vec![
                    Line::new("truth", self.truth_rel(axis)),
                    Line::new("estimate (KF)", self.xy(move |_, tk| Some(f64::from(tk.pos[axis])))),
                ],
            )
        };
        Some(Figure {
            stem: format!("fig{fig}-{name}"),
            caption: format!("Fig. {fig} ({name}): {what}"),
            content: Content::Charts(vec![self.height_panel("height"), panel(0, "x"), panel(1, "y")]),
        })
    }
}

/// The map figure of a GVI run.
pub fn map_figure(run: &RunData, maps: &[mapping::MapResult], plate: &poda_vectors::world::Aabb) -> Figure {
    let outline = |x: [f64; 2], y: [f64; 2]| vec![(x[0], y[0]), (x[1], y[0]), (x[1], y[1]), (x[0], y[1]), (x[0], y[0])];
    let panels = maps
        .iter()
        .map(|m| {
            let mut outlines = vec![Line::new(
                "plate (world file)",
                outline([plate.min_m[0], plate.max_m[0]], [plate.min_m[1], plate.max_m[1]]),
            )];
            let found: Vec<(f64, f64)> = m
                .edges
                .iter()
                .filter_map(|e| e.found_m.map(|v| (e.name, v)))
                .map(|(name, v)| {
                    let (cy, cx) = ((plate.min_m[1] + plate.max_m[1]) / 2.0, (plate.min_m[0] + plate.max_m[0]) / 2.0);
                    if name.starts_with('x') {
                        (v, cy)
                    } else {
                        (cx, v)
                    }
                })
                .collect();
            outlines.push(Line::dots("edges found", found));
            MapPanel {
                title: format!(
                    "{}: {}",
                    run.label,
                    match m.source {
                        Source::External => "external position",
                        Source::OnBoard => "on board only",
                    }
                ),
                cells: m
                    .cells
                    .iter()
                    .map(|(c, v)| figures::Cell {
                        x: [c[0], c[0] + mapping::CELL_M],
                        y: [c[1], c[1] + mapping::CELL_M],
                        value: *v,
                    })
                    .collect(),
                scale: (-0.1, plate.max_m[2] + 0.1, "elevation (m)".into()),
                outlines,
            }
        })
        .collect();
    Figure {
        stem: format!("map-{}", run.label),
        caption: format!(
            "Field mapping ({}): 2.5-D height grid ({} cm cells), plate outline from the world file, edges found",
            run.label,
            mapping::CELL_M * 100.0
        ),
        content: Content::Maps(panels),
    }
}

/// Builds the report of `runs` in `dir` (created if needed): the figures,
/// `report.md` and `report.html`. `progress` is told what is being done.
pub fn write_report(
    runs: &[RunData],
    dir: &Path,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<RunReport>, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Io { path: dir.to_path_buf(), source })?;
    figures::init_font()?;
    let mut reports = Vec::new();
    for run in runs {
        progress(&format!("{}: limit filter and smoother", run.label));
        let (limit, limit_note) = match run.limit() {
            // The board turns through six orientations: the LiDAR does not see one surface below it.
            _ if !run.is_height_mission() => (
                None,
                Some(
                    "not a height mission (six-position calibration: the LiDAR is turned away from the floor)"
                        .to_string(),
                ),
            ),
            Some(Ok(l)) => (Some(l), None),
            Some(Err(e)) => (None, Some(e.to_string())),
            None => (None, Some("no noise model (not a synthetic vector)".to_string())),
        };
        let summary = limit.as_ref().and_then(|l| run.limit_summary(l));
        let limit_note = limit_note.or_else(|| summary.is_none().then(|| "no truth height".to_string()));
        let mut maps = Vec::new();
        let mut map_mcap = None;
        let mut figs = figures_for(run, limit.as_ref());
        if let (Some(plate), Some(l)) = (mapping::plate_of(run), limit.as_ref()) {
            progress(&format!("{}: field mapping", run.label));
            maps = [Source::External, Source::OnBoard].iter().map(|&s| mapping::map(run, l, &plate, s)).collect();
            figs.push(map_figure(run, &maps, &plate));
            let path = dir.join(format!("map-{}.mcap", run.label));
            mapping::write_foxglove(&path, &maps, &plate)?;
            map_mcap = Some(path);
        }
        let mut written = Vec::new();
        let n = figs.len();
        for (i, f) in figs.into_iter().enumerate() {
            progress(&format!("{}: figure {}/{n} {}", run.label, i + 1, f.stem));
            let w = figures::write(&f, dir)?;
            written.push((f, w));
        }
        let table1 = if run.has_stations() {
            run.accuracy.as_ref().map(document::table1_rows).unwrap_or_default()
        } else {
            Vec::new()
        };
        let fused_h_rms_m = run
            .accuracy
            .as_ref()
            .and_then(|a| a.get("fused_h"))
            .and_then(|f| f.get("rms"))
            .and_then(serde_json::Value::as_f64);
        reports.push(RunReport {
            label: run.label.clone(),
            mission: run.mission_kind().unwrap_or("unknown").to_string(),
            profile: run.profile.clone().unwrap_or_else(|| "default".into()),
            origin: run.origin.clone(),
            ticks: run.ticks.len(),
            table1,
            fused_h_rms_m,
            limit: summary,
            limit_note,
            maps,
            map_mcap,
            figures: written,
            accuracy: run.accuracy.clone(),
        });
    }
    progress("writing report.md and report.html");
    document::write(&reports, dir)?;
    Ok(reports)
}
