//! [`ChannelSpec`]: one channel of a store of several channels as a front end gives it
//! (`--channel-tf 0:green:100,900`, Python's `channels=[{"channel": 0, "color": "green",
//! "range": [100, 900]}]`, or a JSON file of such objects), and its resolution into the
//! engine's [`ChannelTransfer`] (`docs/rendering.md` § Channels).

use std::path::Path;

use brickcast_exec::ChannelTransfer;
use brickcast_render::{channel_transfer, ValueRange, CHANNEL_COLOURS, NAMED_MAPS};
use serde::{Deserialize, Serialize};

use crate::checks::check_range;
use crate::error::RequestError;
use crate::transfer_spec::TransferSpec;

/// The largest channel file `--channel-tf FILE.json` reads (a list of a few channels).
pub const MAX_CHANNEL_FILE_BYTES: u64 = 1 << 20;

/// One channel of a frame: which channel of the store, its colour (a colour name —
/// green, magenta, cyan, yellow, red, blue, white —, a named map or a transfer-function file;
/// none: the channel's default colour), its value range (none: `[min(0, vmin), vmax]` of the
/// channel's own range) and whether it is shown. A frame that lists channels shows those that
/// are on; one that lists none shows every channel in its default colour.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    pub channel: u32,
    #[serde(default)]
    pub color: Option<String>,
    #[serde(default)]
    pub range: Option<[f64; 2]>,
    #[serde(default = "shown")]
    pub on: bool,
}

fn shown() -> bool {
    true
}

impl ChannelSpec {
    /// Parses `C`, `C:off`, `C:COLOUR` or `C:COLOUR:LO,HI` (COLOUR may be empty: the default).
    pub fn parse(text: &str) -> Result<ChannelSpec, String> {
        let mut parts = text.trim().splitn(3, ':');
        let c = parts.next().unwrap_or("");
        let channel: u32 = c.trim().parse().map_err(|_| {
            format!("`{text}`: expected C[:COLOUR[:LO,HI]] or C:off with C a channel number")
        })?;
        let colour = parts.next().map(str::trim).filter(|s| !s.is_empty());
        if colour == Some("off") {
            if parts.next().is_some() {
                return Err(format!("`{text}`: `off` takes no range"));
            }
            return Ok(ChannelSpec {
                channel,
                color: None,
                range: None,
                on: false,
            });
        }
        let range = match parts.next() {
            None => None,
            Some(r) => {
                let v: Vec<&str> = r.split(',').collect();
                let nums: Option<Vec<f64>> = v.iter().map(|x| x.trim().parse().ok()).collect();
                match nums.as_deref() {
                    Some(&[lo, hi]) => Some([lo, hi]),
                    _ => return Err(format!("`{text}`: the range must be LO,HI (two numbers)")),
                }
            }
        };
        Ok(ChannelSpec {
            channel,
            color: colour.map(str::to_string),
            range,
            on: true,
        })
    }

    /// Reads a JSON file holding a list of channel objects (`[{"channel": 0, "color": "green",
    /// "range": [100, 900]}, …]`), a regular file of at most [`MAX_CHANNEL_FILE_BYTES`].
    pub fn from_file(path: &Path) -> Result<Vec<ChannelSpec>, String> {
        let shown = path.display();
        let meta = std::fs::metadata(path).map_err(|e| format!("{shown}: {e}"))?;
        if !meta.is_file() {
            return Err(format!("{shown}: not a regular file"));
        }
        if meta.len() > MAX_CHANNEL_FILE_BYTES {
            return Err(format!(
                "{shown}: {} bytes (a channel file holds at most {MAX_CHANNEL_FILE_BYTES})",
                meta.len()
            ));
        }
        let text = std::fs::read_to_string(path).map_err(|e| format!("{shown}: {e}"))?;
        serde_json::from_str(&text).map_err(|e| {
            let e = e.to_string().replace('\n', " ");
            format!("{shown}: not a JSON list of channels ({e})")
        })
    }

    /// The engine's channel.
    pub fn resolve(&self) -> Result<ChannelTransfer, RequestError> {
        let bad =
            |what: String| RequestError::Conflict(format!("channel {}: {what}", self.channel));
        let mut out = ChannelTransfer::default_for(self.channel);
        out.on = self.on;
        if let Some(name) = &self.color {
            out.transfer = match channel_transfer(name) {
                Some(tf) => tf,
                None if Path::new(name).exists() => TransferSpec::File(name.into()).resolve()?.0,
                None => {
                    let colours: Vec<&str> = CHANNEL_COLOURS.iter().map(|(n, _)| *n).collect();
                    return Err(bad(format!(
                        "`{name}` is neither a colour ({}), a named map ({}) nor an existing \
                         file",
                        colours.join(", "),
                        NAMED_MAPS.join(", ")
                    )));
                }
            };
        }
        if let Some([lo, hi]) = self.range {
            check_range(lo, hi).map_err(|e| bad(format!("range {lo},{hi}: {e}")))?;
            out.range = Some(ValueRange { lo, hi });
        }
        Ok(out)
    }
}

/// The engine's channel list of a frame (`None`: none given).
pub fn resolve_channels(
    specs: &Option<Vec<ChannelSpec>>,
) -> Result<Option<Vec<ChannelTransfer>>, RequestError> {
    specs
        .as_ref()
        .map(|list| list.iter().map(ChannelSpec::resolve).collect())
        .transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_texts_parse_and_bad_ones_say_why() {
        let c = ChannelSpec::parse("0:green:100,900").unwrap();
        assert_eq!(
            c,
            ChannelSpec {
                channel: 0,
                color: Some("green".into()),
                range: Some([100.0, 900.0]),
                on: true
            }
        );
        assert!(!ChannelSpec::parse("1:off").unwrap().on);
        assert_eq!(ChannelSpec::parse("2").unwrap().color, None);
        assert_eq!(
            ChannelSpec::parse("2::5,6").unwrap().range,
            Some([5.0, 6.0])
        );
        for bad in ["x", "0:green:1", "0:green:a,b", "1:off:1,2", "-1:green"] {
            let e = ChannelSpec::parse(bad).unwrap_err();
            assert!(!e.contains('\n'), "{e}");
        }
        let e = ChannelSpec::parse("0:grn").unwrap().resolve().unwrap_err();
        assert!(e.to_string().contains("neither a colour"), "{e}");
        let e = ChannelSpec::parse("0:green:9,1")
            .unwrap()
            .resolve()
            .unwrap_err();
        assert!(e.to_string().starts_with("channel 0: range 9,1"), "{e}");
        let t = ChannelSpec::parse("1:magenta:50,400")
            .unwrap()
            .resolve()
            .unwrap();
        assert_eq!(
            t.range,
            Some(ValueRange {
                lo: 50.0,
                hi: 400.0
            })
        );
        assert_eq!(t.transfer, channel_transfer("magenta").unwrap());
    }

    #[test]
    fn json_lists_of_channels_parse_with_defaults() {
        let v: Vec<ChannelSpec> = serde_json::from_str(
            r#"[{"channel": 0, "color": "green", "range": [1, 2]}, {"channel": 1, "on": false}]"#,
        )
        .unwrap();
        assert_eq!(v.len(), 2);
        assert!(v[0].on && !v[1].on);
        assert!(
            serde_json::from_str::<Vec<ChannelSpec>>(r#"[{"channel": 0, "colour": "x"}]"#).is_err()
        );
    }
}
