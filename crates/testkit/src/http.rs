//! A tiny HTTP/1.1 server of range requests on 127.0.0.1, for the tests of stores over HTTP
//! (and `examples/range_server.rs`, the server of the HTTP measurements). Plain `std`: one
//! thread per connection, keep-alive, `GET` with `Range: bytes=A-B` (or `bytes=A-`, or the
//! last N bytes, `bytes=-N`) answered `206` with a `Content-Range`; a directory tree is served
//! file by file (a Zarr image), anything not a regular file answering `404`. It can misbehave on purpose ([`Faults`]): add latency to every answer,
//! answer `503` to the first requests, answer a fixed status (`404`) to all, ignore `Range`
//! (`200` with the whole file), leave out `Content-Range`, or cut bodies short.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// What the server does wrong (or slowly), changeable while it runs.
#[derive(Debug, Default)]
pub struct Faults {
    /// Added before every answer, in microseconds.
    pub latency_us: AtomicU64,
    /// Answer this many requests `503 Service Unavailable` before answering properly.
    pub fail_next: AtomicU32,
    /// Cut this many bodies short (half the bytes, then close) before sending whole ones.
    pub cut_next: AtomicU32,
    /// Answer every request with this status and an empty body (0: off).
    pub status: AtomicU32,
    /// Ignore `Range`: answer `200 OK` with the whole file.
    pub ignore_range: AtomicBool,
    /// Answer `206` without a `Content-Range` header.
    pub no_content_range: AtomicBool,
}

/// What the server saw.
#[derive(Debug, Default)]
pub struct Counters {
    /// Requests answered (any status).
    pub requests: AtomicU64,
    /// Requests being answered now.
    pub in_flight: AtomicU64,
    /// The most requests answered at once.
    pub max_in_flight: AtomicU64,
    /// Body bytes sent.
    pub bytes: AtomicU64,
}

/// A running server; it stops accepting when dropped (open connections finish on their own).
#[derive(Debug)]
pub struct RangeServer {
    addr: SocketAddr,
    pub faults: Arc<Faults>,
    pub counters: Arc<Counters>,
    stop: Arc<AtomicBool>,
}

impl RangeServer {
    /// Serves the files `files` (URL path, e.g. `/a.bcs` → bytes) on a free port of 127.0.0.1.
    pub fn start(files: Vec<(String, Vec<u8>)>) -> RangeServer {
        let map: HashMap<String, Source> = files
            .into_iter()
            .map(|(k, v)| (k, Source::Mem(Arc::new(v))))
            .collect();
        RangeServer::start_with(map, "127.0.0.1:0")
    }

    /// Serves the files of directory `root` (URL path `/NAME` → `root/NAME`) on `addr`.
    pub fn serve_dir(root: PathBuf, addr: &str) -> RangeServer {
        let mut map = HashMap::new();
        map.insert(String::new(), Source::Dir(root));
        RangeServer::start_with(map, addr)
    }

    fn start_with(files: HashMap<String, Source>, addr: &str) -> RangeServer {
        let listener = TcpListener::bind(addr).expect("bind the test server");
        let addr = listener.local_addr().expect("local address");
        let faults = Arc::new(Faults::default());
        let counters = Arc::new(Counters::default());
        let stop = Arc::new(AtomicBool::new(false));
        let files = Arc::new(Mutex::new(files));
        {
            let (faults, counters, stop) = (faults.clone(), counters.clone(), stop.clone());
            std::thread::spawn(move || {
                for conn in listener.incoming() {
                    if stop.load(Ordering::Relaxed) {
                        return;
                    }
                    let Ok(conn) = conn else { continue };
                    let (faults, counters, files) =
                        (faults.clone(), counters.clone(), files.clone());
                    std::thread::spawn(move || {
                        let _ = serve(conn, &files, &faults, &counters);
                    });
                }
            });
        }
        RangeServer {
            addr,
            faults,
            counters,
            stop,
        }
    }

    /// `http://127.0.0.1:PORT` + `path`.
    pub fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for RangeServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // Wake the accept loop so that it sees the flag.
        let _ = TcpStream::connect(self.addr);
    }
}

#[derive(Debug)]
enum Source {
    Mem(Arc<Vec<u8>>),
    Dir(PathBuf),
}

/// A file being served: bytes in memory, or a file read with positioned reads.
#[derive(Clone, Debug)]
enum Body {
    Mem(Arc<Vec<u8>>),
    File(Arc<std::fs::File>, u64),
}

impl Body {
    fn len(&self) -> u64 {
        match self {
            Body::Mem(b) => b.len() as u64,
            Body::File(_, n) => *n,
        }
    }
    fn range(&self, a: u64, b: u64) -> std::io::Result<Vec<u8>> {
        match self {
            Body::Mem(m) => Ok(m[a as usize..b as usize].to_vec()),
            Body::File(f, _) => {
                use std::os::unix::fs::FileExt;
                let mut v = vec![0u8; (b - a) as usize];
                f.read_exact_at(&mut v, a)?;
                Ok(v)
            }
        }
    }
}

fn lookup(files: &Mutex<HashMap<String, Source>>, path: &str) -> Option<Body> {
    let files = files.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(Source::Mem(b)) = files.get(path) {
        return Some(Body::Mem(b.clone()));
    }
    if let Some(Source::Dir(root)) = files.get("") {
        let name = path.trim_start_matches('/');
        if name.is_empty() || name.contains("..") {
            return None;
        }
        let f = std::fs::File::open(root.join(name)).ok()?;
        let m = f.metadata().ok()?;
        if !m.is_file() {
            return None;
        }
        let n = m.len();
        return Some(Body::File(Arc::new(f), n));
    }
    None
}

