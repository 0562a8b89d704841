//! The report's two documents: `report.md` (figures as linked PNG files)
//! and `report.html` (self-contained: the SVG figures inline, no external
//! file or script).
//!
//! Numbers are printed at fixed precision ([`fmt_num`]); a test reads the
//! Markdown Table 1 back and compares it with the `accuracy` metrics of
//! `hil run --json` of the same runs.

use crate::figures::{Figure, Written};
use crate::limit::LimitSummary;
use crate::mapping::MapResult;
use crate::ReportError;
use std::fmt::Write as _;
use std::path::Path;

/// The paper's Table 1: station (cm), σ²_L,raw, σ²_L,f (cm²), fusion
/// σ²_raw, σ²_f (cm²), σ²_a,raw, σ²_a,f (m²/s⁴).
pub const PAPER_TABLE1: [(f64, [f64; 6]); 3] = [
    (120.0, [1.69, 1.00, 1.00, 0.40, 0.80, 0.32]),
    (90.0, [0.755, 0.40, 0.50, 0.30, 0.57, 0.36]),
    (30.0, [10.4, 1.64, 0.40, 0.28, 0.34, 0.26]),
];

/// Decimal places of every number in the documents' tables.
pub const DECIMALS: usize = 3;

/// A number as the tables print it ("—" for none).
pub fn fmt_num(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.DECIMALS$}"),
        _ => "—".to_string(),
    }
}

/// One of our Table 1 rows: a station of one run, from its accuracy
/// metrics (`stations[]` of the `accuracy` object).
#[derive(Debug, Clone, PartialEq)]
pub struct Table1Row {
    /// The paper's station it stands beside, cm.
    pub station_cm: f64,
    /// The station's mean true height, cm.
    pub height_cm: f64,
    pub lidar_raw_var_cm2: Option<f64>,
    pub range_f_var_cm2: Option<f64>,
    pub fused_h_var_cm2: Option<f64>,
    /// a_x, a_y raw and filtered variances, m²/s⁴.
    pub acc_raw_var_ms4: [Option<f64>; 2],
    pub acc_f_var_ms4: [Option<f64>; 2],
    pub fused_h_rms_cm: Option<f64>,
}

fn num(v: &serde_json::Value, key: &str) -> Option<f64> {
    v.get(key).and_then(serde_json::Value::as_f64)
}

fn pair(v: &serde_json::Value, key: &str) -> [Option<f64>; 2] {
    let a = v.get(key).and_then(serde_json::Value::as_array);
    [0, 1].map(|i| a.and_then(|a| a.get(i)).and_then(serde_json::Value::as_f64))
}

/// The rows for the paper's stations (120, 90, 30 cm) from an `accuracy`
/// object: for each, the run's station whose true height is within 5 cm.
pub fn table1_rows(accuracy: &serde_json::Value) -> Vec<Table1Row> {
    let stations = accuracy.get("stations").and_then(serde_json::Value::as_array).cloned().unwrap_or_default();
    PAPER_TABLE1
        .iter()
        .filter_map(|(cm, _)| {
            let s = stations
                .iter()
                .filter_map(|s| num(s, "height_m").map(|h| (h * 100.0, s)))
                .filter(|(h, _)| (h - cm).abs() <= 5.0)
                .min_by(|a, b| (a.0 - cm).abs().total_cmp(&(b.0 - cm).abs()))?;
            Some(Table1Row {
                station_cm: *cm,
                height_cm: s.0,
                lidar_raw_var_cm2: num(s.1, "lidar_raw_var_cm2"),
                range_f_var_cm2: num(s.1, "range_f_var_cm2"),
                fused_h_var_cm2: num(s.1, "fused_h_var_cm2"),
                acc_raw_var_ms4: pair(s.1, "acc_raw_var_ms4"),
                acc_f_var_ms4: pair(s.1, "acc_f_var_ms4"),
                fused_h_rms_cm: num(s.1, "fused_h_rms_cm"),
            })
        })
        .collect()
}

