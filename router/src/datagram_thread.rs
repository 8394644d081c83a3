//! The router's UDP thread: one OS thread running a current-thread tokio runtime that every UDP
//! link's task runs on (when the router itself runs on a multi-thread runtime): the frames that
//! had to wait for room in a socket's send buffer, and peer bookkeeping. Each link receives on a
//! thread of its own (`link::udp_receiver`): a datagram is received (recvmmsg, blocking), routed
//! under the service's lock and sent out of the destination's socket on that thread, so routing
//! a frame costs no wake-up of another task or thread and no readiness system call. Streams,
//! serial ports, timers and the router task stay on the caller's runtime.
//!
//! On a current-thread runtime (the tests' paused clock) there is no such thread: the links run
//! on the caller's runtime, which is one thread already.

use std::io;
use std::thread::JoinHandle;

use tokio::runtime::{Handle, RuntimeFlavor};
use tokio::sync::oneshot;

/// Name of the thread (what `top -H` and /proc show; Linux keeps 15 bytes).
pub const THREAD_NAME: &str = "router-udp";

/// The running thread; dropping it stops the runtime (its link tasks end with it).
#[derive(Debug)]
pub struct DatagramThread {
    handle: Handle,
    stop: Option<oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl DatagramThread {
    /// Starts the thread if the current runtime has several worker threads (`None` otherwise, or
    /// if the thread cannot be made: the links then run on the current runtime).
    pub fn start_if_multi_thread() -> Option<Self> {
        let flavor = Handle::try_current().ok()?.runtime_flavor();
        if flavor != RuntimeFlavor::MultiThread {
            return None;
        }
        match Self::start() {
            Ok(thread) => Some(thread),
            Err(e) => {
                tracing::warn!("no UDP thread ({e}): UDP links run on the router's runtime");
                None
            }
        }
    }

    fn start() -> io::Result<Self> {
        let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
        let handle = runtime.handle().clone();
        let (stop, stopped) = oneshot::channel::<()>();
        let thread = std::thread::Builder::new().name(THREAD_NAME.into()).spawn(move || {
            // Either a stop or the sender dropped ends it; the runtime's drop cancels the links.
            runtime.block_on(async {
                let _ = stopped.await;
            });
        })?;
        Ok(DatagramThread { handle, stop: Some(stop), thread: Some(thread) })
    }

    /// The runtime UDP links are spawned on (and their sockets registered with).
    pub fn handle(&self) -> &Handle {
        &self.handle
    }

    /// Stops the runtime and waits for the thread (from outside any runtime, or where blocking
    /// for the links' cancellation is acceptable: it takes microseconds).
    pub fn stop(mut self) {
        drop(self.stop.take());
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Drop for DatagramThread {
    fn drop(&mut self) {
        drop(self.stop.take());
    }
}