fn serve(
    conn: TcpStream,
    files: &Mutex<HashMap<String, Source>>,
    faults: &Faults,
    counters: &Counters,
) -> std::io::Result<()> {
    conn.set_nodelay(true)?;
    let mut reader = BufReader::new(conn.try_clone()?);
    let mut out = conn;
    // The file last asked for, kept open for the connection's next requests.
    let mut cache: Option<(String, Body)> = None;
    loop {
        let mut line = String::new();
        if reader.read_line(&mut line)? == 0 {
            return Ok(());
        }
        let mut parts = line.split_whitespace();
        let method = parts.next().unwrap_or("").to_string();
        let path = parts.next().unwrap_or("").to_string();
        let mut range: Option<Range> = None;
        loop {
            let mut h = String::new();
            if reader.read_line(&mut h)? == 0 {
                return Ok(());
            }
            let h = h.trim_end();
            if h.is_empty() {
                break;
            }
            if let Some((k, v)) = h.split_once(':') {
                if k.trim().eq_ignore_ascii_case("range") {
                    range = Range::parse(v);
                }
            }
        }
        // Counted before answering: the client may look at the count as soon as it has the
        // answer.
        counters.requests.fetch_add(1, Ordering::SeqCst);
        let now = counters.in_flight.fetch_add(1, Ordering::SeqCst) + 1;
        counters.max_in_flight.fetch_max(now, Ordering::SeqCst);
        let r = answer(
            &mut out, &method, &path, range, files, faults, counters, &mut cache,
        );
        counters.in_flight.fetch_sub(1, Ordering::SeqCst);
        if !r? {
            return Ok(());
        }
    }
}

/// A `Range: bytes=…` header's one range.
#[derive(Clone, Copy, Debug)]
enum Range {
    /// `A-B`.
    Span(u64, u64),
    /// `A-`: from A to the end.
    From(u64),
    /// `-N`: the last N bytes.
    Last(u64),
}

impl Range {
    fn parse(v: &str) -> Option<Range> {
        let (a, b) = v.trim().strip_prefix("bytes=")?.split_once('-')?;
        match (a.trim(), b.trim()) {
            ("", n) => Some(Range::Last(n.parse().ok()?)),
            (a, "") => Some(Range::From(a.parse().ok()?)),
            (a, b) => Some(Range::Span(a.parse().ok()?, b.parse().ok()?)),
        }
    }

    /// The first and last byte of a file of `total` bytes it names, when it names any.
    fn resolve(self, total: u64) -> Option<(u64, u64)> {
        let (a, b) = match self {
            Range::Span(a, b) => (a, b.min(total.checked_sub(1)?)),
            Range::From(a) => (a, total.checked_sub(1)?),
            Range::Last(0) => return None,
            Range::Last(n) => (total.saturating_sub(n), total.checked_sub(1)?),
        };
        (a <= b && a < total).then_some((a, b))
    }
}

fn take(c: &AtomicU32) -> bool {
    c.fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| n.checked_sub(1))
        .is_ok()
}

/// Answers one request; `Ok(false)` when the connection is to be closed.
#[allow(clippy::too_many_arguments)]
fn answer(
    out: &mut TcpStream,
    method: &str,
    path: &str,
    range: Option<Range>,
    files: &Mutex<HashMap<String, Source>>,
    faults: &Faults,
    counters: &Counters,
    cache: &mut Option<(String, Body)>,
) -> std::io::Result<bool> {
    let latency = faults.latency_us.load(Ordering::Relaxed);
    if latency > 0 {
        std::thread::sleep(Duration::from_micros(latency));
    }
    let empty = |out: &mut TcpStream, status: &str| -> std::io::Result<bool> {
        write!(out, "HTTP/1.1 {status}\r\nContent-Length: 0\r\n\r\n")?;
        Ok(true)
    };
    let fixed = faults.status.load(Ordering::Relaxed);
    if fixed != 0 {
        return empty(out, &format!("{fixed} Fixed"));
    }
    if take(&faults.fail_next) {
        return empty(out, "503 Service Unavailable");
    }
    if method != "GET" {
        return empty(out, "405 Method Not Allowed");
    }
    let body = match cache {
        Some((p, b)) if p == path => b.clone(),
        _ => match lookup(files, path) {
            Some(b) => {
                *cache = Some((path.to_string(), b.clone()));
                b
            }
            None => return empty(out, "404 Not Found"),
        },
    };
    let total = body.len();
    let (status, a, b) = match range {
        Some(_) if faults.ignore_range.load(Ordering::Relaxed) => ("200 OK", 0, total),
        Some(r) if r.resolve(total).is_some() => {
            let (a, b) = r.resolve(total).unwrap_or((0, 0));
            ("206 Partial Content", a, b + 1)
        }
        Some(_) => {
            write!(
                out,
                "HTTP/1.1 416 Range Not Satisfiable\r\nContent-Range: bytes */{total}\r\n\
                 Content-Length: 0\r\n\r\n"
            )?;
            return Ok(true);
        }
        None => ("200 OK", 0, total),
    };
    let mut head = format!("HTTP/1.1 {status}\r\nContent-Length: {}\r\n", b - a);
    if status.starts_with("206") && !faults.no_content_range.load(Ordering::Relaxed) {
        head += &format!("Content-Range: bytes {a}-{}/{total}\r\n", b - 1);
    }
    head += "\r\n";
    out.write_all(head.as_bytes())?;
    let bytes = &body.range(a, b)?;
    if take(&faults.cut_next) {
        out.write_all(&bytes[..bytes.len() / 2])?;
        out.flush()?;
        let _ = out.shutdown(std::net::Shutdown::Both);
        return Ok(false);
    }
    out.write_all(bytes)?;
    counters
        .bytes
        .fetch_add(bytes.len() as u64, Ordering::Relaxed);
    Ok(true)
}