/// What the report says about one run.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub label: String,
    pub mission: String,
    pub profile: String,
    /// Where the ticks came from ("simulated run of ...", "recording ...").
    pub origin: String,
    pub ticks: usize,
    pub table1: Vec<Table1Row>,
    /// fused_h against the truth over the whole run (accuracy metrics).
    pub fused_h_rms_m: Option<f64>,
    pub limit: Option<LimitSummary>,
    /// Why there is no limit, when there is none.
    pub limit_note: Option<String>,
    pub maps: Vec<MapResult>,
    /// The maps as a Foxglove file (`foxglove.Grid`), beside the figures.
    pub map_mcap: Option<std::path::PathBuf>,
    pub figures: Vec<(Figure, Written)>,
    /// The run's accuracy metrics (the source of Table 1), as JSON.
    pub accuracy: Option<serde_json::Value>,
}

/// Table 1 in Markdown (also the HTML's source): the paper's row, then ours.
pub fn table1_markdown(runs: &[RunReport]) -> String {
    let mut s = String::new();
    s.push_str("| Station (cm) | Source | σ²_L,raw (cm²) | σ²_L,f (cm²) | σ²_fused,raw (cm²) | σ²_fused,f (cm²) | σ²_a,raw x (m²/s⁴) | σ²_a,raw y (m²/s⁴) | σ²_a,f x (m²/s⁴) | σ²_a,f y (m²/s⁴) | fused_h RMS (cm) |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (cm, p) in PAPER_TABLE1 {
        let _ = writeln!(
            s,
            "| {cm} | paper | {} | {} | {} | {} | {} | {} | {} | {} | — |",
            p[0], p[1], p[2], p[3], p[4], p[4], p[5], p[5]
        );
        for r in runs {
            for row in r.table1.iter().filter(|row| row.station_cm == cm) {
                let _ = writeln!(
                    s,
                    "| {cm} | {} ({}, at {:.1} cm) | {} | {} | — | {} | {} | {} | {} | {} | {} |",
                    r.label,
                    r.profile,
                    row.height_cm,
                    fmt_num(row.lidar_raw_var_cm2),
                    fmt_num(row.range_f_var_cm2),
                    fmt_num(row.fused_h_var_cm2),
                    fmt_num(row.acc_raw_var_ms4[0]),
                    fmt_num(row.acc_raw_var_ms4[1]),
                    fmt_num(row.acc_f_var_ms4[0]),
                    fmt_num(row.acc_f_var_ms4[1]),
                    fmt_num(row.fused_h_rms_cm),
                );
            }
        }
    }
    s
}

/// The limit table in Markdown.
pub fn limit_markdown(runs: &[RunReport]) -> String {
    let mut s = String::new();
    s.push_str("| Run | Profile | Ticks | fused_h RMS (cm) | limit filter RMS (cm) | limit smoother RMS (cm) | ratio to filter | ratio to smoother | surface steps |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for r in runs {
        match &r.limit {
            Some(l) => {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    r.label,
                    r.profile,
                    l.ticks,
                    fmt_num(Some(l.firmware_fused_h_rms_m * 100.0)),
                    fmt_num(Some(l.limit_filter_rms_m * 100.0)),
                    fmt_num(Some(l.limit_smoother_rms_m * 100.0)),
                    fmt_num(Some(l.ratio_to_filter)),
                    fmt_num(Some(l.ratio_to_smoother)),
                    l.surface_steps
                );
            }
            None => {
                let why = r.limit_note.as_deref().unwrap_or("no limit");
                let _ = writeln!(s, "| {} | {} | {} | — | — | — | — | — | {why} |", r.label, r.profile, r.ticks);
            }
        }
    }
    s
}

