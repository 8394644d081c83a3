//! `propsonar listen -` with the 4-mic square geometry: a simulated 4-channel recording (the wall
//! 0.3 m away, turned 22.5 deg right) piped in, the links receive the array sensor's frames
//! (a UDP socket of the test as `udp-client`): PROPSONAR_RANGE with the azimuth, DISTANCE_SENSOR
//! as ROTATION_CUSTOM with the quaternion's yaw, OBSTACLE_DISTANCE nearest about the normal; the
//! records have the angle columns.

use std::net::UdpSocket;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use propsonar::cli::pipeline::{CSV_ANGLE_COLUMNS, CSV_HEADER};
use propsonar_dialect::propsonar::MavSensorOrientation;
use propsonar_dialect::{Decoder, MavMessage};

use super::{propsonar, run_with_stdin};

const AZIMUTH_DEG: f64 = 22.5;

fn square_wav(dir: &Path) -> Vec<u8> {
    let wav = dir.join("square.wav");
    let geometry =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/geometry/square-35mm.toml");
    let out = propsonar()
        .args(["simulate", "--distance", "0.3", "--wall-azimuth", "22.5", "--duration", "2.5"])
        .arg("--geometry")
        .arg(&geometry)
        .arg("--out")
        .arg(&wav)
        .output()
        .expect("simulate");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::read(wav).expect("read wav")
}

#[test]
fn an_array_sends_the_oriented_reading_the_sectors_and_the_angle() {
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = square_wav(dir.path());
    let geometry = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/geometry/square-35mm.toml")
        .display()
        .to_string();
    let socket = UdpSocket::bind("127.0.0.1:0").expect("bind");
    socket.set_read_timeout(Some(Duration::from_millis(200))).expect("timeout");
    // listen sends its frames in a burst (it reads the file faster than real time): room for
    // all of them even while this reader is descheduled (the kernel caps the size at
    // net.core.rmem_max; /proc/net/udp below names any drop).
    #[cfg(target_os = "linux")]
    let _ = nix::sys::socket::setsockopt(&socket, nix::sys::socket::sockopt::RcvBuf, &(4 << 20));
    let port = socket.local_addr().expect("addr").port();
    let link = format!("udp-client:{}", socket.local_addr().expect("addr"));
    // Read the datagrams while listen runs (the socket's queue could overflow otherwise), until
    // listen has ended and the socket is quiet.
    let done = Arc::new(AtomicBool::new(false));
    let reader = {
        let done = Arc::clone(&done);
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            let mut buf = [0u8; 2048];
            loop {
                match socket.recv(&mut buf) {
                    Ok(n) => bytes.extend_from_slice(&buf[..n]),
                    // (The drop count while the socket still exists.)
                    Err(_) if done.load(Ordering::Relaxed) => return (bytes, udp_drops(port)),
                    Err(_) => {}
                }
            }
        })
    };
    let out = run_with_stdin(&["listen", "-", "--geometry", &geometry, "--link", &link], &wav);
    done.store(true, Ordering::Relaxed);
    let (bytes, dropped) = reader.join().expect("reader");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    let header = format!("{CSV_HEADER},{CSV_ANGLE_COLUMNS}");
    assert_eq!(lines.next(), Some(header.as_str()));
    let rows = lines.count();
    assert_eq!(rows, 53, "2.5 s in 2048-sample frames");

    let mut decoder: Decoder<MavMessage> = Decoder::new();
    let (mut ranges, mut custom, mut sectors) = (Vec::new(), Vec::new(), Vec::new());
    for frame in decoder.feed(&bytes).flatten() {
        match frame.message {
            MavMessage::PROPSONAR_RANGE(r) => {
                ranges.push(f64::from(r.azimuth_rad).to_degrees());
                assert_eq!(r.mic_count, 4);
            }
            MavMessage::DISTANCE_SENSOR(d)
                if d.orientation == MavSensorOrientation::MAV_SENSOR_ROTATION_CUSTOM =>
            {
                let [w, x, y, z] = d.quaternion.map(f64::from);
                custom.push((2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)));
            }
            MavMessage::OBSTACLE_DISTANCE(o) => {
                // Centre of the nearest sectors (at 0.3 m several round to the same cm).
                let nearest = o.distances.iter().min().copied().unwrap_or(u16::MAX);
                let angles: Vec<f64> = (0..o.distances.len())
                    .filter(|&j| o.distances[j] == nearest)
                    .map(|j| f64::from(o.angle_offset + j as f32 * o.increment_f))
                    .collect();
                sectors.push(angles.iter().sum::<f64>() / angles.len() as f64);
            }
            _ => {}
        }
    }
    assert_eq!(
        (ranges.len(), sectors.len()),
        (rows, rows),
        "one of each per estimate (datagrams the test's socket dropped, from /proc/net/udp: \
         {dropped:?})"
    );
    // After the first second (the average settles), the angle is the scene's.
    let settled = |v: &[f64]| v[v.len() / 2..].to_vec();
    let near = |v: &[f64], tol: f64| v.iter().filter(|a| (*a - AZIMUTH_DEG).abs() <= tol).count();
    let r = settled(&ranges);
    assert!(near(&r, 3.0) * 10 >= r.len() * 8, "azimuths {r:?}");
    let c: Vec<f64> = settled(&custom).iter().map(|y| y.to_degrees()).collect();
    assert!(c.len() * 10 >= r.len() * 8, "CUSTOM readings {}", c.len());
    assert!(near(&c, 3.0) * 10 >= c.len() * 8, "quaternion yaws {c:?}");
    let s = settled(&sectors);
    assert!(near(&s, 5.0) * 10 >= s.len() * 8, "nearest sectors {s:?}");
    assert!(err.contains("53 estimates"), "{err}");
}

/// Datagrams the kernel dropped on the IPv4 UDP socket bound to `port` (a full receive queue),
/// from /proc/net/udp's last column; `None` where that file is not there (not Linux).
fn udp_drops(port: u16) -> Option<u64> {
    let table = std::fs::read_to_string("/proc/net/udp").ok()?;
    let local = format!(":{port:04X}");
    table.lines().skip(1).find_map(|line| {
        let fields: Vec<&str> = line.split_whitespace().collect();
        fields.get(1).filter(|addr| addr.ends_with(&local))?;
        fields.last()?.parse().ok()
    })
}
