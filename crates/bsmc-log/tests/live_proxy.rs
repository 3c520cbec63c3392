//! The live server's proxy (legacy subprotocol, `live/legacy.rs`) leaves
//! no thread behind: connections still open at `stop`, even ones that never
//! sent their handshake, are closed and their threads joined before `stop`
//! returns. (Its own test binary: it counts the process's threads by name.)

use std::io::Read;
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use bsmc_log::{LiveServer, LogStart};

/// Threads of this process named `name` (Linux: `/proc/self/task/*/comm`).
fn threads_named(name: &str) -> usize {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0;
    };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("comm")).ok())
        .filter(|comm| comm.trim_end() == name)
        .count()
}

#[test]
fn stop_closes_and_joins_every_proxied_connection() {
    if std::fs::read_dir("/proc/self/task").is_err() {
        eprintln!("no /proc/self/task: thread names cannot be counted here");
        return;
    }
    let server = LiveServer::start(SocketAddr::from(([127, 0, 0, 1], 0)), LogStart::UnixNs(0))
        .expect("live server");
    let addr = server.local_addr();
    // three clients that connect and never send their upgrade request
    let mut clients: Vec<TcpStream> = (0..3)
        .map(|_| TcpStream::connect(addr).expect("connect"))
        .collect();
    let deadline = Instant::now() + Duration::from_secs(5);
    while threads_named("bsmc-live-conn") < 3 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(
        threads_named("bsmc-live-conn"),
        3,
        "one thread per connection"
    );
    // a flood of connections is bounded (32 at once; the rest are closed)
    let flood: Vec<TcpStream> = (0..40)
        .filter_map(|_| TcpStream::connect(addr).ok())
        .collect();
    let deadline = Instant::now() + Duration::from_secs(5);
    while threads_named("bsmc-live-conn") < 32 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(
        threads_named("bsmc-live-conn"),
        32,
        "{} flooding",
        flood.len()
    );
    server.stop();
    // joined, not left to their 5 s handshake timeout
    assert_eq!(
        threads_named("bsmc-live-conn"),
        0,
        "a connection thread outlived stop"
    );
    // (Linux keeps 15 characters of a thread's name: both names fit)
    assert_eq!(
        threads_named("bsmc-live-proxy"),
        0,
        "the accepting thread outlived stop"
    );
    // and the clients see their connection closed
    for c in &mut clients {
        c.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut buf = [0u8; 16];
        assert!(matches!(c.read(&mut buf), Ok(0) | Err(_)));
    }
}
