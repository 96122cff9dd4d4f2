//! Where a recording goes: an `.rrd` file, a gRPC URL, or a spawned viewer.

use std::path::PathBuf;
use std::time::Duration;

use rerun::{RecordingStream, RecordingStreamBuilder};

/// A Rerun destination, as given to `--rerun`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunSink {
    /// Save to an `.rrd` file.
    File(PathBuf),
    /// Stream to a running viewer or server, e.g. `rerun+http://127.0.0.1:9876/proxy`.
    Grpc(String),
    /// Start the `rerun` viewer from PATH and stream to it.
    Spawn,
    /// One `.rrd` file shared by many recordings (sweeps).
    Shared(SharedFile),
}

impl RerunSink {
    /// Whether it writes a file (one of its own, or one shared by many recordings).
    pub fn is_file(&self) -> bool {
        matches!(self, Self::File(_) | Self::Shared(_))
    }
}

/// An `.rrd` file that many recordings write to; the footer is written when the last handle
/// drops.
#[derive(Clone)]
pub struct SharedFile(pub std::sync::Arc<rerun::sink::FileSink>);

impl SharedFile {
    /// Create (truncate) the file.
    pub fn create(path: &std::path::Path) -> Result<Self, String> {
        rerun::sink::FileSink::new(path)
            .map(|f| Self(std::sync::Arc::new(f)))
            .map_err(|e| format!("cannot write the Rerun file {}: {e}", path.display()))
    }
}

impl std::fmt::Debug for SharedFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SharedFile")
    }
}

impl PartialEq for SharedFile {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Eq for SharedFile {}

impl rerun::sink::LogSink for SharedFile {
    fn send(&self, msg: rerun::log::LogMsg) {
        rerun::sink::LogSink::send(&*self.0, msg);
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), rerun::sink::SinkFlushError> {
        rerun::sink::LogSink::flush_blocking(&*self.0, timeout.min(FILE_FLUSH_TIMEOUT))
    }

    fn defers_finalization_to_shutdown(&self) -> bool {
        true
    }
}

/// The `HOST:PORT` of a `rerun+http://HOST:PORT/...` (or `rerun+https://`) URL; `None` for
/// another scheme.
pub fn grpc_authority(url: &str) -> Option<&str> {
    let rest = url
        .strip_prefix("rerun+http://")
        .or_else(|| url.strip_prefix("rerun+https://"))?;
    rest.split('/').next()
}

impl std::str::FromStr for RerunSink {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s == "spawn" {
            Ok(Self::Spawn)
        } else if let Some(authority) = grpc_authority(s) {
            // HOST:PORT, HOST, [IPv6]:PORT or [IPv6].
            let (host, port) = match authority.strip_prefix('[') {
                Some(v6) => match v6.split_once(']') {
                    Some((h, tail)) => (h, tail.strip_prefix(':')),
                    None => ("", None),
                },
                None => match authority.rsplit_once(':') {
                    Some((h, p)) => (h, Some(p)),
                    None => (authority, None),
                },
            };
            if host.is_empty() {
                return Err(format!(
                    "expected a host in rerun+http://HOST:PORT/proxy, got `{s}`"
                ));
            }
            if let Some(p) = port
                && !p.parse::<u16>().is_ok_and(|p| p > 0)
            {
                return Err(format!(
                    "expected a port 1-65535 in rerun+http://HOST:PORT/proxy, got `{p}` in `{s}`"
                ));
            }
            Ok(Self::Grpc(s.to_string()))
        } else if s.ends_with(".rrd") {
            Ok(Self::File(PathBuf::from(s)))
        } else {
            Err(format!(
                "expected a path ending in .rrd, a rerun+http://HOST:PORT/proxy URL, or `spawn`; got `{s}`"
            ))
        }
    }
}

/// How long a gRPC sink may take to deliver the last data before the run gives up on it.
pub const GRPC_FLUSH_TIMEOUT: Duration = Duration::from_secs(3);

/// How long a file sink may take to write what it holds: a recording of a run is megabytes,
/// written in milliseconds. Its writer stops at the first failed write (a full disk), and a
/// flush asked of it then could wait for ever: past this, the file is given up.
pub const FILE_FLUSH_TIMEOUT: Duration = Duration::from_secs(30);

/// `blueprint` with the blueprint and selection panels collapsed and `time` as the time panel:
/// the views take the window.
pub fn with_panels_collapsed(
    blueprint: rerun::blueprint::Blueprint,
    time: rerun::blueprint::TimePanel,
) -> rerun::blueprint::Blueprint {
    use rerun::blueprint::components::PanelState;
    use rerun::blueprint::{BlueprintPanel, SelectionPanel};
    blueprint
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(time)
}

/// Open a recording stream for one run. `blueprint` becomes the recording's default layout.
pub fn open_stream(
    sink: &RerunSink,
    recording_id: &str,
    recording_name: &str,
    blueprint: rerun::blueprint::Blueprint,
) -> Result<RecordingStream, String> {
    let builder = RecordingStreamBuilder::new("fcr")
        .recording_id(recording_id)
        .send_properties(true)
        .recording_name(recording_name)
        .with_blueprint(blueprint);
    let rec = match sink {
        RerunSink::File(path) => builder
            .save(path)
            .map_err(|e| format!("cannot write the Rerun file {}: {e}", path.display()))?,
        RerunSink::Grpc(url) => builder
            .connect_grpc_opts(url.clone())
            .map_err(|e| format!("cannot stream to {url}: {e}"))?,
        RerunSink::Shared(file) => builder
            .set_sinks(vec![Box::new(file.clone()) as Box<dyn rerun::sink::LogSink>])
            .map_err(|e| format!("cannot write to the shared Rerun file: {e}"))?,
        RerunSink::Spawn => builder.spawn().map_err(|e| {
            format!(
                "cannot start the Rerun viewer ({e}). Install it with `python3 -m pip install rerun-sdk==0.36.3` \
                 (it puts `rerun` on PATH), or save to a file with `--rerun FILE.rrd`"
            )
        })?,
    };
    // Recordings are a function of the simulation only: no wall-clock timeline.
    rec.set_log_time_enabled(false);
    Ok(rec)
}

/// Deliver everything a stream holds: a file sink blocks until written, a gRPC one gets at most
/// [`GRPC_FLUSH_TIMEOUT`].
pub fn finish_stream(rec: &RecordingStream, sink: &RerunSink) -> Result<(), String> {
    match sink {
        RerunSink::File(_) | RerunSink::Shared(_) => rec
            .flush_with_timeout(FILE_FLUSH_TIMEOUT)
            .map_err(|e| e.to_string()),
        _ => rec
            .flush_with_timeout(GRPC_FLUSH_TIMEOUT)
            .map_err(|e| e.to_string()),
    }
}
