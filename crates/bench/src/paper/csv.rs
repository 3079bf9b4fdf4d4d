//! One CSV per table, beside `results.json`.

use std::fmt::Write as _;
use std::path::Path;

use super::results::Results;
use crate::format::view;
use crate::{output, BenchError, Summary};

/// `median,min,max`.
fn s3(s: &Summary) -> String {
    format!("{},{},{}", s.median, s.min, s.max)
}

/// The CSV files of `r`: `(file name, contents)`.
pub(crate) fn tables(r: &Results) -> Vec<(&'static str, String)> {
    let mut c = String::from(
        "volume,view,size,threads,samples,case,seconds_median,seconds_min,seconds_max,over_default_median,over_default_min,over_default_max\n",
    );
    for r in &r.table1 {
        for k in &r.cases {
            let _ = writeln!(
                c,
                "{},\"{}\",{},{},{},{},{},{}",
                r.volume,
                view(r.view),
                r.size,
                r.threads,
                r.samples,
                k.name,
                s3(&k.seconds),
                s3(&k.over_default)
            );
        }
    }
    let t1 = c;
    let mut c = String::from("volume,device,brick,view,total_median,total_min,total_max,startup_median,startup_min,startup_max,bytes,reads\n");
    for r in &r.table2 {
        let _ = writeln!(
            c,
            "{},{},{},\"{}\",{},{},{},{}",
            r.volume,
            r.device,
            r.brick,
            view(r.view),
            s3(&r.total_s),
            s3(&r.first_s),
            r.bytes,
            r.reads
        );
    }
    let t2 = c;
    let mut c = String::from("volume,pixel_stride,view,device,conventional_median,conventional_min,conventional_max,program_median,program_min,program_max,data_median,data_min,data_max,bound_median,bound_min,bound_max,data_over_conventional,data_over_bound,program_over_data,load_s,render_s,first_read_s,bytes\n");
    for s in &r.table3_4 {
        let r = &s.row;
        let _ = writeln!(
            c,
            "{},{},\"{}\",{},{},{},{},{},{},{},{},{},{},{},{}",
            r.volume,
            s.pixel_stride,
            view(r.view),
            r.device,
            s3(&r.conventional_s),
            s3(&r.program_s),
            s3(&r.data_s),
            s3(&r.bound_s),
            r.data_over_conventional,
            r.data_over_bound,
            r.program_over_data,
            r.load_s,
            r.render_s,
            r.first_read_s,
            r.bytes
        );
    }
    let t3 = c;
    let mut c = String::from("volume,device,view,group,group_pixels,total_median,total_min,total_max,over_group1_median,over_group1_min,over_group1_max,stall_s,render_busy_s\n");
    for r in &r.table5 {
        let _ = writeln!(
            c,
            "{},{},\"{}\",{},{},{},{},{},{}",
            r.volume,
            r.device,
            view(r.view),
            r.group,
            r.group_pixels,
            s3(&r.total_s),
            s3(&r.over_group1),
            r.stall_s,
            r.render_busy_s
        );
    }
    let t5 = c;
    let mut c = String::from("volume,view,budget_bytes,total_median,total_min,total_max,over_unbounded_median,over_unbounded_min,over_unbounded_max,peak_brick_bytes,bytes_read,bricks_reread\n");
    for r in &r.table6 {
        let _ = writeln!(
            c,
            "{},\"{}\",{},{},{},{},{},{}",
            r.volume,
            view(r.view),
            r.budget.map_or("unbounded".into(), |b| b.to_string()),
            s3(&r.total_s),
            s3(&r.over_unbounded),
            r.peak_brick_bytes,
            r.bytes_read,
            r.bricks_reread
        );
    }
    let t6 = c;
    vec![
        ("table1.csv", t1),
        ("table2.csv", t2),
        ("table3_4.csv", t3),
        ("table5.csv", t5),
        ("table6.csv", t6),
    ]
}

/// Writes the CSVs of `r` into `dir`.
pub(crate) fn write(dir: &Path, r: &Results) -> Result<(), BenchError> {
    for (name, text) in tables(r) {
        output::write_file(&dir.join(name), text.as_bytes())?;
    }
    Ok(())
}
