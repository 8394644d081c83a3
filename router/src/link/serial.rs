//! Serial link: opens the port, pumps bytes, and when the device fails or disappears (USB unplug)
//! reopens it with backoff, forever. (mavlink-router exits here: its issue #373.)

use std::path::PathBuf;

use tokio_serial::SerialPortBuilderExt;

use super::stream::run_reconnecting;
use crate::{LinkOptions, RouterHandle};

/// Runs the serial link until the router stops.
pub async fn run(device: PathBuf, baud: u32, options: LinkOptions, router: RouterHandle) {
    let what = format!("serial port {} at {baud} baud", device.display());
    run_reconnecting(what, options, router, || {
        let opened = tokio_serial::new(device.to_string_lossy(), baud).open_native_async();
        async move { opened.map_err(std::io::Error::from) }
    })
    .await;
}
