//! The HTTP side: routes, the token check on every request, the page's assets, the
//! WebSocket upgrade with its limits, start and clean shutdown.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use axum::body::Body;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use brickcast_exec::{Renderer, SessionOptions};
use brickcast_store::{FileStorage, MmapChoice, Storage, Store};
use tokio::sync::{watch, Semaphore};

use crate::app::{App, Limits, Served};
use crate::error::ServerError;
use crate::frames::Service;
use crate::presets::{absolute, presets};
use crate::protocol::{StoreFacts, MAX_SIDE};
use crate::token::Token;

const INDEX_HTML: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const STYLE_CSS: &str = include_str!("../assets/style.css");

/// What `brickcast serve` was asked for.
#[derive(Clone, Debug)]
pub struct ServeOptions {
    /// The stores, served by their index in this list.
    pub stores: Vec<PathBuf>,
    /// Transfer-function files offered as presets besides the named maps; the first is the
    /// page's initial choice.
    pub transfer_files: Vec<PathBuf>,
    pub bind: IpAddr,
    /// 0: any free port.
    pub port: u16,
    /// Memory and threads of each store's renderer (`supersede` is ignored: clients must not
    /// cancel each other, so each client's own requests are cancelled per client).
    pub session: SessionOptions,
    pub limits: Limits,
    /// The token; `None` draws a random one.
    pub token: Option<Token>,
    /// Whether the stores may be memory-mapped ([`MmapChoice::never`] by default; see
    /// [`MmapChoice::auto`] for the promise that setting it makes).
    pub mmap: MmapChoice,
    /// Which level, channel and time point of the OME-Zarr images served (read in place).
    pub image: brickcast_request::InputOptions,
    /// Renders every frame in place of the stores' renderers (`mpirun -n N brickcast serve`:
    /// the ranks of the job), or `None`: each store's renderer renders its frames. The stores
    /// are still opened here (their headers, levels and ranges answer the clients).
    pub service: Option<Service>,
}

impl Default for ServeOptions {
    fn default() -> Self {
        ServeOptions {
            stores: Vec::new(),
            transfer_files: Vec::new(),
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
            port: 0,
            session: SessionOptions::default(),
            limits: Limits::default(),
            token: None,
            mmap: MmapChoice::never(),
            image: brickcast_request::InputOptions::default(),
            service: None,
        }
    }
}

/// A running server.
pub struct Server {
    addr: SocketAddr,
    token: Token,
    app: Arc<App>,
    stop: watch::Sender<bool>,
    task: tokio::task::JoinHandle<std::io::Result<()>>,
}

impl std::fmt::Debug for Server {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Server")
            .field("addr", &self.addr)
            .finish_non_exhaustive()
    }
}

