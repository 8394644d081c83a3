//! The reference router, mavlink-router's `mavlink-routerd`, run as a child process with two UDP
//! server endpoints on loopback (the configuration of ../shared/peers/README.md).

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// Environment variable naming the mavlink-routerd binary.
pub const PATH_VAR: &str = "MAVLINK_ROUTERD";
/// Where it is by default, relative to the repository root.
const DEFAULT_PATH: &str = "../shared/peers/mavlink-routerd";

/// The binary to compare against, if it exists: `$MAVLINK_ROUTERD`, else the default path.
pub fn routerd_path(repo_root: &Path) -> Result<PathBuf, String> {
    let path = match std::env::var_os(PATH_VAR) {
        Some(path) => PathBuf::from(path),
        None => repo_root.join(DEFAULT_PATH),
    };
    if path.is_file() {
        Ok(path)
    } else {
        Err(format!(
            "mavlink-routerd not found at {} (set {PATH_VAR} to its path): comparison skipped",
            path.display()
        ))
    }
}

/// A running mavlink-routerd; killed when dropped.
pub struct Routerd {
    child: Child,
}

impl Routerd {
    /// Starts it with server endpoints `a` and `b`; the config goes to `config_path`.
    pub fn start(binary: &Path, config_path: &Path, a: SocketAddr, b: SocketAddr) -> Self {
        let config = format!(
            "[General]\nTcpServerPort = 0\n\n\
             [UdpEndpoint a]\nMode = Server\nAddress = {}\nPort = {}\n\n\
             [UdpEndpoint b]\nMode = Server\nAddress = {}\nPort = {}\n",
            a.ip(),
            a.port(),
            b.ip(),
            b.port()
        );
        std::fs::write(config_path, config).expect("write the mavlink-routerd config");
        let child = Command::new(binary)
            .arg("-c")
            .arg(config_path)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start mavlink-routerd");
        Routerd { child }
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }
}

impl Drop for Routerd {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
