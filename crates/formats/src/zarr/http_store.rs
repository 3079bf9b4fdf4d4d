//! A Zarr store read over HTTP, for images rendered in place from a URL
//! ([`ZarrBricks::open_url`](super::ZarrBricks::open_url)).
//!
//! Keys are paths under the image's URL: `GET URL/KEY` for a whole value (metadata, a chunk),
//! `GET` with `Range: bytes=A-B` (or `bytes=-N`, `bytes=A-`) for part of one (a shard's index,
//! an inner chunk), answered `206` with a matching `Content-Range`. `404` and `410` mean the
//! key does not exist — a missing chunk, which reads as the fill value. As the store crate's
//! `HttpStorage` does: timeouts, dropped connections, bodies cut short, `5xx`, `408` and `429`
//! are retried with exponential backoff ([`HttpOptions`]); any other `4xx`, and a server that
//! ignores `Range` (`200`, or `206` without a usable `Content-Range`), are errors at once;
//! every error is one line naming the URL. Sizes are bounded before anything is allocated
//! from them, as for files (`bounded.rs`): a value's length (`Content-Length`, or the total
//! of `Content-Range`) must be within its key's bound, and a body is read at most to that
//! bound. The store is shared by the renderer's reader threads: each request is its own, the
//! `ureq` agent keeping a pool of connections.

use std::io::Read;
use std::path::PathBuf;

use brickcast_store::http::{parse_content_range, HttpOptions};
use brickcast_store::InputError;
use zarrs::storage::byte_range::{ByteRange, ByteRangeIterator};
use zarrs::storage::{Bytes, MaybeBytesIterator, ReadableStorageTraits, StorageError, StoreKey};

use super::bounded::{KeyBounds, MAX_METADATA_BYTES};
use super::dataset::ChunkStore;
use super::metadata::MetaKeys;

/// A Zarr store under an HTTP URL (see the module).
pub(super) struct HttpStore {
    /// The URL of the store's root, without a trailing `/`.
    base: String,
    agent: ureq::Agent,
    opts: HttpOptions,
    bounds: KeyBounds,
}

/// What went wrong with one request: worth another try or not.
enum Failure {
    Retry(String),
    Fatal(String),
}

/// One request's answer: the body and the value's whole length (when the server says);
/// `None` for a key that does not exist.
type Answer = Option<(Vec<u8>, Option<u64>)>;

