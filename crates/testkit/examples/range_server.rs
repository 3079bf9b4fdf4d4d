//! Serves a directory over HTTP with range requests and added latency, for the measurements of
//! stores over HTTP (docs/performance.md):
//! `cargo run --release -p brickcast-testkit --example range_server -- DIR 127.0.0.1:8765 20`
//! (the last argument: milliseconds added to every answer).

use std::sync::atomic::Ordering;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 {
        eprintln!("usage: range_server DIR ADDR LATENCY_MS");
        std::process::exit(2);
    }
    let ms: u64 = args[3].parse().unwrap_or_else(|_| {
        eprintln!(
            "range_server: latency `{}` is not a whole number of ms",
            args[3]
        );
        std::process::exit(2)
    });
    let s = brickcast_testkit::http::RangeServer::serve_dir(args[1].clone().into(), &args[2]);
    s.faults.latency_us.store(ms * 1000, Ordering::Relaxed);
    eprintln!(
        "serving {} on http://{} with {ms} ms latency",
        args[1],
        s.addr()
    );
    loop {
        std::thread::sleep(std::time::Duration::from_secs(3600));
    }
}
