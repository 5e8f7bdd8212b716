//! A best-effort thread that owns one iceoryx2 port (ports are not `Send`,
//! so the port is opened on the thread itself): started with a handshake
//! that reports whether the port could be opened, stopped by a flag, and
//! joined on `stop` or on drop. The telemetry publisher and the command
//! bridge run on it.

use anyhow::{Result, anyhow};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

/// The thread, its stop flag and the service its port serves.
#[derive(Debug)]
pub struct PortThread<S> {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<S>>,
    service: String,
    what: &'static str,
}

impl<S: Default + Send + 'static> PortThread<S> {
    /// Starts thread `name`: it opens its port with `open` (which gives the
    /// port and its service name), then runs `run` until the flag it is
    /// given is set, returning what it did. Returns once the port is open;
    /// `what` names the thread in errors (e.g. "the command bridge").
    ///
    /// # Errors
    /// The thread could not start, or the port not be opened.
    pub fn spawn<P, E>(
        name: &str,
        what: &'static str,
        open: impl FnOnce() -> std::result::Result<(P, String), E> + Send + 'static,
        run: impl FnOnce(P, &AtomicBool) -> S + Send + 'static,
    ) -> Result<Self>
    where
        E: std::error::Error + Send + Sync + 'static,
    {
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let thread_stop = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || match open() {
                Ok((port, service)) => {
                    let _ = ready_tx.send(Ok(service));
                    run(port, &thread_stop)
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    S::default()
                }
            })
            .map_err(|e| anyhow!("cannot start the {name} thread for {what}: {e}"))?;
        let service = match ready_rx.recv() {
            Ok(Ok(service)) => service,
            Ok(Err(e)) => {
                let _ = thread.join();
                return Err(anyhow::Error::new(e).context(format!("cannot start {what}")));
            }
            Err(_) => {
                let _ = thread.join();
                return Err(anyhow!("the thread of {what} ended at start"));
            }
        };
        Ok(Self {
            stop,
            thread: Some(thread),
            service,
            what,
        })
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Sets the stop flag, joins the thread and returns what it did.
    ///
    /// # Errors
    /// The thread panicked.
    pub fn stop(mut self) -> Result<S> {
        let what = self.what;
        self.stop_thread()
            .ok_or_else(|| anyhow!("the thread of {what} panicked"))
    }

    fn stop_thread(&mut self) -> Option<S> {
        self.stop.store(true, Ordering::Release);
        self.thread.take().and_then(|t| t.join().ok())
    }
}

impl<S> Drop for PortThread<S> {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