impl HttpStore {
    /// The store at `base` (an `http://` URL).
    pub(super) fn new(base: &str, opts: HttpOptions) -> Result<HttpStore, String> {
        if !base.to_ascii_lowercase().starts_with("http://") {
            return Err(
                "only http:// URLs are supported (this build has no TLS for https://)".into(),
            );
        }
        let config = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(opts.timeout))
            .max_idle_connections(opts.connections.max(1))
            .max_idle_connections_per_host(opts.connections.max(1))
            .build();
        Ok(HttpStore {
            base: base.trim_end_matches('/').to_string(),
            agent: ureq::Agent::new_with_config(config),
            opts,
            bounds: KeyBounds::default(),
        })
    }

    /// The URL of `key`.
    pub(super) fn url(&self, key: &str) -> String {
        let key = key.trim_matches('/');
        if key.is_empty() {
            self.base.clone()
        } else {
            format!("{}/{key}", self.base)
        }
    }

    /// `range` of `key` (`None`: all of it), retried as the module says. The error does not
    /// name the URL (the caller does).
    fn fetch(&self, key: &str, range: Option<ByteRange>) -> Result<Answer, String> {
        let url = self.url(key);
        let mut wait = self.opts.backoff;
        let mut tries = 0u32;
        loop {
            match self.request(&url, key, range) {
                Ok(v) => return Ok(v),
                Err(Failure::Fatal(e)) => return Err(e),
                Err(Failure::Retry(e)) => {
                    if tries >= self.opts.retries {
                        return Err(format!(
                            "{e} ({} tr{})",
                            tries + 1,
                            if tries == 0 { "y" } else { "ies" }
                        ));
                    }
                    std::thread::sleep(wait);
                    wait = wait.saturating_mul(2);
                    tries += 1;
                }
            }
        }
    }

    /// One `GET` of `url` (key `key`) for `range`.
    fn request(&self, url: &str, key: &str, range: Option<ByteRange>) -> Result<Answer, Failure> {
        let fatal = |s: String| Failure::Fatal(s);
        let header = match range {
            None | Some(ByteRange::FromStart(0, None)) => None,
            Some(ByteRange::FromStart(o, None)) => Some(format!("bytes={o}-")),
            Some(ByteRange::FromStart(o, Some(l))) => Some(format!("bytes={o}-{}", o + l - 1)),
            Some(ByteRange::Suffix(l)) => Some(format!("bytes=-{l}")),
        };
        let mut req = self.agent.get(url);
        if let Some(h) = &header {
            req = req.header("Range", h);
        }
        let mut resp = req.call().map_err(classify)?;
        let status = resp.status();
        let code = status.as_u16();
        let reason = status.canonical_reason().unwrap_or("");
        if status.is_server_error() || code == 429 || code == 408 {
            return Err(Failure::Retry(format!("HTTP {code} {reason}")));
        }
        if code == 404 || code == 410 {
            return Ok(None);
        }
        if code == 416 {
            return Err(fatal(format!(
                "{}: HTTP 416 Range Not Satisfiable (beyond the end)",
                header.unwrap_or_default()
            )));
        }
        if status.is_client_error() {
            return Err(fatal(format!("HTTP {code} {reason}")));
        }
        // How many bytes the body must hold, and the value's whole length.
        let (want, total) = match &header {
            None => {
                if code != 200 {
                    return Err(fatal(format!("HTTP {code} {reason} (expected 200 OK)")));
                }
                let n = resp.body().content_length();
                (n, n)
            }
            Some(h) => {
                if code == 200 {
                    return Err(fatal(
                        "the server does not support range requests (it answered 200 OK, not \
                         206 Partial Content)"
                            .into(),
                    ));
                }
                if code != 206 {
                    return Err(fatal(format!(
                        "HTTP {code} {reason} (expected 206 Partial Content)"
                    )));
                }
                let cr = resp
                    .headers()
                    .get("content-range")
                    .and_then(|v| v.to_str().ok())
                    .map(str::to_string)
                    .ok_or_else(|| {
                        fatal(
                            "the server does not support range requests (206 without \
                             Content-Range)"
                                .into(),
                        )
                    })?;
                let (a, b, total) = parse_content_range(&cr).ok_or_else(|| {
                    fatal(format!(
                        "unusable Content-Range `{cr}` (expected bytes A-B/LENGTH)"
                    ))
                })?;
                let ok = match range {
                    Some(ByteRange::FromStart(o, Some(l))) => a == o && b + 1 == o + l,
                    Some(ByteRange::FromStart(o, None)) => a == o && b + 1 == total,
                    Some(ByteRange::Suffix(l)) => b + 1 == total && total - a == l,
                    None => true,
                };
                if !ok {
                    return Err(fatal(format!(
                        "asked for {h}, the server sent bytes {a}-{b} of {total}"
                    )));
                }
                (Some(b - a + 1), Some(total))
            }
        };
        let most = self.bounds.of(key).map_or(MAX_METADATA_BYTES, |(_, b)| b);
        if let Some(why) = total.and_then(|t| self.bounds.refusal(key, t)) {
            return Err(fatal(why));
        }
        let limit = match want {
            Some(n) if n > most => {
                return Err(fatal(format!(
                    "{n} bytes, more than the {most} this value may hold; not read"
                )))
            }
            Some(n) => n,
            None => most,
        };
        let mut body = Vec::new();
        let read = resp
            .body_mut()
            .with_config()
            .limit(limit)
            .reader()
            .read_to_end(&mut body);
        match read {
            Ok(_) if want.is_some_and(|n| body.len() as u64 != n) => Err(Failure::Retry(format!(
                "body cut short ({} of {} bytes)",
                body.len(),
                want.unwrap_or(0)
            ))),
            Ok(_) => Ok(Some((body, total))),
            Err(e) if e.to_string().contains("larger than request limit") => Err(fatal(format!(
                "more than the {limit} bytes this value may hold; not read"
            ))),
            Err(e) => Err(Failure::Retry(format!("body cut short ({e})"))),
        }
    }
}

