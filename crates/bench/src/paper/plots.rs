//! The report's plots (SVG): which tables are drawn, and how.

use std::path::Path;

use super::charts::{bar_chart, line_chart, BarGroup, Series};
use super::plan::{budget_name, V001, V111};
use super::results::Results;
use crate::format::{throttle_name, view};
use crate::BenchError;

/// A plot written beside `results.json`, and its caption in the report.
#[derive(Clone, Debug, PartialEq)]
pub struct Plot {
    pub file: String,
    pub caption: String,
}

/// `local` or `throttle`, for file names.
fn device_key(dev: &str) -> &'static str {
    if dev == "local" {
        "local"
    } else {
        "throttle"
    }
}

/// The distinct values of `key` over `rows`, in order of first appearance.
fn distinct<T, K: PartialEq>(rows: &[T], key: impl Fn(&T) -> K) -> Vec<K> {
    let mut out = Vec::new();
    for r in rows {
        let k = key(r);
        if !out.contains(&k) {
            out.push(k);
        }
    }
    out
}

/// Draws every plot of `r` into `dir`.
pub(crate) fn write(dir: &Path, r: &Results) -> Result<Vec<Plot>, BenchError> {
    let plan = r.plan();
    let throttle = throttle_name(r.throttle_bytes_per_s);
    let mut out = Vec::new();
    // Table 2: total load time vs brick size, one line per view.
    let bricks: Vec<String> = plan.t2_bricks.iter().map(|k| format!("{k}³")).collect();
    for (vol, dev) in distinct(&r.table2, |x| (x.volume.clone(), x.device.clone())) {
        let series: Vec<Series> = plan
            .t2_views
            .iter()
            .map(|&v| Series {
                name: format!("view {}", view(v)),
                values: plan
                    .t2_bricks
                    .iter()
                    .map(|&k| {
                        r.table2
                            .iter()
                            .find(|x| {
                                x.volume == vol && x.device == dev && x.brick == k && x.view == v
                            })
                            .map_or(f64::NAN, |x| x.total_s.median)
                    })
                    .collect(),
            })
            .collect();
        let file = format!("table2_load_{vol}_{}.svg", device_key(&dev));
        let caption = format!("Table 2: load time vs brick size, {vol}, {dev}");
        line_chart(
            &dir.join(&file),
            &caption,
            ("brick size", "seconds (median)"),
            &bricks,
            &series,
        )?;
        out.push(Plot { file, caption });
    }
    // Tables 3 and 4: a bar per mode, the bound across them.
    for dev in ["local", throttle.as_str()] {
        let groups: Vec<BarGroup> = r
            .table3_4
            .iter()
            .filter(|s| s.pixel_stride == 1 && s.row.device == dev)
            .map(|s| BarGroup {
                label: format!("{} {}", s.row.volume, view(s.row.view)),
                values: vec![
                    s.row.conventional_s.median,
                    s.row.program_s.median,
                    s.row.data_s.median,
                ],
                bound: s.row.bound_s.median,
            })
            .collect();
        if groups.is_empty() {
            continue;
        }
        let file = format!("table3_modes_{}.svg", device_key(dev));
        bar_chart(
            &dir.join(&file),
            &format!("Tables 3/4: end-to-end seconds per mode, {dev}"),
            "seconds (median)",
            (
                &["conventional", "program-driven", "data-driven"],
                "optimal bound",
            ),
            &groups,
        )?;
        out.push(Plot {
            file,
            caption: format!(
                "Tables 3/4: end-to-end time per mode, {dev}; black line = optimal bound"
            ),
        });
    }
    // Table 5: time over one whole-image group, per group size.
    let sizes: Vec<String> = plan
        .t5_groups
        .iter()
        .map(|g| format!("{} px", plan.e2e_size / g))
        .collect();
    let series: Vec<Series> = distinct(&r.table5, |x| (x.volume.clone(), x.device.clone(), x.view))
        .into_iter()
        .map(|(vol, dev, v)| Series {
            name: format!("{vol} {dev} {}", view(v)),
            values: plan
                .t5_groups
                .iter()
                .map(|&g| {
                    r.table5
                        .iter()
                        .find(|x| x.volume == vol && x.device == dev && x.view == v && x.group == g)
                        .map_or(f64::NAN, |x| x.over_group1.median)
                })
                .collect(),
        })
        .collect();
    if !series.is_empty() {
        let file = "table5_groups.svg".to_string();
        let caption = "Table 5: time relative to one whole-image group".to_string();
        line_chart(
            &dir.join(&file),
            &caption,
            ("ray group (pixels per side)", "time / whole-image group"),
            &sizes,
            &series,
        )?;
        out.push(Plot { file, caption });
    }
    // Table 6: seconds vs memory budget.
    if !r.table6.is_empty() {
        let budgets: Vec<String> = plan.t6_budgets.iter().map(|&b| budget_name(b)).collect();
        let series: Vec<Series> = [V001, V111]
            .iter()
            .map(|&v| Series {
                name: format!("view {}", view(v)),
                values: plan
                    .t6_budgets
                    .iter()
                    .map(|&b| {
                        r.table6
                            .iter()
                            .find(|x| x.view == v && x.budget == b)
                            .map_or(f64::NAN, |x| x.total_s.median)
                    })
                    .collect(),
            })
            .collect();
        let file = "table6_budgets.svg".to_string();
        let caption = "Table 6: render time vs memory budget".to_string();
        line_chart(
            &dir.join(&file),
            &caption,
            ("memory budget for bricks", "seconds (median)"),
            &budgets,
            &series,
        )?;
        out.push(Plot { file, caption });
    }
    Ok(out)
}
