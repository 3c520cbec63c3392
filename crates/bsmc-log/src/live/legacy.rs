//! Clients of the legacy subprotocol `foxglove.websocket.v1` (Lichtblick,
//! older Foxglove Studio builds): the Foxglove SDK's server accepts only
//! `foxglove.sdk.v1` and `foxglove.sdk.v1.1` and answers anything else with a
//! bare HTTP 400, although `foxglove.sdk.v1` is the same protocol under a new
//! name (the SDK sends the v1 `serverInfo`, inline-schema `advertise` and
//! the v1 binary opcodes on it; `sdk.v1.1` alone differs). So the live view
//! listens itself and puts the SDK's server behind a small proxy on the
//! loopback: a client that offers `foxglove.websocket.v1` and no
//! `foxglove.sdk.*` gets it rewritten to `foxglove.sdk.v1` in its upgrade
//! request, and the SDK's `101` answer rewritten back (`Sec-WebSocket-Accept`
//! depends on the key alone); every other client's bytes pass unchanged.
//! After the handshake the proxy copies bytes both ways.

use std::io::{self, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// The SDK's name of the protocol.
pub(crate) const SDK: &str = "foxglove.sdk.v1";
/// The legacy name of the Foxglove WebSocket protocol, still the only one
/// some clients offer (Lichtblick, older Foxglove Studio): [`LiveServer`](crate::LiveServer)
/// accepts it as well as the SDK's `foxglove.sdk.v1`.
pub const LEGACY_SUBPROTOCOL: &str = "foxglove.websocket.v1";

/// The longest HTTP head (request or response) the proxy reads.
const MAX_HEAD: usize = 16 * 1024;

/// Reads up to the end of an HTTP head; returns it and the bytes read past it.
fn read_head(s: &mut TcpStream) -> io::Result<(String, Vec<u8>)> {
    let (mut buf, mut chunk) = (Vec::new(), [0u8; 2048]);
    loop {
        if let Some(e) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(e + 4);
            let head = String::from_utf8(buf).map_err(|_| io::ErrorKind::InvalidData)?;
            return Ok((head, rest));
        }
        if buf.len() > MAX_HEAD {
            return Err(io::ErrorKind::InvalidData.into());
        }
        let n = s.read(&mut chunk)?;
        if n == 0 {
            return Err(io::ErrorKind::UnexpectedEof.into());
        }
        buf.extend_from_slice(chunk.get(..n).unwrap_or_default());
    }
}

fn is_protocol_header(name: &str) -> bool {
    name.trim().eq_ignore_ascii_case("sec-websocket-protocol")
}

