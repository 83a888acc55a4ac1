//! A TCP forwarder for cutting a live link between two hosts: it accepts on a loopback port and
//! pipes bytes both ways to a target address. `cut()` closes every connection and refuses new
//! ones (accepted and closed at once, as a broken network would), `restore()` forwards again.

use std::io::{ErrorKind, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the accepting thread looks for a new connection or the end.
const POLL: Duration = Duration::from_millis(5);

#[derive(Default)]
struct State {
    cut: AtomicBool,
    stop: AtomicBool,
    /// Connections forwarded so far (refused ones while cut are not counted).
    forwarded: AtomicUsize,
    /// Both ends of every forwarded connection, to shut them down on `cut`.
    open: Mutex<Vec<TcpStream>>,
}

pub struct Forwarder {
    pub port: u16,
    state: Arc<State>,
    acceptor: Option<JoinHandle<()>>,
}

impl Forwarder {
    /// Listen on a free port of 127.0.0.1 and forward to `target`.
    pub fn start(target: SocketAddr) -> Forwarder {
        let listener = TcpListener::bind("127.0.0.1:0").expect("bind the forwarder");
        listener.set_nonblocking(true).expect("non-blocking listener");
        let port = listener.local_addr().unwrap().port();
        let state = Arc::new(State::default());
        let shared = state.clone();
        let acceptor = std::thread::spawn(move || accept(listener, target, &shared));
        Forwarder { port, state, acceptor: Some(acceptor) }
    }

    /// The forwarder's listening endpoint, `tcp/127.0.0.1:<port>`.
    pub fn endpoint(&self) -> String {
        crate::hosts::endpoint(self.port)
    }

    /// Close every connection now and refuse new ones until `restore`.
    pub fn cut(&self) {
        self.state.cut.store(true, Ordering::SeqCst);
        for stream in self.state.open.lock().unwrap().drain(..) {
            let _ = stream.shutdown(Shutdown::Both);
        }
    }

    pub fn restore(&self) {
        self.state.cut.store(false, Ordering::SeqCst);
    }

    /// How many connections have been forwarded since the start.
    pub fn forwarded(&self) -> usize {
        self.state.forwarded.load(Ordering::SeqCst)
    }
}

impl Drop for Forwarder {
    fn drop(&mut self) {
        self.cut();
        self.state.stop.store(true, Ordering::SeqCst);
        if let Some(acceptor) = self.acceptor.take() {
            let _ = acceptor.join();
        }
    }
}

fn accept(listener: TcpListener, target: SocketAddr, state: &Arc<State>) {
    while !state.stop.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((client, _)) if state.cut.load(Ordering::SeqCst) => drop(client),
            Ok((client, _)) => {
                if let Err(e) = forward(client, target, state) {
                    eprintln!("forwarder: cannot reach {target}: {e}");
                }
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => std::thread::sleep(POLL),
            Err(e) => panic!("forwarder: accept failed: {e}"),
        }
    }
}

/// Connect to the target and pipe both directions on their own threads.
fn forward(client: TcpStream, target: SocketAddr, state: &Arc<State>) -> std::io::Result<()> {
    client.set_nonblocking(false)?;
    let server = TcpStream::connect(target)?;
    for s in [&client, &server] {
        s.set_nodelay(true)?;
    }
    {
        let mut open = state.open.lock().unwrap();
        open.push(client.try_clone()?);
        open.push(server.try_clone()?);
    }
    state.forwarded.fetch_add(1, Ordering::SeqCst);
    let (client_in, server_in) = (client.try_clone()?, server.try_clone()?);
    std::thread::spawn(move || pipe(client_in, server));
    std::thread::spawn(move || pipe(server_in, client));
    Ok(())
}

/// Copy until either side closes, then close both, so the peers see the link end.
fn pipe(mut from: TcpStream, mut to: TcpStream) {
    let mut buffer = [0u8; 16 * 1024];
    loop {
        match from.read(&mut buffer) {
            Ok(0) | Err(_) => break,
            Ok(n) => {
                if to.write_all(&buffer[..n]).is_err() {
                    break;
                }
            }
        }
    }
    let _ = from.shutdown(Shutdown::Both);
    let _ = to.shutdown(Shutdown::Both);
}