fn classify(e: ureq::Error) -> Failure {
    match e {
        ureq::Error::Timeout(t) => Failure::Retry(format!("timed out ({t})")),
        ureq::Error::Io(e) => Failure::Retry(format!("connection failed ({e})")),
        ureq::Error::ConnectionFailed => Failure::Retry("connection failed".into()),
        ureq::Error::Protocol(p) => Failure::Retry(format!("bad HTTP answer ({p})")),
        ureq::Error::HostNotFound => Failure::Fatal("host not found".into()),
        e => Failure::Fatal(e.to_string()),
    }
}

impl ReadableStorageTraits for HttpStore {
    fn get_partial_many<'a>(
        &'a self,
        key: &StoreKey,
        byte_ranges: ByteRangeIterator<'a>,
    ) -> Result<MaybeBytesIterator<'a>, StorageError> {
        let mut parts: Vec<Result<Bytes, StorageError>> = Vec::new();
        for r in byte_ranges {
            if matches!(r, ByteRange::FromStart(_, Some(0)) | ByteRange::Suffix(0)) {
                parts.push(Ok(Bytes::new()));
                continue;
            }
            match self.fetch(key.as_str(), Some(r)) {
                Ok(Some((b, _))) => parts.push(Ok(Bytes::from(b))),
                Ok(None) => return Ok(None),
                Err(e) => {
                    return Err(StorageError::Other(format!(
                        "{}: {e}",
                        self.url(key.as_str())
                    )))
                }
            }
        }
        Ok(Some(Box::new(parts.into_iter())))
    }

    fn size_key(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        // The length from the `Content-Range` of the value's first byte; an empty value
        // answers 416.
        match self.fetch(key.as_str(), Some(ByteRange::FromStart(0, Some(1)))) {
            Ok(None) => Ok(None),
            Ok(Some((_, total))) => Ok(total),
            Err(e) if e.contains("HTTP 416") => Ok(Some(0)),
            Err(e) => Err(StorageError::Other(format!(
                "{}: {e}",
                self.url(key.as_str())
            ))),
        }
    }

    fn supports_get_partial(&self) -> bool {
        true
    }
}

impl ChunkStore for HttpStore {
    fn bounds(&self) -> &KeyBounds {
        &self.bounds
    }
}

/// The metadata files of an image over HTTP (GET by key, at most [`MAX_METADATA_BYTES`]).
pub(super) struct HttpKeys<'a>(pub(super) &'a HttpStore);

impl MetaKeys for HttpKeys<'_> {
    fn read(&self, key: &str) -> Result<Option<Vec<u8>>, InputError> {
        match self.0.fetch(key, None) {
            Ok(v) => Ok(v.map(|(b, _)| b)),
            Err(e) => Err(InputError::Io {
                path: self.path(key),
                source: std::io::Error::other(e),
            }),
        }
    }

    fn path(&self, key: &str) -> PathBuf {
        PathBuf::from(self.0.url(key))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn content_ranges_parse_and_urls_join() {
        assert_eq!(parse_content_range("bytes 9-5/10"), None);
        let s = HttpStore::new("http://h:1/a.zarr/", HttpOptions::default()).unwrap();
        assert_eq!(s.url("0/zarr.json"), "http://h:1/a.zarr/0/zarr.json");
        assert_eq!(s.url(""), "http://h:1/a.zarr");
        assert!(HttpStore::new("https://h/a.zarr", HttpOptions::default()).is_err());
    }
}
