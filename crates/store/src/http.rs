//! A store read over HTTP with range requests (`render http://HOST:PORT/path/store.bcs`).
//!
//! [`HttpStorage`] is a [`Storage`] whose every read is one `GET` with a `Range: bytes=a-b`
//! header, answered `206 Partial Content` with a matching `Content-Range`. It is shared by the
//! prefetcher's reader threads, each of which has its own request in flight (the `ureq` agent
//! keeps a pool of connections). Timeouts, dropped connections, bodies cut short and `5xx`
//! answers are retried with exponential backoff; a `4xx` answer and a server that ignores
//! `Range` (`200 OK`, or `206` without a usable `Content-Range`) are errors at once, with one
//! line saying so. The store's checksums are verified on these bytes exactly as on a file's.
//! Only `http://` is supported (no TLS in this build).

use std::io::{self, Read};
use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::storage::Storage;

/// How [`HttpStorage`] talks to the server.
#[derive(Clone, Debug, PartialEq)]
pub struct HttpOptions {
    /// Limit on one request, from connecting to the last body byte.
    pub timeout: Duration,
    /// Further tries after a failed request that may succeed when repeated (timeout, dropped
    /// connection, body cut short, `5xx`).
    pub retries: u32,
    /// Wait before the first retry; each later retry waits twice as long as the one before.
    pub backoff: Duration,
    /// Connections kept open to the server for reuse (at least the readers in flight).
    pub connections: usize,
}

impl Default for HttpOptions {
    fn default() -> Self {
        HttpOptions {
            timeout: Duration::from_secs(30),
            retries: 4,
            backoff: Duration::from_millis(100),
            connections: 64,
        }
    }
}

/// Bytes of a store on an HTTP server, read with range requests. Thread-safe: concurrent
/// [`Storage::read_exact_at`] calls are concurrent requests.
#[derive(Debug)]
pub struct HttpStorage {
    url: String,
    name: PathBuf,
    agent: ureq::Agent,
    opts: HttpOptions,
    len: u64,
}

/// Whether `s` names a store on an HTTP server (`http://` or `https://`).
pub fn is_url(s: &str) -> bool {
    let l = s.get(..8).unwrap_or(s).to_ascii_lowercase();
    l.starts_with("http://") || l.starts_with("https://")
}

/// What went wrong with one request: worth another try or not.
enum Failure {
    Retry(String),
    Fatal(io::Error),
}

fn fatal(kind: io::ErrorKind, what: String) -> Failure {
    Failure::Fatal(io::Error::new(kind, what))
}

impl HttpStorage {
    /// Connects to the store at `url` with default options: asks for its first byte to learn
    /// its length and that the server answers range requests.
    pub fn open(url: &str) -> io::Result<HttpStorage> {
        HttpStorage::open_with(url, HttpOptions::default())
    }

    /// [`HttpStorage::open`] with `opts`.
    pub fn open_with(url: &str, opts: HttpOptions) -> io::Result<HttpStorage> {
        if !url.to_ascii_lowercase().starts_with("http://") {
            return Err(io::Error::new(
                io::ErrorKind::Unsupported,
                "only http:// URLs are supported (this build has no TLS for https://)",
            ));
        }
        let config = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(opts.timeout))
            .max_idle_connections(opts.connections.max(1))
            .max_idle_connections_per_host(opts.connections.max(1))
            .build();
        let mut s = HttpStorage {
            url: url.to_string(),
            name: PathBuf::from(url),
            agent: ureq::Agent::new_with_config(config),
            opts,
            len: 0,
        };
        let mut first = [0u8; 1];
        s.len = s.with_retries(0, 1, |s| s.request(0, &mut first))?;
        Ok(s)
    }

    /// The URL read.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Runs `f` until it succeeds, fails for good, or the retries are spent.
    fn with_retries<T>(
        &self,
        offset: u64,
        len: usize,
        mut f: impl FnMut(&HttpStorage) -> Result<T, Failure>,
    ) -> io::Result<T> {
        let mut wait = self.opts.backoff;
        let mut tries = 0u32;
        loop {
            match f(self) {
                Ok(v) => return Ok(v),
                Err(Failure::Fatal(e)) => return Err(e),
                Err(Failure::Retry(what)) => {
                    if tries >= self.opts.retries {
                        let end = offset + (len as u64).max(1) - 1;
                        return Err(io::Error::other(format!(
                            "bytes {offset}-{end}: {what} ({} tr{})",
                            tries + 1,
                            if tries == 0 { "y" } else { "ies" }
                        )));
                    }
                    std::thread::sleep(wait);
                    wait = wait.saturating_mul(2);
                    tries += 1;
                }
            }
        }
    }

    /// One range request for `buf.len()` bytes at `offset` (at least one); fills `buf` and
    /// returns the resource's total length from `Content-Range`.
    fn request(&self, offset: u64, buf: &mut [u8]) -> Result<u64, Failure> {
        let end = offset + buf.len() as u64 - 1;
        let resp = self
            .agent
            .get(&self.url)
            .header("Range", format!("bytes={offset}-{end}"))
            .call();
        let mut resp = match resp {
            Ok(r) => r,
            Err(e) => return Err(classify(e)),
        };
        let status = resp.status();
        let code = status.as_u16();
        let reason = status.canonical_reason().unwrap_or("");
        if status.is_server_error() || code == 429 || code == 408 {
            return Err(Failure::Retry(format!("HTTP {code} {reason}")));
        }
        if code == 416 {
            return Err(fatal(
                io::ErrorKind::UnexpectedEof,
                format!("bytes {offset}-{end}: HTTP 416 Range Not Satisfiable (read past the end)"),
            ));
        }
        if status.is_client_error() {
            let kind = match code {
                404 | 410 => io::ErrorKind::NotFound,
                401 | 403 => io::ErrorKind::PermissionDenied,
                _ => io::ErrorKind::Other,
            };
            return Err(fatal(kind, format!("HTTP {code} {reason}")));
        }
        if code == 200 {
            return Err(fatal(
                io::ErrorKind::Unsupported,
                "the server does not support range requests (it answered 200 OK, not 206 \
                 Partial Content)"
                    .into(),
            ));
        }
        if code != 206 {
            return Err(fatal(
                io::ErrorKind::Other,
                format!("HTTP {code} {reason} (expected 206 Partial Content)"),
            ));
        }
        let cr = resp
            .headers()
            .get("content-range")
            .and_then(|v| v.to_str().ok())
            .map(str::to_string);
        let Some(cr) = cr else {
            return Err(fatal(
                io::ErrorKind::Unsupported,
                "the server does not support range requests (206 without Content-Range)".into(),
            ));
        };
        let Some((a, b, total)) = parse_content_range(&cr) else {
            return Err(fatal(
                io::ErrorKind::InvalidData,
                format!("unusable Content-Range `{cr}` (expected bytes A-B/LENGTH)"),
            ));
        };
        if a != offset || b != end {
            return Err(fatal(
                io::ErrorKind::InvalidData,
                format!("asked for bytes {offset}-{end}, the server sent {a}-{b} (Content-Range `{cr}`)"),
            ));
        }
        let mut body = resp.body_mut().as_reader();
        if let Err(e) = body.read_exact(buf) {
            return Err(Failure::Retry(format!("body cut short ({e})")));
        }
        Ok(total)
    }
}