fn open_store(
    path: &std::path::Path,
    session: &SessionOptions,
    index: usize,
    mmap: MmapChoice,
    image: &brickcast_request::InputOptions,
) -> Result<Served, ServerError> {
    let url = path.to_str().is_some_and(brickcast_store::is_url);
    let store: Store<Box<dyn Storage>> = if brickcast_request::is_in_place(path) || url {
        // An OME-Zarr image (local or remote) read in place, or a store over HTTP.
        let io = brickcast_exec::IoOptions::default();
        let write = brickcast_store::WriteOptions::default();
        brickcast_request::open_input(path, image, write, &io)
            .map_err(|source| ServerError::Renderer {
                path: path.to_path_buf(),
                source,
            })?
            .0
    } else if path.is_dir() {
        return Err(ServerError::NotAStore {
            path: path.to_path_buf(),
            what: format!(
                "is a directory but not an OME-Zarr image: serve renders store files and \
                 OME-Zarr images; convert the volume first (brickcast convert {} -o NAME.bcs)",
                path.display()
            ),
        });
    } else {
        let storage = FileStorage::open_with(path, mmap).map_err(|e| ServerError::Store {
            path: path.to_path_buf(),
            source: brickcast_store::StoreError::Io {
                path: path.to_path_buf(),
                source: e,
            },
        })?;
        let storage: Box<dyn Storage> = Box::new(storage);
        Store::from_storage(storage).map_err(|source| ServerError::Store {
            path: path.to_path_buf(),
            source,
        })?
    };
    // The histogram under the range sliders and the automatic range they start at: the
    // request layer's, as `render` without `--tf-range` uses it.
    let hints = brickcast_request::range_hints(path, image);
    let defaults = brickcast_request::StoreDefaults::of(&store, &hints).map_err(|source| {
        ServerError::Store {
            path: path.to_path_buf(),
            source,
        }
    })?;
    let d = defaults.summary();
    let h = store.header().clone();
    let levels: Vec<serde_json::Value> = store
        .levels()
        .iter()
        .map(|l| serde_json::json!({"level": l.level, "dims": l.dims, "spacing": l.spacing}))
        .collect();
    let extent: Vec<f64> = (0..3)
        .map(|a| (h.dims[a] - 1) as f64 * h.spacing[a])
        .collect();
    let info = serde_json::json!({
        "index": index,
        "name": path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        "dims": h.dims,
        "spacing": h.spacing,
        "extent": extent,
        "voxel_type": h.voxel_type.name(),
        "halo": h.halo,
        "value_range": [h.value_min, h.value_max],
        "histogram_range": d.histogram_range,
        "histogram": d.histogram,
        "auto_range": d.tf_range,
        "auto_preset": d.tf_preset,
        "auto_reason": d.tf_reason,
        "levels": levels,
        "channels": store.channels(),
        "channel_ranges": (0..store.channels())
            .map(|c| {
                let (lo, hi) = store.channel_range(c);
                [lo, hi]
            })
            .collect::<Vec<_>>(),
    });
    let facts = StoreFacts {
        path: absolute(path),
        levels: store.level_count(),
        halo: h.halo,
        channels: store.channels(),
    };
    let session = SessionOptions {
        supersede: false,
        ..session.clone()
    };
    let renderer = Renderer::new(store, session).map_err(|source| ServerError::Renderer {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(Served {
        renderer,
        facts,
        info,
    })
}

impl Server {
    /// Opens every store (one renderer each), binds and starts serving.
    pub async fn start(opts: ServeOptions) -> Result<Server, ServerError> {
        if opts.stores.is_empty() {
            return Err(ServerError::NoStores);
        }
        let token = match &opts.token {
            Some(t) => t.clone(),
            None => Token::random()?,
        };
        let o = opts.clone();
        let (stores, presets) = tokio::task::spawn_blocking(move || {
            let stores = o
                .stores
                .iter()
                .enumerate()
                .map(|(i, p)| open_store(p, &o.session, i, o.mmap, &o.image))
                .collect::<Result<Vec<_>, _>>()?;
            Ok::<_, ServerError>((stores, presets(&o.transfer_files)?))
        })
        .await
        .map_err(|e| ServerError::Io(std::io::Error::other(e)))??;
        let hello = serde_json::json!({
            "type": "hello",
            "protocol": 1,
            "stores": stores.iter().map(|s| s.info.clone()).collect::<Vec<_>>(),
            "presets": presets.iter().map(|p| serde_json::json!({"name": p.name, "range": p.range})).collect::<Vec<_>>(),
            "initial_preset": (!opts.transfer_files.is_empty())
                .then(|| presets.get(brickcast_render::NAMED_MAPS.len()).map(|p| p.name.clone()))
                .flatten(),
            "limits": {"max_side": MAX_SIDE, "max_message": opts.limits.max_message, "rate": opts.limits.rate},
        })
        .to_string();
        let addr = SocketAddr::new(opts.bind, opts.port);
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|source| ServerError::Bind { addr, source })?;
        let addr = listener.local_addr()?;
        let (stop, shutdown) = watch::channel(false);
        let app = Arc::new(App {
            token: token.clone(),
            facts: stores.iter().map(|s| s.facts.clone()).collect(),
            stores,
            presets,
            limits: opts.limits.clone(),
            clients: Arc::new(Semaphore::new(opts.limits.max_clients)),
            shutdown: shutdown.clone(),
            hello,
            service: opts.service.clone(),
        });
        let router = Router::new()
            .route("/", get(index))
            .route("/app.js", get(app_js))
            .route("/style.css", get(style_css))
            .route("/ws", get(ws))
            .fallback(not_found)
            .layer(middleware::from_fn_with_state(app.clone(), authorise))
            .with_state(app.clone());
        let mut down = shutdown;
        let task = tokio::spawn(async move {
            axum::serve(listener, router)
                .with_graceful_shutdown(async move {
                    let _ = down.wait_for(|s| *s).await;
                })
                .await
        });
        Ok(Server {
            addr,
            token,
            app,
            stop,
            task,
        })
    }

    /// The address listened on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The token.
    pub fn token(&self) -> &Token {
        &self.token
    }

    /// The URL to open: the page, with the token.
    pub fn url(&self) -> String {
        format!("http://{}/?token={}", self.addr, self.token.as_str())
    }

    /// Stops accepting, closes every WebSocket (code 1001) after cancelling its frames, waits
    /// for the connections to end (at most `grace`), and drops the renderers (their threads
    /// are joined).
    pub async fn shutdown(self, grace: Duration) -> Result<(), ServerError> {
        let _ = self.stop.send(true);
        let max = self.app.limits.max_clients as u32;
        let clients = self.app.clients.clone();
        let all_closed = async move {
            // Every session holds one permit until it has ended.
            let _ = clients.acquire_many(max).await;
        };
        let _ = tokio::time::timeout(grace, all_closed).await;
        let served = tokio::time::timeout(grace, self.task).await;
        let app = self.app;
        // Renderers join their threads when dropped: not on the runtime's threads.
        tokio::task::spawn_blocking(move || drop(app))
            .await
            .map_err(|e| ServerError::Io(std::io::Error::other(e)))?;
        match served {
            Ok(Ok(r)) => r.map_err(ServerError::Io),
            Ok(Err(e)) => Err(ServerError::Io(std::io::Error::other(e))),
            Err(_) => Ok(()),
        }
    }
}

/// Starts the server on a runtime of its own, calls `ready` with it, serves until `stop`
/// returns true (polled every 50 ms), then shuts down cleanly. For the command line.
pub fn run(
    opts: ServeOptions,
    ready: impl FnOnce(&Server),
    stop: impl Fn() -> bool,
) -> Result<(), ServerError> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("brickcast-serve")
        .enable_all()
        .build()?;
    rt.block_on(async {
        let server = Server::start(opts).await?;
        ready(&server);
        while !stop() {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        server.shutdown(Duration::from_secs(5)).await
    })
}

/// The `token` parameter of a query string.
fn query_token(query: Option<&str>) -> Option<&str> {
    query?.split('&').find_map(|kv| kv.strip_prefix("token="))
}

fn status(code: StatusCode) -> Response {
    let mut r = (code, Body::empty()).into_response();
    r.headers_mut()
        .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    r
}

/// Every request: no token → 401, a wrong one → 403, both without a body. Responses carry
/// no-store, no-referrer (the URL holds the token) and a content security policy.
async fn authorise(State(app): State<Arc<App>>, req: Request, next: Next) -> Response {
    match query_token(req.uri().query()) {
        None => return status(StatusCode::UNAUTHORIZED),
        Some(t) if !app.token.matches(t) => return status(StatusCode::FORBIDDEN),
        Some(_) => {}
    }
    let mut r = next.run(req).await;
    let h = r.headers_mut();
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(
            "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'",
        ),
    );
    r
}

