//! The Monte-Carlo table of a campaign (`hil campaign`) in the report's
//! Markdown style: one row per input and metric, numbers at the report's
//! fixed precision ([`crate::document::fmt_num`]).

use crate::document::fmt_num;
use poda_runner::campaign::Campaign;
use std::fmt::Write as _;

fn seeds(list: &[u64]) -> String {
    if list.is_empty() {
        return "—".to_string();
    }
    let shown: Vec<String> = list.iter().take(8).map(u64::to_string).collect();
    let more = if list.len() > 8 { format!(" (+{})", list.len() - 8) } else { String::new() };
    format!("{}{more}", shown.join(", "))
}

/// `campaign.md`: a heading naming the campaign, one line per input (runs,
/// failed seeds, ticks checked and divergent), then the table.
pub fn campaign_markdown(c: &Campaign) -> String {
    let id = &c.identity;
    let mut s = String::new();
    let _ = writeln!(s, "# Campaign: {}, seeds {}", id.labels(), id.seeds);
    let _ = writeln!(s);
    let cut = id.duration_s.map_or(String::new(), |d| format!(", runs cut to {d} s"));
    let _ = writeln!(s, "Firmware {} ({}){cut}.", id.firmware, id.firmware_digest);
    if let Some(sh) = c.shard {
        let _ = writeln!(s, "Shard {sh}: merge every shard (`hil campaign merge`) for the whole campaign.");
    }
    let _ = writeln!(s);
    for t in &c.tables {
        let _ = writeln!(
            s,
            "- {} ({}): {} runs, {} ticks checked, {} divergent; seeds not clean: {}",
            t.input,
            t.scenario,
            t.runs,
            t.checked,
            t.divergent_ticks,
            seeds(&t.failed_seeds)
        );
    }
    let _ = writeln!(s);
    s.push_str(
        "| Input | Metric | Runs | Mean | σ | Min | p5 | p50 | p95 | Max | Worst seed | Bound | Seeds over bound |\n",
    );
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for t in &c.tables {
        for m in &t.metrics {
            let max = match m.max {
                Some(v) => fmt_num(Some(v)),
                None => "∞".to_string(),
            };
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {max} | {} | {} | {} |",
                t.input,
                m.metric,
                m.runs,
                fmt_num(m.mean),
                fmt_num(m.sigma),
                fmt_num(m.min),
                fmt_num(m.p5),
                fmt_num(m.p50),
                fmt_num(m.p95),
                m.worst_seed,
                fmt_num(m.bound),
                seeds(&m.exceeded_seeds),
            );
        }
    }
    s
}