/// The subprotocols a head offers (or, in a response, chose).
pub(crate) fn offered(head: &str) -> Vec<String> {
    head.lines()
        .filter_map(|l| l.split_once(':'))
        .filter(|(n, _)| is_protocol_header(n))
        .flat_map(|(_, v)| {
            v.split(',')
                .map(|t| t.trim().to_owned())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// `head` with the subprotocol `from` replaced by `to`.
pub(crate) fn swap(head: &str, from: &str, to: &str) -> String {
    head.split_inclusive("\r\n")
        .map(|l| match l.split_once(':') {
            Some((n, v)) if is_protocol_header(n) => format!(
                "{n}: {}\r\n",
                v.trim()
                    .split(',')
                    .map(|t| if t.trim() == from { to } else { t.trim() })
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            _ => l.to_owned(),
        })
        .collect()
}

/// Whether a client offering `protocols` speaks only the legacy name.
pub(crate) fn legacy_only(protocols: &[String]) -> bool {
    protocols.iter().any(|p| p == LEGACY_SUBPROTOCOL)
        && !protocols.iter().any(|p| p.starts_with("foxglove.sdk."))
}

/// How long a connection may take to send its upgrade request (and the SDK
/// its answer): a client that connects and sends nothing does not hold its
/// thread for ever.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);

fn serve(mut client: TcpStream, upstream: SocketAddr) -> io::Result<()> {
    client.set_read_timeout(Some(HANDSHAKE_TIMEOUT))?;
    let (mut request, rest) = read_head(&mut client)?;
    client.set_read_timeout(None)?;
    let legacy = legacy_only(&offered(&request));
    if legacy {
        request = swap(&request, LEGACY_SUBPROTOCOL, SDK);
    }
    let mut server = TcpStream::connect(upstream)?;
    let _ = server.set_nodelay(true);
    server.write_all(request.as_bytes())?;
    server.write_all(&rest)?;
    server.set_read_timeout(Some(HANDSHAKE_TIMEOUT))?;
    let (mut response, rest) = read_head(&mut server)?;
    server.set_read_timeout(None)?;
    if legacy {
        response = swap(&response, SDK, LEGACY_SUBPROTOCOL);
    }
    client.write_all(response.as_bytes())?;
    client.write_all(&rest)?;
    let (mut from_client, mut to_server) = (client.try_clone()?, server.try_clone()?);
    let up = std::thread::Builder::new()
        .name("bsmc-live-up".into())
        .spawn(move || {
            let _ = io::copy(&mut from_client, &mut to_server);
            let _ = to_server.shutdown(Shutdown::Both);
        })?;
    let _ = io::copy(&mut server, &mut client);
    let _ = client.shutdown(Shutdown::Both);
    let _ = up.join();
    Ok(())
}

/// At most this many proxied connections at once: one more is closed at
/// once (a viewer opens one or two; this bounds the threads a flood of
/// connections could start).
pub(crate) const MAX_CONNECTIONS: usize = 32;

/// Accepts on `listener` until `stop`, each connection proxied to the SDK's
/// server at `upstream` on its own thread. At `stop` every connection still
/// open is shut down (a client still in its handshake included) and its
/// thread joined, so no thread of the proxy outlives the server.
pub(crate) fn spawn(
    listener: TcpListener,
    upstream: SocketAddr,
    stop: Arc<AtomicBool>,
) -> io::Result<JoinHandle<()>> {
    listener.set_nonblocking(true)?;
    std::thread::Builder::new()
        .name("bsmc-live-proxy".into())
        .spawn(move || {
            let mut open: Vec<(JoinHandle<()>, TcpStream)> = Vec::new();
            while !stop.load(Ordering::Relaxed) {
                // forget the connections that have ended
                open.retain(|(h, _)| !h.is_finished());
                match listener.accept() {
                    Ok((s, _)) if open.len() >= MAX_CONNECTIONS => {
                        let _ = s.shutdown(Shutdown::Both);
                    }
                    Ok((s, _)) => {
                        let _ = s.set_nonblocking(false);
                        let _ = s.set_nodelay(true);
                        let Ok(peer) = s.try_clone() else { continue };
                        let conn = std::thread::Builder::new()
                            .name("bsmc-live-conn".into())
                            .spawn(move || {
                                let _ = serve(s, upstream);
                            });
                        if let Ok(h) = conn {
                            open.push((h, peer));
                        }
                    }
                    Err(_) => std::thread::sleep(Duration::from_millis(20)),
                }
            }
            // unblock every connection (its reads return), then wait for it
            for (_, s) in &open {
                let _ = s.shutdown(Shutdown::Both);
            }
            for (h, _) in open {
                let _ = h.join();
            }
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_legacy_only_offer_is_rewritten_and_back() {
        let req =
            "GET / HTTP/1.1\r\nHost: x\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n";
        let p = offered(req);
        assert!(legacy_only(&p));
        let out = swap(req, LEGACY_SUBPROTOCOL, SDK);
        assert!(
            out.contains("Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n"),
            "{out}"
        );
        assert!(out.starts_with("GET / HTTP/1.1\r\nHost: x\r\n") && out.ends_with("\r\n\r\n"));
        let both = "GET / HTTP/1.1\r\nsec-websocket-protocol: foxglove.sdk.v1, foxglove.websocket.v1\r\n\r\n";
        assert!(!legacy_only(&offered(both)));
        let res =
            "HTTP/1.1 101 Switching Protocols\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n";
        assert!(swap(res, SDK, LEGACY_SUBPROTOCOL)
            .contains("sec-websocket-protocol: foxglove.websocket.v1\r\n"));
        assert!(!legacy_only(&offered("GET / HTTP/1.1\r\n\r\n")));
    }
}
