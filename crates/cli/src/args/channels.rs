//! The values of the channel options: `--channel-tf C:COLOUR:LO,HI` (or a JSON file of
//! channels) and `convert --channels all|C,C,…`.

use std::path::Path;
use std::str::FromStr;

use brickcast_request::ChannelSpec;

/// One `--channel-tf`: a channel (`C`, `C:off`, `C:COLOUR`, `C:COLOUR:LO,HI`) or, for a path
/// ending in `.json` or naming an existing file, the list of channels that file holds.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelTfArg(pub Vec<ChannelSpec>);

impl FromStr for ChannelTfArg {
    type Err = String;
    fn from_str(s: &str) -> Result<ChannelTfArg, String> {
        let p = Path::new(s);
        if s.ends_with(".json") || (!s.contains(':') && p.is_file()) {
            return ChannelSpec::from_file(p).map(ChannelTfArg);
        }
        ChannelSpec::parse(s).map(|c| ChannelTfArg(vec![c]))
    }
}

/// The channel list of repeated `--channel-tf`s (`None` when there is none).
pub fn channel_specs(args: &[ChannelTfArg]) -> Option<Vec<ChannelSpec>> {
    (!args.is_empty()).then(|| args.iter().flat_map(|a| a.0.iter().cloned()).collect())
}

/// `convert --channels`: every channel of the input, or these (in this order).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ChannelsArg {
    All,
    List(Vec<u64>),
}

impl FromStr for ChannelsArg {
    type Err = String;
    fn from_str(s: &str) -> Result<ChannelsArg, String> {
        if s.trim() == "all" {
            return Ok(ChannelsArg::All);
        }
        let list: Result<Vec<u64>, _> = s.split(',').map(|c| c.trim().parse::<u64>()).collect();
        match list {
            Ok(l) if !l.is_empty() => {
                if let Some(d) = l.iter().enumerate().find(|(i, c)| l[..*i].contains(c)) {
                    return Err(format!("channel {} is given twice", d.1));
                }
                Ok(ChannelsArg::List(l))
            }
            _ => Err("expected all or channel numbers C,C,… (e.g. 0,2)".into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_values_parse() {
        assert_eq!("all".parse::<ChannelsArg>(), Ok(ChannelsArg::All));
        assert_eq!(
            "0,2".parse::<ChannelsArg>(),
            Ok(ChannelsArg::List(vec![0, 2]))
        );
        assert!("0,0".parse::<ChannelsArg>().unwrap_err().contains("twice"));
        assert!("x".parse::<ChannelsArg>().is_err());
        let a: ChannelTfArg = "1:magenta:50,400".parse().unwrap();
        assert_eq!(a.0[0].range, Some([50.0, 400.0]));
        assert!("nope.json"
            .parse::<ChannelTfArg>()
            .unwrap_err()
            .contains("nope.json"));
    }
}
