//! The Debian package's files (packaging/): the default config parses as a run config and binds to
//! loopback only, and the systemd unit runs `propsonar run` on the config the package installs.

use std::path::Path;

use propsonar_router::config::RunConfig;
use propsonar_router::link::LinkSpec;

fn packaging_file(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../packaging").join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn default_config_parses_and_binds_to_loopback_only() {
    let config = RunConfig::from_toml(&packaging_file("propsonar.toml"), "propsonar.toml")
        .expect("the packaged config parses");
    assert!(!config.links.is_empty(), "the service would route nothing");
    for link in &config.links {
        let spec: LinkSpec = link.spec.parse().expect("link spec");
        match spec {
            LinkSpec::UdpServer { bind } | LinkSpec::TcpServer { bind } => {
                assert!(bind.ip().is_loopback(), "{} binds {bind}", link.spec)
            }
            LinkSpec::UdpClient { remote } | LinkSpec::TcpClient { remote } => {
                assert!(remote.ip().is_loopback(), "{} sends to {remote}", link.spec)
            }
            LinkSpec::Serial { .. } => {
                panic!("{}: no serial device is known by default", link.spec)
            }
        }
    }
}

#[test]
fn unit_runs_the_installed_config_and_the_package_installs_it_as_a_conffile() {
    const CONFIG: &str = "/etc/propsonar/propsonar.toml";
    let unit = packaging_file("propsonar.service");
    let exec: Vec<&str> = unit.lines().filter_map(|l| l.strip_prefix("ExecStart=")).collect();
    assert_eq!(exec, [format!("/usr/bin/propsonar run --config {CONFIG}").as_str()]);
    // The package is assembled by scripts/build-deb.sh (60-deb.sh installs it and checks the
    // same from dpkg's side); here: the script installs the packaged config there, as a conffile.
    let script = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/build-deb.sh"),
    )
    .expect("scripts/build-deb.sh");
    assert!(
        script.contains(&format!("install -m 644 packaging/propsonar.toml \"$pkg{CONFIG}\"")),
        "the config is not installed at {CONFIG}"
    );
    assert!(
        script.contains(&format!("echo {CONFIG} >\"$pkg/DEBIAN/conffiles\"")),
        "not a conffile"
    );
    assert!(
        script.contains("install -m 755 \"$bin\" \"$pkg/usr/bin/propsonar\""),
        "no binary in the package"
    );
}