fn asset(kind: &'static str, body: String) -> Response {
    ([(header::CONTENT_TYPE, kind)], body).into_response()
}

async fn index(State(app): State<Arc<App>>) -> Response {
    asset(
        "text/html; charset=utf-8",
        INDEX_HTML.replace("{{TOKEN}}", app.token.as_str()),
    )
}

async fn app_js() -> Response {
    asset("text/javascript; charset=utf-8", APP_JS.to_string())
}

async fn style_css() -> Response {
    asset("text/css; charset=utf-8", STYLE_CSS.to_string())
}

async fn not_found() -> Response {
    status(StatusCode::NOT_FOUND)
}

/// Whether a browser's `Origin` (when sent) names the host the request was sent to, over
/// `http` or — behind a TLS-terminating reverse proxy that passes `Host` on — `https`: a page
/// of another site cannot open the viewer's socket even if it learnt the token.
fn same_origin(headers: &HeaderMap) -> bool {
    let Some(origin) = headers.get(header::ORIGIN) else {
        return true;
    };
    let host = headers.get(header::HOST).and_then(|h| h.to_str().ok());
    match (origin.to_str().ok(), host) {
        (Some(o), Some(h)) => ["http://", "https://"]
            .iter()
            .any(|scheme| o.strip_prefix(scheme) == Some(h)),
        _ => false,
    }
}

async fn ws(
    State(app): State<Arc<App>>,
    headers: HeaderMap,
    upgrade: WebSocketUpgrade,
) -> Response {
    if !same_origin(&headers) {
        return status(StatusCode::FORBIDDEN);
    }
    if *app.shutdown.borrow() {
        return status(StatusCode::SERVICE_UNAVAILABLE);
    }
    let Ok(permit) = app.clients.clone().try_acquire_owned() else {
        return status(StatusCode::SERVICE_UNAVAILABLE);
    };
    let max = app.limits.max_message;
    upgrade
        .max_message_size(max)
        .max_frame_size(max)
        .on_upgrade(move |socket| crate::session::session(socket, app, permit))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_token_is_found_in_the_query_only_under_its_name() {
        assert_eq!(query_token(Some("token=abc")), Some("abc"));
        assert_eq!(query_token(Some("a=1&token=abc&b=2")), Some("abc"));
        assert_eq!(query_token(Some("xtoken=abc")), None);
        assert_eq!(query_token(None), None);
    }

    #[test]
    fn foreign_origins_are_refused() {
        let mut h = HeaderMap::new();
        h.insert(header::HOST, HeaderValue::from_static("127.0.0.1:8080"));
        assert!(same_origin(&h));
        h.insert(
            header::ORIGIN,
            HeaderValue::from_static("http://127.0.0.1:8080"),
        );
        assert!(same_origin(&h));
        // Behind an HTTPS reverse proxy that keeps the Host header.
        h.insert(
            header::ORIGIN,
            HeaderValue::from_static("https://127.0.0.1:8080"),
        );
        assert!(same_origin(&h));
        for evil in [
            "http://evil.example",
            "https://evil.example",
            "http://127.0.0.1:8080.evil.example",
            "ftp://127.0.0.1:8080",
            "null",
        ] {
            h.insert(header::ORIGIN, HeaderValue::from_static(evil));
            assert!(!same_origin(&h), "{evil}");
        }
    }
}
