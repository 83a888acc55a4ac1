//! The `[zenoh]` config section, checked, and the Zenoh session configuration it gives.
//!
//! Defaults keep a run on this machine: peer mode, listening on loopback only, multicast
//! scouting off (so nothing is sent to a multicast group), connecting to nothing.

use super::keys::{self, KeySpace};
use crate::config::ZenohSection;
use crate::diag::Reporter;
use toml::Spanned;

/// The port a host listens on by default, and the operator commands connect to by default.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";
/// A remote value older than this many periods is stale, unless the config says otherwise.
pub const DEFAULT_STALE_AFTER: f64 = 3.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionMode {
    Peer,
    Client,
    Router,
}

impl SessionMode {
    pub const fn name(self) -> &'static str {
        match self {
            SessionMode::Peer => "peer",
            SessionMode::Client => "client",
            SessionMode::Router => "router",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct ZenohSettings {
    pub mode: SessionMode,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    pub keys: KeySpace,
    /// This process's name in the command key space.
    pub host: String,
    /// Allowed age of a remote value, in periods.
    pub stale_after: f64,
}

impl ZenohSettings {
    /// The Zenoh configuration: mode, endpoints, and no multicast scouting.
    pub fn session_config(&self) -> Result<zenoh::Config, String> {
        session_config(self.mode, &self.listen, &self.connect)
    }
}

/// How soon a lost `connect` link is tried again: first after this, then twice as long each
/// time up to [`RECONNECT_MAX_MS`]. Zenoh's defaults (1 s up to 4 s) leave a loop in manual for
/// seconds after its link is back; a retry is one TCP connect on loopback or a LAN.
pub const RECONNECT_INIT_MS: u64 = 100;
pub const RECONNECT_MAX_MS: u64 = 500;

/// A Zenoh configuration with multicast scouting off, so only the given endpoints are used,
/// and connect endpoints retried promptly when their link is lost.
pub fn session_config(mode: SessionMode, listen: &[String], connect: &[String]) -> Result<zenoh::Config, String> {
    let mut config = zenoh::Config::default();
    let json = |v: &[String]| serde_json::to_string(v).expect("strings serialise");
    let retry = format!(
        "{{ period_init_ms: {RECONNECT_INIT_MS}, period_max_ms: {RECONNECT_MAX_MS}, period_increase_factor: 2 }}"
    );
    let settings = [
        ("mode", format!("\"{}\"", mode.name())),
        ("listen/endpoints", json(listen)),
        ("connect/endpoints", json(connect)),
        ("connect/retry", retry),
        ("scouting/multicast/enabled", "false".into()),
    ];
    for (key, value) in settings {
        config.insert_json5(key, &value).map_err(|e| format!("zenoh config {key} = {value}: {e}"))?;
    }
    Ok(config)
}

/// Check an endpoint's syntax, e.g. "tcp/127.0.0.1:7447": Zenoh's own parse, then the address
/// as TCP takes it (the one transport this build has), so a malformed one is refused here rather
/// than when the session opens.
pub fn check_endpoint(text: &str) -> Result<(), String> {
    let endpoint = text
        .parse::<zenoh::config::EndPoint>()
        .map_err(|e| format!("'{text}' is not a Zenoh endpoint like \"{DEFAULT_ENDPOINT}\": {e}"))?;
    let protocol = endpoint.protocol();
    if protocol.as_str() != "tcp" {
        return Err(format!(
            "'{text}': this build speaks Zenoh over tcp only, not '{}' (e.g. \"{DEFAULT_ENDPOINT}\")",
            protocol.as_str()
        ));
    }
    check_tcp_address(endpoint.address().as_str()).map_err(|e| format!("'{text}': {e} (e.g. \"{DEFAULT_ENDPOINT}\")"))
}

/// `host:port` with an IPv4 address, `[IPv6]` or a DNS name (RFC 1123) and a port 0-65535.
fn check_tcp_address(address: &str) -> Result<(), String> {
    let Some((host, port)) = address.rsplit_once(':') else {
        return Err(format!("the address '{address}' has no :port"));
    };
    if port.parse::<u16>().is_err() {
        return Err(format!("'{port}' is not a TCP port (0 to 65535)"));
    }
    if let Some(v6) = host.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
        return v6.parse::<std::net::Ipv6Addr>().map(|_| ()).map_err(|_| format!("'{v6}' is not an IPv6 address"));
    }
    if host.parse::<std::net::Ipv4Addr>().is_ok() {
        return Ok(());
    }
    let label_ok = |l: &str| {
        (1..=63).contains(&l.len())
            && l.chars().all(|c| c.is_ascii_alphanumeric() || c == '-')
            && !l.starts_with('-')
            && !l.ends_with('-')
    };
    let labels: Vec<&str> = host.strip_suffix('.').unwrap_or(host).split('.').collect();
    let numeric_top = labels.last().is_some_and(|l| l.chars().all(|c| c.is_ascii_digit()));
    if host.len() > 253 || !labels.iter().all(|l| label_ok(l)) || numeric_top {
        return Err(format!("'{host}' is neither an IP address nor a host name"));
    }
    Ok(())
}

/// Check a `[zenoh]` section; `None` when it is disabled or has errors (reported at their place).
pub fn from_config(
    section: &ZenohSection,
    system: Option<&Spanned<String>>,
    r: &mut Reporter,
) -> Option<ZenohSettings> {
    if section.enabled.as_ref().is_some_and(|e| !*e.get_ref()) {
        return None;
    }
    let errors_before = r.found.len();
    let mode = match section.mode.as_ref() {
        None => SessionMode::Peer,
        Some(m) => match m.get_ref().as_str() {
            "peer" => SessionMode::Peer,
            "client" => SessionMode::Client,
            "router" => SessionMode::Router,
            other => {
                r.error(m.span(), format!("zenoh.mode must be \"peer\", \"client\" or \"router\", not \"{other}\""));
                SessionMode::Peer
            }
        },
    };
    let endpoints = |list: &[Spanned<String>], r: &mut Reporter| -> Vec<String> {
        for e in list {
            if let Err(message) = check_endpoint(e.get_ref()) {
                r.error(e.span(), message);
            }
        }
        list.iter().map(|e| e.get_ref().clone()).collect()
    };
    let listen = match &section.listen {
        Some(list) => endpoints(list.get_ref(), r),
        None if mode == SessionMode::Client => Vec::new(),
        None => vec![DEFAULT_ENDPOINT.to_string()],
    };
    let connect = endpoints(&section.connect, r);
    if mode == SessionMode::Client && connect.is_empty() {
        let span = section.mode.as_ref().map(|m| m.span()).unwrap_or(0..0);
        r.error(span, "zenoh.mode = \"client\" needs connect = [\"tcp/<router or peer>:<port>\"]");
    }
    let prefix = match &section.prefix {
        Some(p) => keys::check_prefix(p.get_ref())
            .map(|()| p.get_ref().clone())
            .map_err(|e| r.error(p.span(), format!("zenoh.prefix: {e}")))
            .ok(),
        None => Some(keys::DEFAULT_PREFIX.to_string()),
    };
    let system_name = system.map(|s| s.get_ref().clone()).unwrap_or_else(|| "multicon".into());
    if let Err(e) = keys::check_chunk(&system_name) {
        r.error(system.map(|s| s.span()).unwrap_or(0..0), format!("system.name is the Zenoh key's second part: {e}"));
    }
    let host = match &section.host {
        Some(h) => {
            if let Err(e) = keys::check_chunk(h.get_ref()) {
                r.error(h.span(), format!("zenoh.host: {e}"));
            }
            h.get_ref().clone()
        }
        None => system_name.clone(),
    };
    let stale_after = match &section.stale_after {
        None => DEFAULT_STALE_AFTER,
        Some(s) => match *s.get_ref() {
            v if v > 0.0 && v.is_finite() => v,
            v => {
                r.error(s.span(), format!("zenoh.stale_after must be a positive number of periods, got {v}"));
                DEFAULT_STALE_AFTER
            }
        },
    };
    if r.found.len() > errors_before {
        return None;
    }
    Some(ZenohSettings {
        mode,
        listen,
        connect,
        keys: KeySpace::new(prefix.expect("checked"), system_name),
        host,
        stale_after,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::Source;

    fn settings(text: &str) -> Result<Option<ZenohSettings>, String> {
        let source = Source::new("c.toml", text);
        let config = crate::config::parse(&source).map_err(|e| e.to_string())?;
        let mut r = Reporter::new(&source);
        let s = config.zenoh.as_ref().and_then(|z| from_config(z, config.system.name.as_ref(), &mut r));
        r.finish(s).map_err(|e| e.to_string())
    }

    #[test]
    fn no_section_or_disabled_means_no_session() {
        assert_eq!(settings("").unwrap(), None);
        assert_eq!(settings("[zenoh]\nenabled = false\nmode = \"peer\"\n").unwrap(), None);
    }

    #[test]
    fn an_empty_section_is_a_loopback_peer() {
        let s = settings("[system]\nname = \"demo\"\n[zenoh]\n").unwrap().unwrap();
        assert_eq!(s.mode, SessionMode::Peer);
        assert_eq!(s.listen, [DEFAULT_ENDPOINT]);
        assert!(s.connect.is_empty());
        assert_eq!((s.host.as_str(), s.stale_after), ("demo", DEFAULT_STALE_AFTER));
        assert_eq!(s.keys.variable("y"), "multicon/demo/y");
        let config = s.session_config().unwrap();
        let text = format!("{config}");
        assert!(text.contains("127.0.0.1:7447"), "{text}");
        let retry = config.get_json("connect/retry").unwrap();
        assert!(retry.contains(&format!("\"period_init_ms\":{RECONNECT_INIT_MS}")), "{retry}");
    }

    #[test]
    fn endpoints_are_checked_as_tcp_takes_them() {
        for good in ["tcp/127.0.0.1:7447", "tcp/[::1]:7447", "tcp/localhost:0", "tcp/plant-host.lab.example:7447"] {
            assert_eq!(check_endpoint(good), Ok(()), "{good}");
        }
        for (bad, why) in [
            ("tcp/-inf.0.1:7448", "'-inf.0.1' is neither an IP address nor a host name"),
            ("tcp/1.2.3.999:7447", "'1.2.3.999' is neither"),
            ("tcp/127.0.0.1:74470", "'74470' is not a TCP port"),
            ("tcp/127.0.0.1", "has no :port"),
            ("tcp/[::g]:7447", "'::g' is not an IPv6 address"),
            ("tcp/a..b:7447", "'a..b' is neither"),
            ("udp/127.0.0.1:7447", "tcp only, not 'udp'"),
            ("127.0.0.1:7447", "not a Zenoh endpoint"),
        ] {
            let e = check_endpoint(bad).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }

    #[test]
    fn bad_values_are_reported_at_their_line() {
        let err = settings("[zenoh]\nmode = \"broker\"\nlisten = [\"127.0.0.1\"]\nprefix = \"a/*\"\nstale_after = 0\n")
            .unwrap_err();
        for (line, what) in
            [(2, "\"peer\", \"client\" or \"router\""), (3, "not a Zenoh endpoint"), (4, "prefix"), (5, "stale_after")]
        {
            assert!(err.contains(&format!("c.toml:{line}")) && err.contains(what), "{what}: {err}");
        }
        let err = settings("[zenoh]\nlisten = [\"tcp/127.0.0.1:7447\",\n  \"tcp/-inf.0.1:7448\"]\n").unwrap_err();
        assert!(err.starts_with("c.toml:3:3: 'tcp/-inf.0.1:7448': '-inf.0.1' is neither an IP address"), "{err}");
        let err = settings("[zenoh]\nmode = \"client\"\n").unwrap_err();
        assert!(err.contains("needs connect"), "{err}");
    }
}