/// The limit at each hovering station in Markdown (empty without stations).
pub fn station_limit_markdown(runs: &[RunReport]) -> String {
    let rows: Vec<(&RunReport, &crate::limit::StationLimit)> =
        runs.iter().flat_map(|r| r.limit.iter().flat_map(move |l| l.stations.iter().map(move |st| (r, st)))).collect();
    if rows.is_empty() {
        return String::new();
    }
    let mut s = String::new();
    s.push_str("| Run | Profile | Station (s) | Height (cm) | Ticks | fused_h RMS (cm) | limit filter RMS (cm) | limit smoother RMS (cm) |\n");
    s.push_str("|---|---|---|---|---|---|---|---|\n");
    for (r, st) in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {:.1}–{:.1} | {} | {} | {} | {} | {} |",
            r.label,
            r.profile,
            st.from_s,
            st.to_s,
            fmt_num(Some(st.height_m * 100.0)),
            st.ticks,
            fmt_num(Some(st.firmware_fused_h_rms_m * 100.0)),
            fmt_num(Some(st.limit_filter_rms_m * 100.0)),
            fmt_num(Some(st.limit_smoother_rms_m * 100.0)),
        );
    }
    s
}

/// Where the maps are for Foxglove.
fn map_files_markdown(runs: &[RunReport]) -> String {
    let files: Vec<String> = runs
        .iter()
        .filter_map(|r| r.map_mcap.as_ref()?.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    if files.is_empty() {
        return String::new();
    }
    format!(
        "\nThe maps as Foxglove grids (`foxglove.Grid` on `/foxglove/map/external` and `/foxglove/map/on_board`, elevation above the floor, over the world's scene: open in the 3D panel): {}\n",
        files.join(", ")
    )
}

/// The mapping tables in Markdown.
pub fn mapping_markdown(runs: &[RunReport]) -> String {
    let mut s = String::new();
    s.push_str("| Run | Position source | Points | plate height (cm) | error (cm) | x_min err (cm) | x_max err (cm) | y_min err (cm) | y_max err (cm) |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for r in runs {
        for m in &r.maps {
            let e = |name: &str| {
                m.edges
                    .iter()
                    .find(|e| e.name == name)
                    .map(|e| match e.error_m {
                        Some(v) => format!("{} ({}×)", fmt_num(Some(v * 100.0)), e.crossings),
                        None => "not crossed".to_string(),
                    })
                    .unwrap_or_default()
            };
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.label,
                m.source.describe(),
                m.points,
                fmt_num(m.plate_height_m.map(|v| v * 100.0)),
                fmt_num(m.plate_height_error_m.map(|v| v * 100.0)),
                e("x_min"),
                e("x_max"),
                e("y_min"),
                e("y_max")
            );
        }
    }
    s
}

const INTRO: &str =
    "Generated by `hil report` from simulated runs of the PODA firmware (simavr) on synthetic vectors, \
whose truth is known. Variances are sample variances (n − 1) over each hovering station's window after settling. \
The achievable limit is a host-side f64 Kalman filter (causal) and RTS smoother (offline) that know the generator's \
noise model (accelerometer misalignment, scales, offsets, white noise and motor vibration; LiDAR bias and variance \
tables) and read the same raw tick values as the firmware.";

const MAPPING_NOTE: &str =
    "Each LiDAR reading is a surface point: beam footprint (x, y) and elevation = sensor altitude − \
vertical range. With an *external* position (the truth, standing for motion capture or a total station) the map shows \
what the LiDAR resolves: the edges to the spacing of readings along the path (speed / tick rate: 5 cm at 0.5 m/s and \
10 Hz, halved by taking the midpoint) and the plate height to about a centimetre. *On board only* the firmware's x-y \
is double-integrated acceleration without any position aid: it drifts by decimetres to metres within a flight, so \
edges within 5 cm need an external position source of a few cm (motion capture, UWB with cm ranging, RTK GNSS \
outdoors) or a position aid the platform lacks (optical flow, a second LiDAR axis). The plate height needs no \
position at all (it is the step of the range across an edge) and is recovered on board too.";