fn classify(e: ureq::Error) -> Failure {
    match e {
        ureq::Error::Timeout(t) => Failure::Retry(format!("timed out ({t})")),
        ureq::Error::Io(e) => Failure::Retry(format!("connection failed ({e})")),
        ureq::Error::ConnectionFailed => Failure::Retry("connection failed".into()),
        ureq::Error::Protocol(p) => Failure::Retry(format!("bad HTTP answer ({p})")),
        ureq::Error::HostNotFound => fatal(io::ErrorKind::NotFound, "host not found".into()),
        e => fatal(io::ErrorKind::Other, e.to_string()),
    }
}

/// `bytes A-B/LENGTH` → `(A, B, LENGTH)` with `A ≤ B < LENGTH` (a `Content-Range` header;
/// also what the in-place OME-Zarr reader's HTTP store checks its answers with).
pub fn parse_content_range(s: &str) -> Option<(u64, u64, u64)> {
    let rest = s.trim().strip_prefix("bytes")?.trim_start();
    let (range, total) = rest.split_once('/')?;
    let (a, b) = range.split_once('-')?;
    let (a, b, t): (u64, u64, u64) = (
        a.trim().parse().ok()?,
        b.trim().parse().ok()?,
        total.trim().parse().ok()?,
    );
    (a <= b && b < t).then_some((a, b, t))
}

impl Storage for HttpStorage {
    fn name(&self) -> &Path {
        &self.name
    }
    fn len(&self) -> io::Result<u64> {
        Ok(self.len)
    }
    fn read_exact_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        if buf.is_empty() {
            return Ok(());
        }
        match offset.checked_add(buf.len() as u64) {
            Some(end) if end <= self.len => {}
            _ => {
                return Err(io::Error::new(
                    io::ErrorKind::UnexpectedEof,
                    format!(
                        "bytes {offset}..+{} lie past the end ({} bytes)",
                        buf.len(),
                        self.len
                    ),
                ))
            }
        }
        let len = buf.len();
        let total = self.with_retries(offset, len, |s| s.request(offset, buf))?;
        if total != self.len {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!(
                    "the resource changed length while being read ({} bytes, then {total})",
                    self.len
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn content_ranges_parse_and_refuse() {
        assert_eq!(parse_content_range("bytes 0-0/10"), Some((0, 0, 10)));
        assert_eq!(parse_content_range("bytes 5-9/10"), Some((5, 9, 10)));
        for bad in [
            "bytes 5-9/*",
            "bytes */10",
            "bytes 9-5/10",
            "bytes 0-10/10",
            "items 0-1/2",
        ] {
            assert_eq!(parse_content_range(bad), None, "{bad}");
        }
    }

    #[test]
    fn urls_are_told_from_paths() {
        assert!(is_url("http://127.0.0.1:8000/a.bcs"));
        assert!(is_url("HTTPS://x/a.bcs"));
        assert!(!is_url("a.bcs"));
        assert!(!is_url("./http:/a.bcs"));
        let e = HttpStorage::open("https://127.0.0.1:1/a.bcs").unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::Unsupported);
    }
}
