//! Link specifications as written on the command line and in the config:
//! `serial:/dev/ttyACM0:921600`, `udp-server:0.0.0.0:14550`, `udp-client:127.0.0.1:14551`,
//! `tcp-server:0.0.0.0:5760`, `tcp-client:127.0.0.1:5760`.

use std::fmt;
use std::net::{SocketAddr, ToSocketAddrs};
use std::path::PathBuf;
use std::str::FromStr;

/// One link to open.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkSpec {
    /// A serial port (USB CDC or UART) at a baud rate.
    Serial { device: PathBuf, baud: u32 },
    /// Bind and answer every peer heard (ground stations connect here; QGroundControl uses 14550).
    UdpServer { bind: SocketAddr },
    /// Send to a fixed address (a ground station listening there), take replies from it.
    UdpClient { remote: SocketAddr },
    /// Listen for any number of TCP clients.
    TcpServer { bind: SocketAddr },
    /// Connect to a TCP server (SITL's 5760), reconnecting whenever the connection drops.
    TcpClient { remote: SocketAddr },
}

/// Why a link spec does not parse; the message names the spec and the problem.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SpecError {
    #[error("link `{spec}`: unknown kind `{kind}` (expected serial, udp-server, udp-client, tcp-server or tcp-client)")]
    UnknownKind { spec: String, kind: String },
    #[error("link `{spec}`: expected serial:DEVICE:BAUD")]
    MissingBaud { spec: String },
    #[error("link `{spec}`: baud rate `{baud}` is not a positive integer")]
    BadBaud { spec: String, baud: String },
    #[error("link `{spec}`: `{address}` is not HOST:PORT")]
    BadAddress { spec: String, address: String },
}

/// Resolves `HOST:PORT` (numeric addresses or names such as `localhost`) to the first address.
fn socket_addr(spec: &str, address: &str) -> Result<SocketAddr, SpecError> {
    let bad = || SpecError::BadAddress { spec: spec.to_string(), address: address.to_string() };
    if let Ok(addr) = address.parse::<SocketAddr>() {
        return Ok(addr);
    }
    // Names need a port and must resolve; `to_socket_addrs` does both.
    address.to_socket_addrs().map_err(|_| bad())?.next().ok_or_else(bad)
}

impl FromStr for LinkSpec {
    type Err = SpecError;

    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let (kind, rest) = spec.split_once(':').unwrap_or((spec, ""));
        match kind {
            "serial" => {
                let (device, baud) = rest
                    .rsplit_once(':')
                    .filter(|(device, _)| !device.is_empty())
                    .ok_or_else(|| SpecError::MissingBaud { spec: spec.to_string() })?;
                let baud_rate = baud.parse::<u32>().ok().filter(|&b| b > 0).ok_or_else(|| {
                    SpecError::BadBaud { spec: spec.to_string(), baud: baud.to_string() }
                })?;
                Ok(LinkSpec::Serial { device: PathBuf::from(device), baud: baud_rate })
            }
            "udp-server" => Ok(LinkSpec::UdpServer { bind: socket_addr(spec, rest)? }),
            "udp-client" => Ok(LinkSpec::UdpClient { remote: socket_addr(spec, rest)? }),
            "tcp-server" => Ok(LinkSpec::TcpServer { bind: socket_addr(spec, rest)? }),
            "tcp-client" => Ok(LinkSpec::TcpClient { remote: socket_addr(spec, rest)? }),
            other => {
                Err(SpecError::UnknownKind { spec: spec.to_string(), kind: other.to_string() })
            }
        }
    }
}

impl fmt::Display for LinkSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkSpec::Serial { device, baud } => write!(f, "serial:{}:{baud}", device.display()),
            LinkSpec::UdpServer { bind } => write!(f, "udp-server:{bind}"),
            LinkSpec::UdpClient { remote } => write!(f, "udp-client:{remote}"),
            LinkSpec::TcpServer { bind } => write!(f, "tcp-server:{bind}"),
            LinkSpec::TcpClient { remote } => write!(f, "tcp-client:{remote}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_five_documented_forms_parse_and_print_back() {
        for spec in [
            "serial:/dev/ttyACM0:921600",
            "udp-server:0.0.0.0:14550",
            "udp-client:127.0.0.1:14551",
            "tcp-server:0.0.0.0:5760",
            "tcp-client:127.0.0.1:5760",
        ] {
            let parsed: LinkSpec = spec.parse().expect(spec);
            assert_eq!(parsed.to_string(), spec);
        }
        assert_eq!(
            "serial:/dev/serial/by-id/usb-Teensy:0:115200".parse(),
            Ok(LinkSpec::Serial { device: "/dev/serial/by-id/usb-Teensy:0".into(), baud: 115_200 })
        );
    }

    #[test]
    fn bad_specs_name_the_problem() {
        let err = |s: &str| s.parse::<LinkSpec>().expect_err(s).to_string();
        assert!(err("usb:/dev/x").contains("unknown kind `usb`"));
        assert!(err("serial:/dev/ttyACM0").contains("expected serial:DEVICE:BAUD"));
        assert!(err("serial:/dev/ttyACM0:fast").contains("baud rate `fast`"));
        assert!(err("serial:/dev/ttyACM0:0").contains("baud rate `0`"));
        assert!(err("udp-server:0.0.0.0").contains("`0.0.0.0` is not HOST:PORT"));
        assert!(err("tcp-client:127.0.0.1:99999").contains("is not HOST:PORT"));
        assert!(err("udp-client").contains("`` is not HOST:PORT"));
    }
}