/// Writes `report.md` and `report.html` in `dir`; returns their paths.
pub fn write(runs: &[RunReport], dir: &Path) -> Result<(std::path::PathBuf, std::path::PathBuf), ReportError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Io { path: path.clone(), source }
    };
    let mut md = String::new();
    md.push_str(
        "# PODA estimates against the truth: Table 1, the paper's figures, the achievable limit, field mapping\n\n",
    );
    md.push_str(INTRO);
    md.push_str("\n\n## Runs\n\n| Run | Mission | Profile | Ticks | Origin |\n|---|---|---|---|---|\n");
    for r in runs {
        let _ = writeln!(md, "| {} | {} | {} | {} | {} |", r.label, r.mission, r.profile, r.ticks, r.origin);
    }
    md.push_str("\n## Table 1: variances at the hovering stations\n\n");
    md.push_str(&table1_markdown(runs));
    md.push_str("\nThe paper gives one a_x, a_y column; it is repeated under x and y. σ²_fused,raw (the paper's double-integrated z before fusion) has no counterpart in our estimator.\n");
    md.push_str("\n## Achievable limit: fused height RMS against the truth\n\n");
    md.push_str(&limit_markdown(runs));
    let stations = station_limit_markdown(runs);
    if !stations.is_empty() {
        md.push_str("\nAt each hovering station (the spans of the accuracy metrics):\n\n");
        md.push_str(&stations);
    }
    if runs.iter().any(|r| !r.maps.is_empty()) {
        md.push_str("\n## Field mapping: the GVI plate\n\n");
        md.push_str(MAPPING_NOTE);
        md.push_str("\n\n");
        md.push_str(&mapping_markdown(runs));
        md.push_str(&map_files_markdown(runs));
    }
    md.push_str("\n## Figures\n\n");
    for r in runs {
        for (f, w) in &r.figures {
            let name = w.png.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let svg = w.svg.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let _ = writeln!(md, "### {}\n\n![{}]({name})\n\n[SVG]({svg})\n", f.caption, f.caption);
        }
    }
    let md_path = dir.join("report.md");
    std::fs::write(&md_path, &md).map_err(io(&md_path))?;

    let mut html = String::new();
    html.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>PODA report</title>\n<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}table{border-collapse:collapse;margin:1em 0;font-size:90%}td,th{border:1px solid #bbb;padding:3px 6px;text-align:right}td:first-child,td:nth-child(2),th{text-align:left}figure{margin:2em 0}figure svg{max-width:100%;height:auto}tr.paper{background:#eef}</style></head><body>\n");
    html.push_str("<h1>PODA estimates against the truth</h1>\n<p>");
    html.push_str(&escape(INTRO));
    html.push_str("</p>\n<h2>Runs</h2>\n");
    html.push_str(&md_table_to_html(&md_section(&md, "## Runs")));
    html.push_str("<h2>Table 1: variances at the hovering stations</h2>\n");
    html.push_str(&md_table_to_html(&table1_markdown(runs)));
    html.push_str("<h2>Achievable limit</h2>\n");
    html.push_str(&md_table_to_html(&limit_markdown(runs)));
    let stations = station_limit_markdown(runs);
    if !stations.is_empty() {
        html.push_str("<p>At each hovering station (the spans of the accuracy metrics):</p>\n");
        html.push_str(&md_table_to_html(&stations));
    }
    if runs.iter().any(|r| !r.maps.is_empty()) {
        html.push_str("<h2>Field mapping: the GVI plate</h2>\n<p>");
        html.push_str(&escape(MAPPING_NOTE));
        html.push_str("</p>\n");
        html.push_str(&md_table_to_html(&mapping_markdown(runs)));
        html.push_str(&format!("<p>{}</p>\n", escape(map_files_markdown(runs).trim())));
    }
    html.push_str("<h2>Figures</h2>\n");
    for r in runs {
        for (f, w) in &r.figures {
            let svg = std::fs::read_to_string(&w.svg).map_err(io(&w.svg))?;
            let body = svg.find("<svg").map_or(svg.as_str(), |i| &svg[i..]);
            let _ = writeln!(html, "<figure>{body}<figcaption>{}</figcaption></figure>", escape(&f.caption));
        }
    }
    html.push_str("</body></html>\n");
    let html_path = dir.join("report.html");
    std::fs::write(&html_path, html).map_err(io(&html_path))?;
    Ok((md_path, html_path))
}

/// The first table after a heading of a Markdown text.
fn md_section(md: &str, heading: &str) -> String {
    md.split_once(heading)
        .map(|(_, rest)| {
            rest.lines()
                .skip_while(|l| !l.starts_with('|'))
                .take_while(|l| l.starts_with('|'))
                .collect::<Vec<_>>()
                .join("\n")
        })
        .unwrap_or_default()
}

/// HTML escaping of text (also strips the Markdown emphasis marks).
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace(['*', '`'], "")
}

/// A Markdown pipe table as an HTML table (first row the header; rows of
/// the paper shaded).
pub fn md_table_to_html(md: &str) -> String {
    let mut out = String::from("<table>\n");
    for (i, line) in md.lines().filter(|l| l.starts_with('|')).enumerate() {
        if i == 1 {
            continue;
        }
        let cells: Vec<&str> = line.trim().trim_matches('|').split('|').map(str::trim).collect();
        let tag = if i == 0 { "th" } else { "td" };
        let class = if cells.get(1) == Some(&"paper") { " class=\"paper\"" } else { "" };
        let _ = write!(out, "<tr{class}>");
        for c in cells {
            let _ = write!(out, "<{tag}>{}</{tag}>", escape(c));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
    out
}

/// Parses the numbers of a Markdown table row (cells that are numbers).
pub fn parse_row(line: &str) -> Vec<Option<f64>> {
    line.trim().trim_matches('|').split('|').map(|c| c.trim().parse::<f64>().ok()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_from_accuracy_json() {
        let acc = serde_json::json!({"stations": [
            {"height_m": 1.2003, "lidar_raw_var_cm2": 1.7, "range_f_var_cm2": 0.3, "fused_h_var_cm2": 0.2,
             "acc_raw_var_ms4": [0.8, 0.81], "acc_f_var_ms4": [0.1, null], "fused_h_rms_cm": 0.9},
            {"height_m": 0.6, "lidar_raw_var_cm2": 1.0},
            {"height_m": 0.31, "lidar_raw_var_cm2": 10.0}
        ]});
        let rows = table1_rows(&acc);
        assert_eq!(rows.len(), 2, "{rows:?}");
        assert_eq!(rows[0].station_cm, 120.0);
        assert_eq!(rows[0].acc_f_var_ms4, [Some(0.1), None]);
        assert_eq!(rows[1].station_cm, 30.0);
        let run = RunReport {
            label: "l".into(),
            mission: "landing".into(),
            profile: "flight".into(),
            origin: "test".into(),
            ticks: 1,
            table1: rows,
            fused_h_rms_m: None,
            limit: None,
            limit_note: None,
            maps: vec![],
            map_mcap: None,
            figures: vec![],
            accuracy: None,
        };
        let md = table1_markdown(&[run]);
        let ours: Vec<&str> = md.lines().filter(|l| l.contains("| l (")).collect();
        assert_eq!(ours.len(), 2);
        let v = parse_row(ours[0]);
        assert_eq!(v[2], Some(1.7));
        assert_eq!(v[8], Some(0.1));
        assert_eq!(v[9], None);
        let html = md_table_to_html(&md);
        assert!(html.contains("<tr class=\"paper\">") && html.contains("<td>1.700</td>"), "{html}");
        assert_eq!(fmt_num(Some(f64::NAN)), "—");
    }
}
